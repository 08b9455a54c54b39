#!/usr/bin/env python3
"""The relight sweep of examples/relight_sweep.py two ways, in one run: through the Python module
(one process, the graph loaded and the EXR read once, each frame evaluated and written as EXR) and
as 24 `prism run --set relit.lights=...` calls (each reads the EXR, parses the graph and writes
its EXR and PNG). Prints each run's seconds, the medians and their ratio.

    PYTHONPATH=build/python python3 bench/python_sweep.py [--repeats 3] [--frames 24] [--threads 2]
"""
import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))
import prism  # noqa: E402
from relight_sweep import key_at  # noqa: E402

GRAPH = ROOT / "graphs/cycles_relight.json"


def positions(lights, frames):
    key = lights[0]["blender"]
    return [[dict(lights[0], blender=key_at(key, 2 * math.pi * i / frames))] + lights[1:] for i in range(frames)]


def through_module(sweep, out):
    start = time.perf_counter()
    graph = prism.Graph.load(GRAPH, out_dir=out)
    for i, lights in enumerate(sweep):
        graph.set("relit.lights", lights)
        prism.write(out / f"sweep.{i:04d}.exr", graph.evaluate("exr"))
    return time.perf_counter() - start


def through_cli(sweep, out, binary, threads):
    start = time.perf_counter()
    for i, lights in enumerate(sweep):
        subprocess.run([binary, "run", str(GRAPH), "-q", "--threads", str(threads), "--out-dir", str(out / str(i)),
                        "--set", "relit.lights=" + json.dumps(lights)], check=True)
    return time.perf_counter() - start


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--frames", type=int, default=24)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--prism", default=str(ROOT / "build/cli/prism"))
    a = p.parse_args()
    prism.set_threads(a.threads)
    sweep = positions(json.loads(GRAPH.read_text())["nodes"]["relit"]["lights"], a.frames)
    module, cli = [], []
    for r in range(a.repeats):
        with tempfile.TemporaryDirectory() as d:
            module.append(through_module(sweep, pathlib.Path(d)))
        with tempfile.TemporaryDirectory() as d:
            cli.append(through_cli(sweep, pathlib.Path(d), a.prism, a.threads))
        print(f"run {r + 1}: module {module[-1]:.2f} s, {a.frames} prism run calls {cli[-1]:.2f} s", flush=True)
    m, c = statistics.median(module), statistics.median(cli)
    print(f"median: module {m:.2f} s, prism run {c:.2f} s, ratio {c / m:.2f}x "
          f"({a.frames} frames, {a.threads} threads, {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
