#!/usr/bin/env python3
"""Error against time of the relight's bounce approximations, the tree's cut (bounce_cut) and the
reduced resolution (bounce_resolution), on the Cycles set and the family's seeds: for each setting,
the Cycles recipe's median time over 5 light edits (the geometry kept, as in a drag) and its
beauty's RMSE against the recipe with every emitter at every pixel (bounce_cut 0,
bounce_resolution 1), as a fraction of the do-nothing error, and against Cycles' own relit_move.exr.
Writes a CSV for bench/relight/bounce_chart.gp.

    PYTHONPATH=build/python /usr/bin/python3 bench/relight/bounce_chart.py --csv DIR [--seeds 1,3,5] [--threads 2]
    gnuplot -e "csv='DIR/bounce_chart.csv'; out='docs/images/relight_bounce_chart.png'" bench/relight/bounce_chart.gp
"""
import argparse
import json
import os
import pathlib
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "family"))
import prism  # noqa: E402
import score  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
SETTINGS = [(cut, factor) for factor in (1, 2, 4) for cut in (0.0, 0.05, 0.1, 0.2, 0.3, 0.4)]


def scenes(seeds, family_dir):
    s = ROOT / "tests/data/cycles-set"
    g = json.loads((ROOT / "graphs/cycles_relight.json").read_text())
    g["nodes"]["passes"]["file"] = str(s / "passes.exr")
    for n in ("exr", "preview"):
        g["nodes"].pop(n, None)
    yield "set", g, s
    for seed in seeds:
        d = family_dir / f"seed-{seed}"
        if not (d / "camera.json").exists():
            print(f"bounce_chart: {d} not rendered (bash bench/family/render.sh {seed}); left out", file=sys.stderr)
            continue
        yield f"seed-{seed}", score.relight_graph(d, json.loads((d / "camera.json").read_text())), d


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--csv", required=True, type=pathlib.Path)
    p.add_argument("--seeds", default="1,3,5")
    p.add_argument("--dir", type=pathlib.Path,
                   default=pathlib.Path(os.path.expanduser(os.environ.get("PRISM_FAMILY_DIR", "~/.cache/prism/family"))) / "groups")
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    prism.set_threads(a.threads)
    a.csv.mkdir(parents=True, exist_ok=True)
    rows = ["scene,cut,factor,seconds,vs_exact,vs_cycles"]
    for name, graph, d in scenes([int(s) for s in a.seeds.split(",") if s], a.dir):
        passes = prism.read(graph["nodes"]["passes"]["file"])
        truth = score.rgb(prism.read(d / "relit_move.exr"), "ViewLayer.Combined")
        nothing = score.rmse(score.rgb(passes, "ViewLayer.Combined"), truth)
        exact = None
        for cut, factor in SETTINGS:
            graph["nodes"]["relit"].update(bounce_cut=cut, bounce_resolution=factor)
            g = prism.Graph.from_dict(graph, base_dir=d)
            g.evaluate("passes")
            lights = g.document["nodes"]["relit"]["lights"]
            times = []
            g.evaluate("relit", ["R", "G", "B"])  # makes the kept geometry; not timed
            for k in range(1, 6):
                # A light edit between evaluations, as a drag sends them.
                moved = json.loads(json.dumps(lights))
                moved[0]["blender"]["location"][0] += 0.01 * k
                g.set("relit.lights", moved)
                start = time.perf_counter()
                g.evaluate("relit", ["R", "G", "B"])
                times.append(time.perf_counter() - start)
            g.set("relit.lights", lights)  # scored at the light Cycles rendered
            beauty = score.rgb(g.evaluate("relit", ["R", "G", "B"]), "beauty")
            if exact is None:
                exact = beauty
            row = (name, cut, factor, statistics.median(times), score.rmse(beauty, exact) / nothing,
                   score.rmse(beauty, truth) / nothing)
            rows.append("%s,%g,%d,%.4f,%.5f,%.5f" % row)
            print("%-8s cut %.2f factor %d: %.3f s, vs exact %.5f, vs Cycles %.4f" % row, flush=True)
    (a.csv / "bounce_chart.csv").write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
