#!/usr/bin/env python3
"""Charts zdefocus's three methods per seed of the family (docs/dof.md, "auto"): RGB RMSE against
each seed's 1024-spp thin lens as a fraction of the sharp image's, unclamped and clamped to [0, 1],
from the figures score.py writes with --json.

    PYTHONPATH=build/python python3 bench/family/score.py --dir ~/.cache/prism/family/groups-truth --jobs dof --json FIGURES
    python3 bench/family/dof_chart.py FIGURES docs/images/dof_family_auto.png
"""
import json
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    figures, out = sys.argv[1], sys.argv[2]
    dof = json.load(open(figures))["dof"]
    seeds = sorted(dof, key=lambda s: int(s.split("-")[1]))
    methods = [("gather", "#4c72b0"), ("layered", "#dd8452"), ("auto", "#55a868")]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=False)
    for ax, kind, bound in ((axes[0], "", 0.3), (axes[1], "_clamped", 0.5)):
        x = range(len(seeds))
        width = 0.27
        for i, (m, colour) in enumerate(methods):
            values = [dof[s][m + kind] for s in seeds]
            ax.bar([v + (i - 1) * width for v in x], values, width, color=colour,
                   label=f"{m} (median {statistics.median(values):.3f})")
        ax.axhline(1.0, color="grey", lw=0.8, ls=":")
        ax.axhline(bound, color="black", lw=0.8, ls="--")
        ax.text(len(seeds) - 0.5, bound, f"issue 27: auto's median <= {bound}", ha="right", va="bottom", fontsize=8)
        ax.set_xticks(list(x))
        ax.set_xticklabels([s.split("-")[1] for s in seeds])
        ax.set_xlabel("seed")
        ax.set_ylabel("RMSE / sharp image's")
        ax.set_title("clamped to [0, 1]" if kind else "unclamped")
        ax.legend(fontsize=8, loc="upper left")
        ax.set_ylim(0, 2.0 if kind else 1.4)
    fig.suptitle("zdefocus on the family against 1024-spp Cycles thin lens (lower is better; 1 = doing nothing)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
