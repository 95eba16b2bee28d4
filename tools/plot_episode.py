#!/usr/bin/env python3
"""Draws an episode written by sslrl-episode as a PNG: the field, the goal,
the defense area, and the ball, robot and keeper trajectories (like the
paper's Figures 9 and 11).

usage: plot_episode.py EPISODE.csv OUT.png [--title TEXT]
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import argparse
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Arc, Circle, Rectangle  # noqa: E402


def read(path):
    header, rows = None, []
    with open(path) as f:
        first = f.readline()
        if not first.startswith("#"):
            sys.exit(f"{path}: not an sslrl-episode file")
        header = first[1:].split()
        for r in csv.DictReader(f):
            rows.append(r)
    if not rows:
        sys.exit(f"{path}: no steps")
    meta = dict(zip(header[0::2], header[1::2]))
    return meta, rows


def field(ax, length, width, goal):
    hx, hy = length / 2, width / 2
    ax.add_patch(Rectangle((-hx, -hy), length, width, fill=False, lw=1.2, color="white"))
    ax.plot([0, 0], [-hy, hy], color="white", lw=0.8)
    ax.add_patch(Circle((0, 0), 0.5, fill=False, color="white", lw=0.8))
    for side in (-1, 1):
        gx = side * hx
        ax.add_patch(Rectangle((gx if side > 0 else gx - 0.18, -goal / 2), 0.18, goal,
                               fill=False, color="black", lw=2))
        # 2012 defense area: quarter circles r = 0.8 about the posts' stretch of 0.35 m
        r, st = 0.8, 0.35
        ang = (90, 180) if side > 0 else (0, 90)
        ax.add_patch(Arc((gx, st / 2), 2 * r, 2 * r, theta1=ang[0], theta2=ang[1], color="white", lw=0.8))
        ang = (180, 270) if side > 0 else (270, 360)
        ax.add_patch(Arc((gx, -st / 2), 2 * r, 2 * r, theta1=ang[0], theta2=ang[1], color="white", lw=0.8))
        ax.plot([gx - side * r] * 2, [-st / 2, st / 2], color="white", lw=0.8)
    ax.set_xlim(-hx - 0.3, hx + 0.3)
    ax.set_ylim(-hy - 0.3, hy + 0.3)
    ax.set_aspect("equal")
    ax.set_facecolor("#2e7d32")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("png")
    ap.add_argument("--title", default=None)
    a = ap.parse_args()
    meta, rows = read(a.csv)
    dims = meta.get("field", "6.050x4.050").split("x")
    length, width = float(dims[0]), float(dims[1])
    goal = float(meta.get("goal", "0.7"))
    f = lambda k: [float(r[k]) for r in rows]  # noqa: E731
    bx, by, rx, ry, rh = f("bx"), f("by"), f("rx"), f("ry"), f("rh")
    fig, ax = plt.subplots(figsize=(9, 6.2))
    field(ax, length, width, goal)
    ax.plot(bx, by, "-", color="orange", lw=1.5, label="ball")
    ax.plot(rx, ry, "-", color="#1565c0", lw=1.5, label="robot")
    step = max(1, len(rows) // 25)
    for i in range(0, len(rows), step):
        ax.add_patch(Circle((rx[i], ry[i]), 0.09, fill=False, color="#1565c0", lw=0.6, alpha=0.6))
        ax.plot([rx[i], rx[i] + 0.12 * math.cos(rh[i])], [ry[i], ry[i] + 0.12 * math.sin(rh[i])],
                color="#0d47a1", lw=0.8)
    ax.add_patch(Circle((bx[0], by[0]), 0.03, color="orange"))
    ax.add_patch(Circle((rx[0], ry[0]), 0.09, color="#1565c0", alpha=0.8))
    if int(rows[0]["keeper"]) != 0:
        kx, ky = f("kx"), f("ky")
        ax.plot(kx, ky, "-", color="#c62828", lw=1.5, label="keeper")
        ax.add_patch(Circle((kx[-1], ky[-1]), 0.09, color="#c62828", alpha=0.8))
    for i, r in enumerate(rows):
        if r["kick"] == "1":
            ax.plot(rx[i], ry[i], "*", color="yellow", ms=14, mec="black", label="kick")
    outcome = rows[-1]["outcome"]
    ttl = a.title or f"experiment {meta.get('experiment')} seed {meta.get('seed')} ({meta.get('policy')})"
    ax.set_title(f"{ttl}: {outcome} after {float(rows[-1]['t']):.2f} s")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_xlabel("x (m), attacking +x")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
