#!/usr/bin/env python3
"""Relights the Cycles set (tests/data/cycles-set) for 24 positions of its key light round the
set, and writes a contact sheet of the 24 frames: graphs/cycles_relight.json loaded once, its key
moved by Graph.set, each frame evaluated in the same process (the EXR is read once, and only the
relight recomputes).

    PYTHONPATH=build/python python3 examples/relight_sweep.py [-o out/relight_sweep.png] [--frames 24]
"""
import argparse
import math
import pathlib
import sys
import time

import numpy as np

import prism

ROOT = pathlib.Path(__file__).resolve().parents[1]


def key_at(key, angle):
    """The spot light `key` (Blender's terms) moved round the set's vertical axis by `angle` and
    aimed back at the point it aimed at: location, direction and Euler angles turn together."""
    x, y, z = key["location"]
    c, s = math.cos(angle), math.sin(angle)
    moved = dict(key)
    moved["location"] = [c * x - s * y, s * x + c * y, z]
    dx, dy, dz = key["direction"]
    moved["direction"] = [c * dx - s * dy, s * dx + c * dy, dz]
    rx, ry, rz = key["rotation_euler_deg"]
    moved["rotation_euler_deg"] = [rx, ry, rz + math.degrees(angle)]
    return moved


def contact_sheet(frames, columns):
    h, w, c = frames[0].shape
    rows = math.ceil(len(frames) / columns)
    sheet = np.zeros((rows * h, columns * w, c), np.float32)
    for i, f in enumerate(frames):
        r, k = divmod(i, columns)
        sheet[r * h:(r + 1) * h, k * w:(k + 1) * w] = f
    return sheet


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default="out/relight_sweep.png", help="the contact sheet (PNG or EXR)")
    parser.add_argument("--frames", type=int, default=24, help="positions of the key round the set")
    parser.add_argument("--columns", type=int, default=6)
    args = parser.parse_args()

    graph = prism.Graph.load(ROOT / "graphs/cycles_relight.json")
    lights = graph.document["nodes"]["relit"]["lights"]
    key = lights[0]["blender"]
    frames = []
    start = time.perf_counter()
    for i in range(args.frames):
        moved = [dict(lights[0], blender=key_at(key, 2 * math.pi * i / args.frames))] + lights[1:]
        graph.set("relit.lights", moved)
        frames.append(graph.evaluate("relit")["beauty"][:, :, :3])
        print(f"\rrelight_sweep: {i + 1}/{args.frames}", end="", file=sys.stderr, flush=True)
    seconds = time.perf_counter() - start
    print(f"\rrelight_sweep: {args.frames} frames in {seconds:.2f} s "
          f"({graph.compute_counts().get('passes', 0)} read of the EXR)", file=sys.stderr)
    out = pathlib.Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    prism.write(out, {"beauty": contact_sheet(frames, args.columns)})
    print(out)


if __name__ == "__main__":
    try:
        main()
    except prism.Error as e:
        sys.exit(f"relight_sweep: error: {e}")
