#!/usr/bin/env python3
"""Which of the reproduction's runs are intermittent (sigma_p/p >= jamrheo.run.INTERMITTENT_SIGMA), and
what the transient cut did to their means: the reported p against the mean over the run after its
first half strain (the start from rest is over by then in every run looked at).

    python bench/intermittent_cuts.py > bench/results/intermittent_cuts.txt

From the records alone (bench/results/reproduction/points), seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from jamrheo.reproduce import PAPER_PHI_C
from jamrheo.run import INTERMITTENT_SIGMA
from jamrheo.sweep.records import iter_records

ROOT = Path(__file__).resolve().parent.parent
POINTS = ROOT / "bench" / "results" / "reproduction" / "points"
AFTER = 0.5  # strain


def main() -> int:
    recs = [r for r in iter_records(POINTS) if r.get("result")]
    sig = np.array([float(r["result"]["sigma_p_over_p"]) for r in recs])
    print(f"{len(recs)} records; sigma_p/p >= {INTERMITTENT_SIGMA:g} in {int((sig >= INTERMITTENT_SIGMA).sum())}")
    far = [
        (s, r)
        for s, r in zip(sig, recs)
        if abs(r["config"]["phi"] - PAPER_PHI_C[round(float(r["config"]["mu"]), 1)]) > 0.01 + 1e-9
    ]
    top = max(far, key=lambda x: x[0])
    c = top[1]["config"]
    print(
        f"largest sigma_p/p farther than 0.01 from phi_c: {top[0]:.2f} "
        f"(mu {c['mu']}, phi {c['phi']}, rate {c['rate']:g}, N {c['n']})"
    )
    print()
    print(
        "| mu | phi | gamma_hat | N | e | contact | sigma_p/p | p reported | stated error | cut (strain) | "
        f"mean p after {AFTER} strain / reported |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = sorted(
        (r for s, r in zip(sig, recs) if s >= INTERMITTENT_SIGMA),
        key=lambda r: (r["config"]["mu"], r["config"]["phi"], r["config"]["rate"], r["config"]["n"]),
    )
    for r in rows:
        c, res, s = r["config"], r["result"], r["series"]
        st, p = np.asarray(s["strain"]), np.asarray(s["p"])
        after = float(np.mean(p[st >= AFTER])) / res["p"]
        print(
            f"| {c['mu']} | {c['phi']} | {c['rate']:g} | {c['n']} | {c['e']} | {c['contact']} | "
            f"{res['sigma_p_over_p']:.2f} | {res['p']:.3g} | {100 * res['p_err'] / res['p']:.0f} % | "
            f"{res['transient_strain']:.2f} of {res['strain']:.1f} | {after:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
