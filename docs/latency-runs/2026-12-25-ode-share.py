"""Reads the rows the ODE-share bench writes (2026-12-25-ode-share.patch:
exp, regime, decision ms, ms inside dWorldStep, dWorldStep calls,
rollouts; the fastest of --repeat runs) and prints, per experiment and
regime, the p99 and the worst decision with and without the time inside
ODE's step, and ODE's share of the three slowest decisions.
Usage: python3 2026-12-25-ode-share.py FILE.csv"""
import collections
import csv
import sys

rows = collections.defaultdict(list)
for e, g, t, o, n, r in list(csv.reader(open(sys.argv[1])))[1:]:
    rows[(int(e), g)].append((float(t), float(o), int(n), int(r)))


def q(a, p):
    a = sorted(a)
    return a[int(p * (len(a) - 1))]


print("exp regime p99_ms p99_without_ode max_ms max_without_ode ode_share_slowest3 steps_slowest3")
for k in sorted(rows):
    v = rows[k]
    t = [x[0] for x in v]
    w = [x[0] - x[1] for x in v]
    slow = sorted(v)[-3:]
    share = 100 * sum(x[1] for x in slow) / sum(x[0] for x in slow)
    print(k[0], k[1], "%.3f %.3f %.3f %.3f %.0f%%" % (q(t, .99), q(w, .99), max(t), max(w), share),
          [x[2] for x in slow])
