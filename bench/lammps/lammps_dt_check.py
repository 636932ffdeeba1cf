#!/usr/bin/env python3
"""LAMMPS reference run at a chosen dt (the deck of compare_lammps.py --physics), for the
time-step check of the phi 0.60 comparison. Prints mean p and tau over strain 3-15.

    python bench/lammps/lammps_dt_check.py --seed 3 --dt-frac 100 [--out FILE.json]

Pair it with `start_from_lammps.py --seed 3 --dt-frac 100` (jamrheo from the same start).
"""

import argparse
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import deck  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--seed", type=int, default=3)
ap.add_argument("--dt-frac", type=float, default=100.0)
ap.add_argument("--strain", type=float, default=15.0)
ap.add_argument("--discard", type=float, default=3.0)
ap.add_argument("--out", default=None)
a = ap.parse_args()
sc = deck.Scene(seed=a.seed, dt_frac=a.dt_frac, steps=0, ts_every=100, ts_file="ts.dat", thermo=1000000)
sc.steps = int(round(a.strain * deck.derived(sc)["steps_per_strain"]))
with tempfile.TemporaryDirectory() as tmp:
    r = deck.run_lammps(sc, tmp, tag="dt")
    d = np.loadtxt(os.path.join(tmp, "ts.dat"), comments="#")
m = d[:, 1] >= a.discard
out = {
    "engine": "LAMMPS (deck.py)",
    "seed": a.seed,
    "dt_over_tc": 1.0 / a.dt_frac,
    "strain": a.strain,
    "discarded_strain": a.discard,
    "p": float(d[m, 2].mean()),
    "tau": float(d[m, 3].mean()),
    "loop_time_s": r["loop_time"],
}
print(json.dumps(out, indent=1))
if a.out:
    with open(a.out, "w") as f:
        json.dump(out, f, indent=1)
