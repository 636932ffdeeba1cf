"""How far a sequentially stopped auto run's stated error undercounts the seed scatter, by regime and run length.

    python bench/auto_honesty.py > bench/results/auto_honesty.txt

From the auto groups of bench/auto_validation.py (8 seeds each, v2 on): per group the ratio of the seed
scatter of p (and of tau) to the rms stated error, then pooled over groups as sqrt(mean(var / err^2)), the
way the tables' pooled factor is (jamrheo.auto.pooled_honesty), near phi_c (the validation's three points at
phi_c) and away from it, in bins of the runs' median strain.  An 8-seed ratio is uncertain by about 25 %;
the pooled values' errors here are the spread over groups / sqrt(groups), a group (p and tau
averaged, since they are correlated) one sample.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "bench" / "results" / "auto_validation.json"
NEAR = {"mu0.5 phi0.59 1e-2", "mu0.3 phi0.60 1e-2", "mu1 phi0.585 1e-2"}
VERSIONS = ("auto2", "auto3", "auto4", "auto5", "auto6")
BINS = ((0.0, 10.0), (10.0, 20.0), (20.0, 41.0))


def groups() -> list[dict]:
    """One entry per distinct group: versions whose plan did not change at a point ran the same seeds
    with the same settings, so their runs (and ratios) repeat and are counted once."""
    out = []
    seen: set[tuple[float, ...]] = set()
    for name, runs in json.loads(RUNS.read_text()).items():
        for ver in VERSIONS:
            for target in ("0.02", "0.05"):
                rs = [r for k, r in runs.items() if k.startswith(f"{ver} {target} ")]
                ident = tuple(sorted(r["p"] for r in rs))
                if len(rs) < 6 or ident in seen:
                    continue
                seen.add(ident)
                q = {}
                for obs in ("p", "tau"):
                    v = np.array([r[obs] for r in rs])
                    e = np.array([r[f"{obs}_err"] for r in rs])
                    q[obs] = float(v.var(ddof=1) / np.mean(e**2))
                strain = float(np.median([r["strain"] for r in rs]))
                out.append(
                    {"point": name, "version": ver, "target": target, "near": name in NEAR, "strain": strain, **q}
                )
    return out


def main() -> None:
    gs = groups()
    print(
        f"{len(gs)} distinct auto groups of 8 seeds ({', '.join(VERSIONS)}); pooled ratio = sqrt(mean over groups of var/err^2, p and tau averaged)"
    )
    print("| where | median strain | groups | pooled ratio | +- | median group ratio (p) | groups above 1.74 (p) |")
    print("|---|---|---|---|---|---|---|")
    for near in (True, False):
        for lo, hi in BINS + ((0.0, 41.0),):
            sel = [g for g in gs if g["near"] == near and lo <= g["strain"] < hi]
            if not sel:
                continue
            # p and tau of one group are correlated: a group (the mean of its two) is one sample
            q = np.array([0.5 * (g["p"] + g["tau"]) for g in sel])
            pooled = math.sqrt(q.mean())
            err = 0.5 * q.std(ddof=1) / math.sqrt(len(q)) / pooled if len(q) > 1 else math.nan
            rp = np.sqrt([g["p"] for g in sel])
            span = "all" if (lo, hi) == (0.0, 41.0) else f"{lo:g}-{min(hi, 40):g}"
            print(
                f"| {'near phi_c' if near else 'away'} | {span} | {len(sel)} | {pooled:.2f} | {err:.2f} "
                f"| {np.median(rp):.2f} | {(rp > 1.74).sum()} |"
            )


if __name__ == "__main__":
    main()
