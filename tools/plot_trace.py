#!/usr/bin/env python3
"""Draws predicted against recorded 50 ms steps of a grSim trace (the
--steps output of sslrl-trace): for a few segments, the robot's and the
ball's recorded paths (grSim) and each step's one-step prediction of the
model, plus the error distribution of every step.

usage: plot_trace.py STEPS.csv OUT.png [--segments N] [--title TEXT]
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import argparse
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("steps")
    ap.add_argument("out")
    ap.add_argument("--segments", type=int, default=6)
    ap.add_argument("--title", default="SSL robot model against grSim, one 50 ms step at a time")
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.steps)))
    if not rows:
        sys.exit(f"{a.steps}: no steps")
    segs = sorted({int(r["segment"]) for r in rows})
    # segments of every kind (the recorder cycles through six)
    show = [s for s in segs if s % 6 in (0, 2, 3, 4, 5, 1)][: a.segments]
    fig = plt.figure(figsize=(14, 7))
    grid = fig.add_gridspec(2, 4)
    for i, seg in enumerate(show[:6]):
        ax = fig.add_subplot(grid[i // 3, i % 3])
        rs = [r for r in rows if int(r["segment"]) == seg]
        f = lambda k: [float(r[k]) for r in rs]  # noqa: E731
        ax.plot(f("rx1"), f("ry1"), "-", color="tab:blue", lw=1.5, label="robot, grSim")
        ax.plot(f("bx1"), f("by1"), "-", color="tab:orange", lw=1.5, label="ball, grSim")
        ax.plot(f("prx"), f("pry"), "x", color="navy", ms=4, label="robot, model (one step)")
        ax.plot(f("pbx"), f("pby"), "+", color="darkred", ms=5, label="ball, model (one step)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"segment {seg}", fontsize=9)
        ax.tick_params(labelsize=7)
        if i == 0:
            ax.legend(fontsize=7, loc="best")
    ax = fig.add_subplot(grid[:, 3])
    er = sorted(1e3 * math.hypot(float(r["prx"]) - float(r["rx1"]), float(r["pry"]) - float(r["ry1"])) for r in rows)
    moving = [r for r in rows if math.hypot(float(r["bx1"]) - float(r["bx0"]), float(r["by1"]) - float(r["by0"])) > 0.002]
    eb = sorted(1e3 * math.hypot(float(r["pbx"]) - float(r["bx1"]), float(r["pby"]) - float(r["by1"])) for r in moving)
    for v, lab in ((er, "robot"), (eb, "moving ball")):
        ax.plot(v, [(k + 1) / len(v) for k in range(len(v))], label=f"{lab} (median {v[len(v) // 2]:.1f} mm)")
    ax.set_xscale("log")
    ax.set_xlabel("one-step position error (mm)")
    ax.set_ylabel("share of steps")
    ax.axvline(5, color="grey", ls=":")
    ax.axvline(15, color="grey", ls="--")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle(a.title)
    fig.tight_layout()
    fig.savefig(a.out, dpi=90)


if __name__ == "__main__":
    main()
