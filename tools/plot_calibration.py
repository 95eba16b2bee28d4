#!/usr/bin/env python3
"""Draws reliability diagrams from sslrl-eval --calibration-csv files: for
each file, the decisions sorted by predicted cost-to-go into ten equal-count
bins, mean realised against mean predicted (a calibrated value lies on the
diagonal), and the episodes' first decisions as dots; for a file whose
weights carry a value calibration (a "calibrated" column), its calibrated
costs' deciles too.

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
    """(step, predicted, realised, calibrated or None) per decision."""
    with open(path, newline="") as f:
        rows = [(int(r["step"]), float(r["predicted"]), float(r["realised"]),
                 float(r["calibrated"]) if r.get("calibrated") else None) for r in csv.DictReader(f)]
    if not rows:
        sys.exit(f"plot_calibration.py: {path} has no decisions")
    return rows


def bins(pairs):
    """Ten equal-count bins of (predicted, realised) by predicted: their means."""
    ordered = sorted(pairs)
    n = len(ordered)
    out = []
    for b in range(BINS):
        part = ordered[n * b // BINS:n * (b + 1) // BINS]
        if part:
            out.append((sum(p for p, _ in part) / len(part), sum(r for _, r in part) / len(part)))
    return out


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    paths, out = argv[1:-1], argv[-1]
    fig, axes = plt.subplots(1, len(paths), figsize=(3.2 * len(paths), 3.4), squeeze=False)
    for ax, path in zip(axes[0], paths):
        rows = load(path)
        b = bins([(r[1], r[2]) for r in rows])
        starts = [r for r in rows if r[0] == 0]
        calibrated = rows[0][3] is not None
        top = max(1.05, max(r[2] for r in rows), max(r[1] for r in rows),
                  max(r[3] for r in rows) if calibrated else 0)
        ax.plot([0, top], [0, top], color="0.7", lw=1)
        ax.scatter([r[1] for r in starts], [r[2] for r in starts], s=6, alpha=0.35, color="tab:orange",
                   label="episode starts (value)")
        ax.plot([p for p, _ in b], [r for _, r in b], "o-", color="tab:blue", label="deciles of the value")
        if calibrated:
            c = bins([(r[3], r[2]) for r in rows])
            ax.plot([p for p, _ in c], [r for _, r in c], "s-", color="tab:green",
                    label="deciles of the calibrated cost")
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
