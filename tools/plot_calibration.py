#!/usr/bin/env python3
"""Draws reliability diagrams from sslrl-eval --calibration-csv files: for
each file, the decisions sorted by predicted cost-to-go into ten equal-count
bins, mean realised against mean predicted (a calibrated value lies on the
diagonal), and the episodes' first decisions as dots.

usage: plot_calibration.py CSV... OUT.png
A CSV named like exp3.csv is labelled "exp 3".
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

BINS = 10


def load(path):
    with open(path, newline="") as f:
        rows = [(int(r["step"]), float(r["predicted"]), float(r["realised"])) for r in csv.DictReader(f)]
    if not rows:
        sys.exit(f"plot_calibration.py: {path} has no decisions")
    return rows


def bins(rows):
    ordered = sorted(rows, key=lambda r: r[1])
    n = len(ordered)
    out = []
    for b in range(BINS):
        part = ordered[n * b // BINS:n * (b + 1) // BINS]
        if part:
            out.append((sum(r[1] for r in part) / len(part), sum(r[2] for r in part) / len(part)))
    return out


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    paths, out = argv[1:-1], argv[-1]
    fig, axes = plt.subplots(1, len(paths), figsize=(3.2 * len(paths), 3.4), squeeze=False)
    for ax, path in zip(axes[0], paths):
        rows = load(path)
        b = bins(rows)
        starts = [r for r in rows if r[0] == 0]
        top = max(1.05, max(r[2] for r in rows), max(r[1] for r in rows))
        ax.plot([0, top], [0, top], color="0.7", lw=1)
        ax.scatter([r[1] for r in starts], [r[2] for r in starts], s=6, alpha=0.35, color="tab:orange",
                   label="episode starts")
        ax.plot([p for p, _ in b], [r for _, r in b], "o-", color="tab:blue", label="deciles (all decisions)")
        name = os.path.splitext(os.path.basename(path))[0]
        ax.set_title(name.replace("exp", "exp ") if name.startswith("exp") else name, fontsize=10)
        ax.set_xlabel("predicted cost-to-go")
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("realised cost-to-go")
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(sys.argv)
