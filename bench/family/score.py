#!/usr/bin/env python3
"""Scores prism's Cycles recipes on the family of scenes (bench/family/render.sh), one recipe per
job and the same for every seed: the recipe is the graph in graphs/ that the Cycles set uses, with
only what camera.json says of each seed put in (its files, lights, materials and camera). Prints
a table per job: each seed's figure, the median and the worst (issue 27's rule).

    bash bench/family/render.sh 1-12                       # renders into ~/.cache/prism/family
    PYTHONPATH=build/python python3 bench/family/score.py [--dir DIR] [--jobs relight,lightmix,dof] [--threads 2]

Scores are RGB RMSE over the frame against Cycles' own render of the change, as a fraction of the
do-nothing error (the untouched render against the same truth): 0 is perfect, 1 no better than
doing nothing. Light mix is also given as the largest absolute error. DOF is scored against
dof.exr (128 spp), or dof_clean.exr where the seed has one (render.sh -- --truth-spp 1024),
clamped to [0, 1] and not, for gather, layered and auto, with auto's ratio to the
better of the other two (auto_vs_better; issue 27 asks at most 1.1 on every seed).
Where a seed has relit_move_clean.exr (render.sh -- --truth-spp 1024), the relight is also scored
against the change with its moved light converged (score_converged), and floor says what a relight
that got the moved light exactly right would score against the 64-spp truth: that truth's own noise.
A seed whose recipe prism refuses (an area light, say) is reported with the reason.
"""
import argparse
import json
import math
import os
import pathlib
import statistics
import sys
import time

import numpy as np

import prism

ROOT = pathlib.Path(__file__).resolve().parents[2]
# --relit NAME=JSON: a parameter of the recipes' relight node set for every seed alike (an ablation,
# such as shadow_planes=false; the recipes as they are by default).
RELIT_PARAMS = {}


def recipe(name):
    return json.loads((ROOT / "graphs" / name).read_text())


def rgb(image, layer):
    return np.asarray(image[layer])[:, :, :3].astype(np.float64)


def rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def lights_named(lights):
    return {name: {"blender": light} for name, light in lights.items()}


def relight_graph(seed_dir, cam):
    g = recipe("cycles_relight.json")
    nodes = g["nodes"]
    nodes["passes"]["file"] = str(seed_dir / "passes.exr")
    relit = nodes["relit"]
    mover = cam["moved_light"]
    relit["old_group"] = f"passes.ViewLayer.Combined_{mover}"
    # The set's light settings (shadows, marches) for the light it moves, its Blender light replaced.
    template = {k: v for k, v in relit["lights"][0].items() if k not in ("name", "blender")}
    relit["lights"] = [dict(template, name=mover, blender=cam["lights_relit_move"][mover])]
    # The residual layer relights the render's own lights: the seed's, not the set's.
    relit["old_lights"] = [dict(template, name=name, blender=light) for name, light in cam["lights_passes"].items()]
    # The set's material settings (the model, how DiffCol is read) with each seed's Principled inputs.
    setting = {k: v for k, v in next(iter(relit["materials"].values())).items()
               if k not in ("base_color", "roughness", "metallic", "specular")}
    relit["materials"] = {name: dict(setting, base_color=m["base_color"], roughness=m["roughness"], metallic=m["metallic"])
                          for name, m in cam["materials"].items()}
    relit["camera"] = {"blender": cam["camera"]}
    relit.update(RELIT_PARAMS)
    for n in ("exr", "preview"):
        nodes.pop(n, None)
    return g


def nogroups_graph(seed_dir, cam):
    """The no-groups recipe (graphs/cycles_relight_nogroups.json): no material typed, the materials
    fitted to the seed's own lights (camera.json's lights_passes), the moved light replaced."""
    g = recipe("cycles_relight_nogroups.json")
    nodes = g["nodes"]
    nodes["passes"]["file"] = str(seed_dir / "passes.exr")
    relit = nodes["relit"]
    mover = cam["moved_light"]
    template = {k: v for k, v in relit["lights"][0].items() if k not in ("name", "blender")}
    relit["lights"] = [dict(template, name=mover, blender=cam["lights_relit_move"][mover])]
    relit["old_lights"] = [dict(template, name=name, blender=light) for name, light in cam["lights_passes"].items()]
    relit["replaces"] = [mover]
    relit["camera"] = {"blender": cam["camera"]}
    relit.pop("fit_file", None)
    relit.update(RELIT_PARAMS)
    for n in ("exr", "preview"):
        nodes.pop(n, None)
    return g


def lightmix_graph(seed_dir, cam):
    g = recipe("cycles_lightmix.json")
    nodes = g["nodes"]
    nodes["passes"]["file"] = str(seed_dir / "passes.exr")
    nodes["mix"]["lights_before"] = lights_named(cam["lights_passes"])
    nodes["mix"]["lights_after"] = lights_named(cam["lights_relit_mix"])
    for n in ("exr", "preview"):
        nodes.pop(n, None)
    return g


def dof_graph(seed_dir, cam, method):
    g = recipe("cycles_dof.json")
    nodes = g["nodes"]
    nodes["passes"]["file"] = str(seed_dir / "passes.exr")
    d = nodes["dof"]
    d["method"] = method
    d["fstop"] = cam["dof"]["fstop"]
    d["focus_distance"] = cam["dof"]["focus_distance"]
    d["camera"] = {"blender": cam["camera"]}
    d["lights"] = cam["lights_passes"]
    for n in ("exr", "preview"):
        nodes.pop(n, None)
    return g


def timed(graph, node, base_dir):
    g = prism.Graph.from_dict(graph, base_dir=base_dir)
    start = time.perf_counter()
    image = g.evaluate(node)
    return image, time.perf_counter() - start


def untouched_and_truth(seed_dir, truth_file):
    """The render's own Combined, Cycles' render of the change, and doing nothing's RMSE."""
    untouched = rgb(prism.read(seed_dir / "passes.exr"), "ViewLayer.Combined")
    truth = rgb(prism.read(seed_dir / truth_file), "ViewLayer.Combined")
    return untouched, truth, rmse(untouched, truth)


def converged_change(seed_dir, cam, truth):
    """Cycles' render of the change with the moved light converged: relit_move.exr with its moved
    light's group swapped for relit_move_clean.exr's (render.sh -- --truth-spp 1024), or None.
    The other groups of relit_move.exr are the render's own, sample for sample (the same seed),
    which the relight keeps; only the moved light's 64 samples are noise a relight cannot have."""
    clean = seed_dir / "relit_move_clean.exr"
    if not clean.exists():
        return None
    group = f"ViewLayer.Combined_{cam['moved_light']}"
    return truth - rgb(prism.read(seed_dir / "relit_move.exr"), group) + rgb(prism.read(clean), group)


def score_relight(seed_dir, cam):
    untouched, truth, nothing = untouched_and_truth(seed_dir, "relit_move.exr")
    image, seconds = timed(relight_graph(seed_dir, cam), "relit", seed_dir)
    relit = rgb(image, "beauty")
    out = {}
    converged = converged_change(seed_dir, cam, truth)
    if converged is not None:
        # What a relight that got the moved light exactly right would score against the 64-spp
        # truth (its floor), and this relight against the converged change.
        out["floor"] = rmse(converged, truth) / nothing
        out["score_converged"] = rmse(relit, converged) / rmse(untouched, converged)
    # Where a few pixels hold the error (a point light's highlight in a mirror, narrower than a
    # pixel, which a 64-spp truth itself resolves with a handful of samples), the score says more
    # about them than about the frame: the share of the squared error in the 10 worst pixels, and
    # the score without them, say which it is.
    squared = ((relit - truth) ** 2).sum(axis=2).ravel()
    worst = np.argsort(squared)[::-1][:10]
    keep = np.ones(squared.size, bool)
    keep[worst] = False
    flat = lambda a: a.reshape(-1, 3)[keep]
    return dict(out, score=rmse(relit, truth) / nothing, seconds=seconds, nothing=nothing,
                worst10_share=float(squared[worst].sum() / squared.sum()),
                score_without_worst10=rmse(flat(relit), flat(truth)) / rmse(flat(untouched), flat(truth)))


def score_nogroups(seed_dir, cam):
    untouched, truth, nothing = untouched_and_truth(seed_dir, "relit_move.exr")
    graph = nogroups_graph(seed_dir, cam)
    g = prism.Graph.from_dict(graph, base_dir=seed_dir)
    start = time.perf_counter()
    image = g.evaluate("relit")
    seconds = time.perf_counter() - start
    stats = g.counters("relit")
    relit = rgb(image, "beauty")
    out = {"score": rmse(relit, truth) / nothing, "seconds": seconds, "nothing": nothing}
    for key in ("fit_residual_permille", "residual_permille", "fit_unconstrained", "replaces_glossy_unplaced_pixels",
                "replaces_negative_pixels"):
        if key in stats:
            out[key] = stats[key]
    return out


def score_lightmix(seed_dir, cam):
    _, truth, nothing = untouched_and_truth(seed_dir, "relit_mix.exr")
    image, seconds = timed(lightmix_graph(seed_dir, cam), "mix", seed_dir)
    mixed = rgb(image, "ViewLayer.Combined")
    return {"score": rmse(mixed, truth) / nothing, "rmse": rmse(mixed, truth), "max_abs": float(np.max(np.abs(mixed - truth))),
            "seconds": seconds}


def score_dof(seed_dir, cam):
    # A 128-spp thin lens is itself some 0.45 of the sharp image's error from the 1024-spp one on a
    # strong lens (DESIGN.md): where the seed was rendered with --truth-spp, its dof_clean.exr is
    # the truth, and the figures say which one they were scored against.
    clean = (seed_dir / "dof_clean.exr").exists()
    sharp, truth, _ = untouched_and_truth(seed_dir, "dof_clean.exr" if clean else "dof.exr")
    out = {"clean_truth": 1 if clean else 0}
    for method in ("gather", "layered", "auto"):
        image, seconds = timed(dof_graph(seed_dir, cam, method), "dof", seed_dir)
        d = rgb(image, "beauty")
        out[method] = rmse(d, truth) / rmse(sharp, truth)
        out[method + "_clamped"] = rmse(np.clip(d, 0, 1), np.clip(truth, 0, 1)) / rmse(np.clip(sharp, 0, 1),
                                                                                        np.clip(truth, 0, 1))
        out[method + "_seconds"] = seconds
    # Issue 27's third bound: auto never worse than the better of the two by more than 10 %.
    for k in ("", "_clamped"):
        out["auto_vs_better" + k] = out["auto" + k] / min(out["gather" + k], out["layered" + k])
    return out


JOBS = {"relight": score_relight, "nogroups": score_nogroups, "lightmix": score_lightmix, "dof": score_dof}


def describe(cam):
    kinds = sorted({light["type"] for light in cam["lights_passes"].values()})
    metal = sum(1 for m in cam["materials"].values() if m["metallic"] > 0)
    return f"lights {'/'.join(k.lower() for k in kinds)}, {metal} metal"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dir", default=os.path.expanduser(os.environ.get("PRISM_FAMILY_DIR", "~/.cache/prism/family")) + "/groups")
    p.add_argument("--jobs", default="relight,lightmix,dof")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", help="write every figure here too")
    p.add_argument("--relit", action="append", default=[], metavar="NAME=JSON",
                   help="set a parameter of the relight recipes' relit node for every seed (an ablation)")
    a = p.parse_args()
    for setting in a.relit:
        name, _, value = setting.partition("=")
        try:
            RELIT_PARAMS[name] = json.loads(value)
        except json.JSONDecodeError as e:
            p.error(f"--relit {setting}: the value is not JSON ({e})")
    prism.set_threads(a.threads)
    seeds = sorted((d for d in pathlib.Path(a.dir).glob("seed-*") if (d / "camera.json").exists()),
                   key=lambda d: int(d.name.split("-")[1]))
    if not seeds:
        sys.exit(f"family: no rendered seeds in {a.dir} (bash bench/family/render.sh first)")
    results = {}
    for job in a.jobs.split(","):
        print(f"\n## {job}\n")
        rows = []
        for d in seeds:
            cam = json.loads((d / "camera.json").read_text())
            try:
                r = JOBS[job](d, cam)
            except prism.Error as e:
                r = {"refused": str(e).split(": ", 2)[-1][:160]}
            rows.append((d.name, describe(cam), r))
            results.setdefault(job, {})[d.name] = r
            print(f"{d.name:8} {describe(cam):40} " + ("refused: " + r["refused"] if "refused" in r else
                  "  ".join(f"{k} {v:.4g}" for k, v in r.items())), flush=True)
        keys = sorted({k for _, _, r in rows for k in r if k != "refused"})
        for k in keys:
            values = [r[k] for _, _, r in rows if k in r]
            if values:
                print(f"{'':8} {k}: median {statistics.median(values):.4g}, worst {max(values):.4g} "
                      f"({len(values)} of {len(rows)} seeds scored)")
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
