#!/usr/bin/env python3
"""Where a refit model misses by more than 10 %: next to phi_c or away from it, and how tight the data are there.

    python bench/refit_misses.py [bench/results/model_fit_collapse.json] [--within 0.01] [--min-rate 1e-4]

Reads the model file's own data selection (the campaign's records and its `where`) and prints the counts, then every miss farther than `--within` from the paper's phi_c(mu) with its stated error: a miss
with a tight error is the form's, one with a loose error may be the data's.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from jamrheo.analysis import table as T
from jamrheo.analysis.refit import GlobalModel
from jamrheo.reproduce import PAPER_PHI_C

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", nargs="?", default=str(ROOT / "bench" / "results" / "model_fit_collapse.json"))
    ap.add_argument("--within", type=float, default=0.01, help="'next to phi_c': |phi - phi_c(mu)| <= this")
    ap.add_argument("--min-rate", dest="min_rate", type=float, help="leave out points below this gamma_hat")
    args = ap.parse_args()
    doc = json.loads(Path(args.model).read_text())
    model = GlobalModel.from_json(args.model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = T.load(ROOT / doc["data"]["path"], where=doc["data"]["where"])
    if len(t.p) != doc["data"]["rows"]:
        print(f"note: {len(t.p)} points in the records, {doc['data']['rows']} in the fit (records added since)")
    if args.min_rate is not None:  # e.g. the rates every mu has, without a stage still running
        t = t.select(t.rate >= args.min_rate * (1 - 1e-9))
        print(f"note: {len(t.p)} of them at gamma_hat >= {args.min_rate:g}")
    dp = model.pressure_at(t.phi, t.mu, t.rate) / t.p - 1
    dtau = model.shear_stress_at(t.phi, t.mu, t.rate) / t.tau - 1
    miss = (np.abs(dp) > 0.1) | (np.abs(dtau) > 0.1)
    err = t.p_err / t.p
    near = np.array([abs(ph - PAPER_PHI_C[round(float(mu), 1)]) <= args.within + 1e-9 for ph, mu in zip(t.phi, t.mu)])
    low = t.rate <= 3.3e-4
    print(f"{len(t.p)} points; {miss.sum()} miss p or tau by more than 10 %")
    print(
        f"  next to phi_c (within {args.within}): {(miss & near).sum()}, of them at gamma_hat <= 3.2e-4: {(miss & near & low).sum()}"
    )
    print(
        f"  away from phi_c: {(miss & ~near).sum()}, of them with a stated p error under 2 %: {(miss & ~near & (err < 0.02)).sum()}"
    )
    print(
        f"  stated p error above 5 %: {(miss & (err > 0.05)).sum()} of the misses, {(err > 0.05).sum()} of all points"
    )
    print("away from phi_c:")
    for k in np.flatnonzero(miss & ~near):
        print(
            f"  mu {t.mu[k]:<4} phi {t.phi[k]:<6} rate {t.rate[k]:<8g} model/data - 1: p {dp[k]:+.2f} tau {dtau[k]:+.2f}"
            f"  (stated p error {100 * err[k]:.1f} %)"
        )


if __name__ == "__main__":
    main()
