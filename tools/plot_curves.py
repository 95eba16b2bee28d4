#!/usr/bin/env python3
"""Draws the learning curves of sslrl-train (--curve CSV files) like the
paper's Figure 7: the success rate of the greedy test episodes played after
every training round, as a moving average over the last 100 tests.

usage: plot_curves.py CURVE_DIR_OR_FILES... OUT.png
A directory stands for its exp1.csv ... exp6.csv.
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PAPER = {1: (99, 35), 2: (96, 30), 3: (76, 65), 4: (52, 40), 5: (40, 30), 6: (20, 35)}


def files(args):
    out = []
    for a in args:
        if os.path.isdir(a):
            out += [os.path.join(a, f"exp{e}.csv") for e in range(1, 7) if os.path.exists(os.path.join(a, f"exp{e}.csv"))]
        else:
            out.append(a)
    return out


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    paths, png = files(sys.argv[1:-1]), sys.argv[-1]
    if not paths:
        sys.exit("plot_curves.py: no curve files found")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharey=True)
    for ax in axes.flat:
        ax.set_visible(False)
    for path in paths:
        name = os.path.basename(path)
        e = int(name[3]) if name.startswith("exp") and name[3].isdigit() else 1
        with open(path) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            continue
        ax = axes.flat[e - 1]
        ax.set_visible(True)
        ep = [int(r["episode"]) for r in rows]
        rate = [100 * float(r["running_rate"]) for r in rows]
        ax.plot(ep, rate, color="#1565c0", label="sslrl (running, last 100 tests)")
        p, n = PAPER[e]
        ax.axhline(p, color="#c62828", ls="--", lw=1, label=f"paper: {p} % after {n} episodes")
        ax.set_title(f"experiment {e}")
        ax.set_xlabel("training round (episode)")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for ax in axes[:, 0]:
        ax.set_ylabel("success rate (%)")
    fig.tight_layout()
    fig.savefig(png, dpi=100)


if __name__ == "__main__":
    main()
