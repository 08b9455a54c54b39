#!/usr/bin/env python3
"""A light edit's time on each family seed, as prism view would take it: score.py's relight graph
evaluated once through one Graph (the read apart), then its moved light moved 5 cm five times, the
median of those evaluations; with the bounce at full resolution (bounce_resolution 1) beside the
recipe's own (0: from the frame's size). Issue 27's cost bound is 0.5 s a seed at 320x240 on 2
threads (docs/relight.md, "On the family of scenes").

    PYTHONPATH=build/python python3 bench/family/edit_times.py [--dir DIR] [--threads 2] [SEED ...]
"""
import argparse
import copy
import json
import os
import pathlib
import statistics
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import score  # noqa: E402
import prism  # noqa: E402


def moved(light, metres):
    """The light `metres` further along x, its matrix too where Blender gave one."""
    m = copy.deepcopy(light)
    m["blender"]["location"][0] += metres
    if "light_to_world" in m["blender"]:
        m["blender"]["light_to_world"][0][3] += metres
    return m


def times(seed_dir, cam, resolution):
    g = score.relight_graph(seed_dir, cam)
    g["nodes"]["relit"]["bounce_resolution"] = resolution
    graph = prism.Graph.from_dict(g, base_dir=seed_dir)
    graph.evaluate("passes")
    start = time.perf_counter()
    graph.evaluate("relit", ["R", "G", "B"])
    first = time.perf_counter() - start
    light = g["nodes"]["relit"]["lights"][0]
    edits = []
    for k in range(1, 6):
        graph.set("relit.lights", [moved(light, 0.05 * k)])
        start = time.perf_counter()
        graph.evaluate("relit", ["R", "G", "B"])
        edits.append(time.perf_counter() - start)
    return first, statistics.median(edits)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dir", default=os.path.expanduser(os.environ.get("PRISM_FAMILY_DIR", "~/.cache/prism/family")) + "/groups")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("seeds", nargs="*", type=int)
    a = p.parse_args()
    prism.set_threads(a.threads)
    seeds = a.seeds or sorted(int(d.name.split("-")[1]) for d in pathlib.Path(a.dir).glob("seed-*") if (d / "camera.json").exists())
    if not seeds:
        sys.exit(f"family: no rendered seeds in {a.dir} (bash bench/family/render.sh first)")
    results = {"full": [], "recipe": []}
    for s in seeds:
        d = pathlib.Path(a.dir) / f"seed-{s}"
        cam = json.loads((d / "camera.json").read_text())
        full, recipe = times(d, cam, 1), times(d, cam, 0)
        results["full"].append(full)
        results["recipe"].append(recipe)
        print(f"seed {s}: bounce at full resolution: first {full[0]:.3f} s, an edit {full[1]:.3f} s; "
              f"the recipe's: first {recipe[0]:.3f} s, an edit {recipe[1]:.3f} s", flush=True)
    for label, rows in results.items():
        edits, firsts = [r[1] for r in rows], [r[0] for r in rows]
        print(f"{label}: an edit median {statistics.median(edits):.3f} s, worst {max(edits):.3f} s; "
              f"first median {statistics.median(firsts):.3f} s, worst {max(firsts):.3f} s")


if __name__ == "__main__":
    main()
