#!/usr/bin/env python3
"""Draws how long decisions take: the rows `sslrl-bench --csv` writes
(exp, regime, ms, rollouts), one panel a regime (far, near, touch), one
line an experiment, the share of decisions slower than each time (log
scale, so the tail reads), with issue 11's bars: p99 <= 1 ms (the 1 %
line at 1 ms) and no decision over 4 ms. A file with an ode_ms column
(the time inside ODE's dWorldStep, docs/latency-runs/2026-12-25-ode-
share.patch) also gets each experiment's decisions less that time,
dashed.

usage: plot_bench.py BENCH.csv OUT.png [TITLE]
Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3)."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

REGIMES = ("far", "near", "touch")


def load(path):
    """{(regime, exp): ([ms, ...], [ms less ODE, ...] or None)}."""
    out = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            key = (row["regime"], int(row["exp"]))
            times, rest = out.setdefault(key, ([], [] if "ode_ms" in row else None))
            ms = float(row["ms"])
            times.append(ms)
            if rest is not None:
                rest.append(ms - float(row["ode_ms"]))
    return out


def slower_than(times):
    """x, y: y the share of the decisions slower than x (a step each)."""
    xs = sorted(times)
    n = len(xs)
    return xs, [(n - i - 1) / n if i < n - 1 else 0.5 / n for i in range(n)]


def main(argv):
    if len(argv) not in (3, 4):
        sys.stderr.write(__doc__)
        return 2
    data = load(argv[1])
    if not data:
        sys.stderr.write("plot_bench.py: %s has no decisions\n" % argv[1])
        return 1
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), sharex=True, sharey=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, regime in zip(axes, REGIMES):
        for exp in range(1, 7):
            if (regime, exp) not in data:
                continue
            times, rest = data[(regime, exp)]
            c = colours[(exp - 1) % len(colours)]
            ax.step(*slower_than(times), where="post", color=c, label="exp %d" % exp)
            if rest is not None:
                ax.step(*slower_than(rest), where="post", color=c, linestyle="--", linewidth=0.9)
        ax.axhline(0.01, color="grey", linewidth=0.8)
        ax.axvline(1.0, color="grey", linewidth=0.8, linestyle=":")
        ax.axvline(4.0, color="red", linewidth=0.8, linestyle=":")
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 1.05)
        ax.set_title(regime)
        ax.set_xlabel("decision time, ms (one core)")
        ax.grid(True, which="both", alpha=0.25)
    slowest = max(max(times) for times, _ in data.values())
    axes[0].set_xlim(0, max(4.2, 1.03 * slowest))
    axes[0].set_ylabel("share of decisions slower")
    axes[0].legend(loc="lower left", fontsize=8)
    title = argv[3] if len(argv) == 4 else argv[1]
    if any(rest is not None for _, rest in data.values()):
        title += "  (dashed: less the time inside ODE's dWorldStep)"
    fig.suptitle(title + "\nbars: 1 % of decisions over 1 ms (grey), none over 4 ms (red)", fontsize=10)
    fig.tight_layout()
    fig.savefig(argv[2], dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
