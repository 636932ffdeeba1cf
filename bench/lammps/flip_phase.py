#!/usr/bin/env python3
"""LAMMPS's box flips (fix deform ... flip yes, one per unit of strain) against its pressure:
runs the reference deck with the time series written every 20 steps and prints p averaged by
the phase since the last flip (flips at strain 0.5, 1.5, ...), over strain 3-15.

    python bench/lammps/flip_phase.py [--seed 3] [--bins 40]
"""

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import deck  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--seed", type=int, default=3)
ap.add_argument("--bins", type=int, default=40)
a = ap.parse_args()
sc = deck.Scene(seed=a.seed, steps=0, ts_every=20, ts_file="ts.dat", thermo=1000000)
sc.steps = int(round(15.0 * deck.derived(sc)["steps_per_strain"]))
with tempfile.TemporaryDirectory() as tmp:
    deck.run_lammps(sc, tmp, tag="flip")
    d = np.loadtxt(os.path.join(tmp, "ts.dat"), comments="#")
s, p = d[:, 1], d[:, 2]
keep = s >= 3.0
s, p = s[keep], p[keep]
phase = (s - 0.5) % 1.0
rel = [p[(phase >= k / a.bins) & (phase < (k + 1) / a.bins)].mean() / p.mean() for k in range(a.bins)]
print(f"mean p = {p.mean():.6e}; p / mean by phase after a flip ({a.bins} bins):")
print(" ".join(f"{x:.3f}" for x in rel))
for lo, hi in [(0, 0.005), (0.005, 0.02), (0.02, 0.05), (0.5, 0.6)]:
    m = (phase >= lo) & (phase < hi)
    print(f"phase {lo}-{hi}: p / mean = {p[m].mean() / p.mean():.4f} ({m.sum()} samples)")
