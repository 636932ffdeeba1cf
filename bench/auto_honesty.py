"""How far a sequentially stopped auto run's stated error undercounts the seed scatter, by regime and run length.

    python bench/auto_honesty.py --versions auto2,auto3,auto4,auto5,auto6 > bench/results/auto_honesty.txt
    python bench/auto_honesty.py            # every version with 8 seeds a target (v7's runs too); ~40 s

The committed table is of the groups the v7 tables were fitted to (v2-v6).

From the auto groups of bench/auto_validation.py (8 seeds each, v2 on): per group the ratio of the seed
scatter of p (and of tau) to the rms stated error, then pooled over groups as sqrt(mean(var / err^2)), the
way the tables' pooled factor is (jamrheo.auto.pooled_honesty), near phi_c (as jamrheo.auto.regime_of
calls it, the plan's own test) and away from it, in bins of the runs' median strain.  An 8-seed ratio is uncertain by about 25 %;
the pooled values' errors here are the spread over groups / sqrt(groups), a group (p and tau
averaged, since they are correlated) one sample.

Then whether the groups differ beyond 8-seed sampling: a random-effects fit in which a group's true
ratio r has ln r normal about a line in ln(N strain) (the run's particle-strains, a count of its
independent samples) with a spread between groups, and the observed var/err^2 is r^2 chi2_k / k
(k = seeds - 1).  Its likelihood ratios say whether the spread and the run-length trend are resolved;
the 90th percentile of r it gives is a factor that bounds the groups, not their mean; and a
leave-one-point-out check (fit without a state point's groups, then the tail probability of each of
its groups under that fit) says whether the bound holds at points it was not fitted to.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from auto_validation import AUTO_SEEDS, AUTO_TARGETS, OUT, POINTS

from jamrheo.analysis.honesty import HonestyGroup, fit_trend, tail_probability, variance_ratio
from jamrheo.auto import regime_of

#: The versions run with 8 seeds a target (v1 had four).
VERSIONS = tuple(v for v, seeds in AUTO_SEEDS.items() if len(seeds) >= 8)
#: Bins of the runs' median strain, then all together (runs at the 40-strain cap end a chunk's
#: rounding past 40, so the last bin reaches 41).
BINS = ((0.0, 10.0), (10.0, 20.0), (20.0, 41.0))
ALL = (0.0, math.inf)


def parse_versions(text: str) -> tuple[str, ...]:
    """``--versions`` of this script and of bench/auto_tables.py: a comma-separated subset of VERSIONS."""
    vers = tuple(text.split(","))
    if not set(vers) <= set(VERSIONS):
        raise SystemExit(f"--versions: not all of {vers} ran 8 seeds a target ({', '.join(VERSIONS)} did)")
    return vers


def groups(versions: tuple[str, ...] = VERSIONS) -> list[dict]:
    """One entry per distinct group of ``versions``: versions whose plan did not change at a point ran
    the same seeds with the same settings, so their runs (and ratios) repeat and are counted once."""
    out = []
    seen: set[tuple[float, ...]] = set()
    for name, runs in json.loads(OUT.read_text()).items():
        state = POINTS[name]
        near = regime_of(state["phi"], state["rate"], state["mu"])[1]
        for ver in versions:
            for target in AUTO_TARGETS:
                rs = [r for k, r in runs.items() if k.startswith(f"{ver} {target:g} ")]
                ident = tuple(sorted(r["p"] for r in rs))
                if len(rs) < 6 or ident in seen:
                    continue
                seen.add(ident)
                q = {o: variance_ratio([r[o] for r in rs], [r[f"{o}_err"] for r in rs]) for o in ("p", "tau")}
                strain = float(np.median([r["strain"] for r in rs]))
                n = float(np.median([r["n"] for r in rs]))
                out.append(
                    {"point": name, "version": ver, "target": target, "near": near, "strain": strain, "n": n}
                    | {"seeds": len(rs), **q}
                )
    return out


def _as_groups(gs: list[dict], obs: str) -> list[HonestyGroup]:
    return [HonestyGroup(g[obs], g["seeds"], g["n"], g["strain"]) for g in gs]


def spread_report(gs: list[dict]) -> None:
    print()
    print(
        "Random effects (jamrheo.analysis.honesty): ln r = ln r_ref + slope ln(N strain / 2e4) + spread z; "
        "2 dNLL of the spread (against none) and of the trend (against a constant with spread): about 2.7 is "
        "p = 0.1, 6.6 p = 0.01"
    )
    print(
        "| where | obs | r_ref | slope | spread of ln r | 2 dNLL spread | 2 dNLL trend | r90, N 2000 x 10 | x 20 | N 500 x 9 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for near in (True, False):
        sel = [g for g in gs if g["near"] == near]
        for obs in ("p", "tau"):
            hg = _as_groups(sel, obs)
            f = fit_trend(hg)
            f0 = fit_trend(hg, spread=False)
            fc = fit_trend(hg, trend=False)
            print(
                f"| {'near phi_c' if near else 'away'} | {obs} | {f.r_ref:.2f} | {f.slope:+.2f} ± {f.slope_err:.2f} "
                f"| {f.spread:.2f} | {2 * (f0.nll - f.nll):.1f} | {2 * (fc.nll - f.nll):.1f} "
                f"| {f.upper(2000, 10):.2f} | {f.upper(2000, 20):.2f} | {f.upper(500, 9):.2f} |"
            )
    print()
    print(
        "Leave one point out: each state point's groups against the fit to the others' (tail probability of "
        "their var/err^2; a calibrated fit puts a tenth of them below 0.1 and a tenth above 0.9)"
    )
    print("| where | obs | groups | tail < 0.1 | tail > 0.9 |")
    print("|---|---|---|---|---|")
    for near in (True, False):
        sel = [g for g in gs if g["near"] == near]
        for obs in ("p", "tau"):
            tails = []
            for point in sorted({g["point"] for g in sel}):
                f = fit_trend(_as_groups([g for g in sel if g["point"] != point], obs))
                tails += [tail_probability(f, g) for g in _as_groups([g for g in sel if g["point"] == point], obs)]
            t = np.array(tails)
            print(f"| {'near phi_c' if near else 'away'} | {obs} | {len(t)} | {(t < 0.1).sum()} | {(t > 0.9).sum()} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--versions", default=",".join(VERSIONS), help="comma-separated auto versions (8 seeds each)")
    vers = parse_versions(ap.parse_args().versions)
    gs = groups(vers)
    print(
        f"{len(gs)} distinct auto groups of 8 seeds ({', '.join(vers)}); pooled ratio = sqrt(mean over groups of var/err^2, p and tau averaged)"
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
    spread_report(gs)


if __name__ == "__main__":
    main()
