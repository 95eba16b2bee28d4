#!/usr/bin/env python3
"""Draws success against a robot's latency, with and without the lead:
the sslrl-eval --json files of a latency sweep (expE.latencyL.json,
expE.latencyL.lead.json; latency 0 is expE.latency0.json), one line per
experiment, the 95 % Wilson interval as error bars.

usage: plot_latency.py SWEEP_DIR OUT.png
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import json
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NAME = re.compile(r"^exp(\d)\.latency(\d+)(\.lead)?\.json$")


def load(folder):
    """{(exp, lead): [(latency_ms, rate, lo, hi), ...]} sorted by latency."""
    runs = {}
    for f in sorted(os.listdir(folder)):
        m = NAME.match(f)
        if not m:
            continue
        with open(os.path.join(folder, f)) as fh:
            try:
                r = json.load(fh)
            except json.JSONDecodeError:
                sys.exit(f"plot_latency.py: {f}: not an sslrl-eval --json file (still running?)")
        exp, ms, lead = int(m.group(1)), int(m.group(2)), m.group(3) is not None
        point = (ms, 100 * r["success_rate"], 100 * r["wilson95"][0], 100 * r["wilson95"][1])
        runs.setdefault((exp, lead), []).append(point)
        if ms == 0:  # no latency: the same point with and without the lead
            runs.setdefault((exp, True), []).append(point)
    return {k: sorted(v) for k, v in runs.items()}


def main(argv):
    if len(argv) != 3:
        sys.exit(__doc__)
    runs = load(argv[1])
    if not runs:
        sys.exit(f"plot_latency.py: no expE.latencyL[.lead].json in {argv[1]}")
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (exp, lead), pts in sorted(runs.items()):
        x = [p[0] + (1.0 if lead else 0.0) for p in pts]  # side by side
        y = [p[1] for p in pts]
        err = [[p[1] - p[2] for p in pts], [p[3] - p[1] for p in pts]]
        ax.errorbar(x, y, yerr=err, color=colours[(exp - 1) % len(colours)], ls="--" if lead else "-",
                    marker="o" if lead else "s", ms=4, capsize=2,
                    label=f"exp {exp}" + (", led" if lead else ""))
    ax.set_xlabel("latency: a command acts this late (ms)")
    ax.set_ylabel("goals, 500 test episodes (%)")
    ax.set_title("Division B, SSL robot: sslrl-eval --latency-ms L [--lead]")
    ax.grid(alpha=0.3)
    ax.legend(ncol=2, fontsize=7)
    fig.tight_layout()
    fig.savefig(argv[2], dpi=110)


if __name__ == "__main__":
    main(sys.argv)
