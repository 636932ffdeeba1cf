"""How far a sequentially stopped auto run's stated error undercounts the seed scatter, by regime and run length.

    python bench/auto_honesty.py > bench/results/auto_honesty.txt

From the auto groups of bench/auto_validation.py (8 seeds each, v2 on): per group the ratio of the seed
scatter of p (and of tau) to the rms stated error, then pooled over groups as sqrt(mean(var / err^2)), the
way the tables' pooled factor is (jamrheo.auto.pooled_honesty), near phi_c (as jamrheo.auto.regime_of
calls it, the plan's own test) and away from it, in bins of the runs' median strain.  An 8-seed ratio is uncertain by about 25 %;
the pooled values' errors here are the spread over groups / sqrt(groups), a group (p and tau
averaged, since they are correlated) one sample.
"""

from __future__ import annotations

import json
import math

import numpy as np
from auto_validation import AUTO_SEEDS, AUTO_TARGETS, OUT, POINTS

from jamrheo.auto import regime_of

#: The versions run with 8 seeds a target (v1 had four).
VERSIONS = tuple(v for v, seeds in AUTO_SEEDS.items() if len(seeds) >= 8)
#: Bins of the runs' median strain, then all together (runs at the 40-strain cap end a chunk's
#: rounding past 40, so the last bin reaches 41).
BINS = ((0.0, 10.0), (10.0, 20.0), (20.0, 41.0))
ALL = (0.0, math.inf)


def groups() -> list[dict]:
    """One entry per distinct group: versions whose plan did not change at a point ran the same seeds
    with the same settings, so their runs (and ratios) repeat and are counted once."""
    out = []
    seen: set[tuple[float, ...]] = set()
    for name, runs in json.loads(OUT.read_text()).items():
        state = POINTS[name]
        near = regime_of(state["phi"], state["rate"], state["mu"])[1]
        for ver in VERSIONS:
            for target in AUTO_TARGETS:
                rs = [r for k, r in runs.items() if k.startswith(f"{ver} {target:g} ")]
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
                out.append({"point": name, "version": ver, "target": target, "near": near, "strain": strain, **q})
    return out


def main() -> None:
    gs = groups()
    print(
        f"{len(gs)} distinct auto groups of 8 seeds ({', '.join(VERSIONS)}); pooled ratio = sqrt(mean over groups of var/err^2, p and tau averaged)"
    )
    print("| where | median strain | groups | pooled ratio | +- | median group ratio (p) | groups above 1.74 (p) |")
    print("|---|---|---|---|---|---|---|")
    for near in (True, False):
        for lo, hi in BINS + (ALL,):
            sel = [g for g in gs if g["near"] == near and lo <= g["strain"] < hi]
            if not sel:
                continue
            # p and tau of one group are correlated: a group (the mean of its two) is one sample
            q = np.array([0.5 * (g["p"] + g["tau"]) for g in sel])
            pooled = math.sqrt(q.mean())
            err = 0.5 * q.std(ddof=1) / math.sqrt(len(q)) / pooled if len(q) > 1 else math.nan
            rp = np.sqrt([g["p"] for g in sel])
            span = "all" if (lo, hi) == ALL else f"{lo:g}-{min(hi, 40):g}"
            print(
                f"| {'near phi_c' if near else 'away'} | {span} | {len(sel)} | {pooled:.2f} | {err:.2f} "
                f"| {np.median(rp):.2f} | {(rp > 1.74).sum()} |"
            )


if __name__ == "__main__":
    main()
