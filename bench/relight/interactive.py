#!/usr/bin/env python3
"""Times the Cycles relight recipe as prism view runs it while a light is dragged: the first
evaluation of the relit beauty, then a series of light moves, each evaluated again through one
Graph (the viewer's Session), so what the relight keeps across evaluations is kept. Prints each
phase's time from the relight's counters (--stats names them *_ms), the median edit and the peak
RSS, and the state the relight keeps.

    bash bench/family/render.sh 3 -- --size 1920x1080 --spp 4      # PRISM_FAMILY_DIR=... to keep apart
    PYTHONPATH=build/python /usr/bin/python3 bench/relight/interactive.py SEED_DIR [--threads 2]
        [--set bounce_cut=0.2 --set bounce_resolution=4] [--moves 8] [--zoom 0.4]

--set overrides a parameter of the recipe's relight node (JSON values) for every evaluation.
--zoom also times the drag's previews as prism view asks them at that zoom (its proxy: the
preview computed at the size drawn, docs/view.md), beside the previews of the whole frame.
"""
import argparse
import json
import math
import pathlib
import resource
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "family"))
import prism  # noqa: E402
import edit_times  # noqa: E402
import score  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("seed_dir", type=pathlib.Path)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--set", action="append", default=[], help="relight parameter=JSON value")
    p.add_argument("--moves", type=int, default=8)
    p.add_argument("--zoom", type=float, help="also the previews at this zoom's proxy, as prism view draws them")
    a = p.parse_args()
    prism.set_threads(a.threads)
    cam = json.loads((a.seed_dir / "camera.json").read_text())
    g = score.relight_graph(a.seed_dir, cam)
    relit = g["nodes"]["relit"]
    for kv in a.set:
        k, v = kv.split("=", 1)
        relit[k] = json.loads(v)
    graph = prism.Graph.from_dict(g, base_dir=a.seed_dir)
    graph.evaluate("passes")  # the read, apart: a viewer decodes the file once
    mover = relit["lights"][0]

    def evaluate(preview=False, size=None):
        start = time.perf_counter()
        graph.evaluate("relit", ["R", "G", "B"], preview=preview, size=size)
        return time.perf_counter() - start

    def move(k):
        # A drag: the light a few centimetres further each move, as the viewer sends it.
        graph.set("relit.lights", [edit_times.moved(mover, 0.05 * k)])

    first = evaluate()
    edits, previews = [], []
    for k in range(1, a.moves + 1):
        move(k)
        edits.append(evaluate())
    for k in range(a.moves + 1, 2 * a.moves + 1):
        move(k)
        previews.append(evaluate(preview=True))
    preview_counters = graph.counters("relit")
    shape = graph.describe()["nodes"][0]["layout"]
    width, height = shape["display"][2], shape["display"][3]
    proxied = []
    if a.zoom:
        size = (max(1, math.ceil(width * a.zoom)), max(1, math.ceil(height * a.zoom)))
        move(2 * a.moves + 1)
        evaluate()  # the whole recipe once, as the drag's first picture: its bounce is the one kept
        for k in range(2 * a.moves + 2, 3 * a.moves + 2):
            move(k)
            proxied.append(evaluate(preview=True, size=size))
    print(f"{a.seed_dir.name} {shape['display'][2]}x{shape['display'][3]}: threads {a.threads}, {' '.join(a.set) or 'the recipe as it is'}")
    print(f"  first evaluation {first:.3f} s; light edits, the whole recipe: median {statistics.median(edits):.3f} s, "
          f"min {min(edits):.3f}, max {max(edits):.3f} ({len(edits)} moves)")
    print(f"  drag previews (one shadow march, the last bounce): median {statistics.median(previews) * 1000:.1f} ms, "
          f"min {min(previews) * 1000:.1f}, max {max(previews) * 1000:.1f}; phases: " +
          ", ".join(f"{k[:-3]} {v:.1f} ms" for k, v in sorted(preview_counters.items()) if k.endswith("_ms")))
    if proxied:
        print(f"  drag previews at zoom {a.zoom:g} ({size[0]}x{size[1]}, computed at that size): median "
              f"{statistics.median(proxied) * 1000:.1f} ms, min {min(proxied) * 1000:.1f}, max {max(proxied) * 1000:.1f}")
    move(3 * a.moves + 2)
    evaluate()
    counters = graph.counters("relit")
    print("  a whole recipe's phases: " + ", ".join(f"{k[:-3]} {v:.0f} ms" for k, v in sorted(counters.items())
                                              if k.endswith("_ms")))
    print(f"  kept across evaluations: {graph.kept_bytes / 2**20:.1f} MiB")
    print(f"  peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    # The drag's level against the whole recipe (issue 28): the light 0.5 m on from the last whole
    # picture, whose bounce the preview shows, then the whole recipe at the same light.
    move(3 * a.moves + 12)
    preview = picture(graph.evaluate("relit", ["R", "G", "B"], preview=True))
    whole = picture(graph.evaluate("relit", ["R", "G", "B"]))
    print(f"  a preview 0.5 m from the last whole picture against the whole recipe there: "
          f"{np.sqrt(np.mean((preview - whole) ** 2) / np.mean(whole ** 2)):.4f} of its RMS")


def picture(image):
    return np.stack([np.asarray(image.channel(c), dtype=np.float64) for c in "RGB"], axis=-1)


if __name__ == "__main__":
    main()
