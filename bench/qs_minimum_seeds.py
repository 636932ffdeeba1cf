#!/usr/bin/env python3
"""Is the shallow minimum of the quasi-static isochores near gamma_hat = 1e-3 seed noise?

At mu = 1, phi = 0.601 the campaign's p falls from 1e-4 to 1e-3 by 10 % (0.0196, 0.0185, 0.0176)
and rises again by 1e-2. This reruns the two ends with other seeds (same state point and run
control as the campaign's records) and prints the drop per seed.

    python bench/qs_minimum_seeds.py [--seeds 2] [--workers 2]   # cache: bench/results/qs_minimum_seeds.json
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from campaign_seeds import campaign_record, rerun

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench/results/qs_minimum_seeds.json"
MU, PHI, RATES = 1.0, 0.601, (1e-4, 1e-3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="2")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    done = json.loads(OUT.read_text()) if OUT.exists() else {}
    recs = {r: campaign_record(MU, PHI, r) for r in RATES}
    for r, rec in recs.items():  # seed 1 is the campaign's own run
        done.setdefault(f"{r:g}", {"1": {k: rec["result"][k] for k in ("p", "p_err", "strain", "converged")}})
    jobs = [(r, (recs[r], int(s))) for s in a.seeds.split(",") for r in RATES if s not in done[f"{r:g}"]]
    with ProcessPoolExecutor(a.workers) as pool:
        for (r, _job), res in zip(jobs, pool.map(rerun, [j for _, j in jobs]), strict=True):
            done[f"{r:g}"][str(res["seed"])] = res
            OUT.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
    print(f"mu = {MU:g}, phi = {PHI:g}: p at {RATES[0]:g} and {RATES[1]:g}, and the drop")
    lo, hi = done[f"{RATES[0]:g}"], done[f"{RATES[1]:g}"]
    for s in sorted(set(lo) & set(hi), key=int):
        a0, a1 = lo[s], hi[s]
        err = ((a0["p_err"] / a0["p"]) ** 2 + (a1["p_err"] / a1["p"]) ** 2) ** 0.5
        print(
            f"seed {s}: {a0['p']:.4g} ({a0['p_err'] / a0['p']:.1%}), {a1['p']:.4g} ({a1['p_err'] / a1['p']:.1%}): "
            f"{a1['p'] / a0['p'] - 1:+.1%} +- {err:.1%}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
