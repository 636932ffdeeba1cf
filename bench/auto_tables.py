"""Build the measured tables of the auto settings (python/jamrheo/data/auto_tables.json).

    python bench/auto_tables.py [--out PATH] [--honesty-trend [--versions V,..] [--exclude-point NAME]] [--base TABLES]

From saved runs only: the tradeoff study's records (time-step and finite-size bias), the
reproduction campaign's records (error amplitude and transient per regime) and the near-phi_c
error-honesty runs (ratio of seed scatter to stated error).  Rerun it when those grow, and run
bench/auto_validation.py on the result before it replaces the package's tables: the rebuild of
2026-12 (v6) chose plans whose runs missed their target near phi_c and was not adopted
(docs/tradeoff.md).

``--honesty-trend`` adds the trend of the honesty ratio with a run's particle-strains, fitted to the
auto validation's groups of sequentially stopped runs (bench/auto_honesty.py); ``--exclude-point``
leaves one validation point's groups out (so that the tables a point is validated with were not
fitted to it); ``--base`` takes every other table from a tables file instead of rebuilding them
(v7 = the v6 file plus the trend: one change at a time).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from jamrheo import auto
from jamrheo.sweep.records import read_records

ROOT = Path(__file__).resolve().parent
TRADEOFF = ROOT / "results" / "tradeoff" / "points"
CAMPAIGN = ROOT / "results" / "reproduction" / "points"
HONESTY = ROOT / "results" / "error_honesty.json"
SKIN = ROOT / "results" / "skin_speed.json"  # python bench/skin_cost.py --table ...


def honesty_ratio(path: Path) -> float:
    """Largest ratio, over phi and observable, of the seed scatter of the means to their rms stated error
    (runs of the error-honesty study with the default stopping rule and cap)."""
    runs = json.loads(path.read_text())["runs"]
    groups: dict[tuple[float, str], list[tuple[float, float]]] = {}
    for r in runs.values():
        if r["control"]["max_strain"] != 20.0:
            continue
        for obs in ("p", "tau"):
            res = r["result"]
            groups.setdefault((r["point"]["phi"], obs), []).append((res[obs], res[f"{obs}_err"]))
    ratios = []
    for vals in groups.values():
        if len(vals) < 4:
            continue
        means = np.array([v for v, _ in vals])
        errs = np.array([e for _, e in vals])
        ratios.append(float(means.std(ddof=1) / math.sqrt(np.mean(errs**2))))
    return max(ratios)


def trend_groups(exclude: str | None, versions: str | None) -> list[dict]:
    from auto_honesty import VERSIONS, groups, parse_versions  # noqa: PLC0415 -- only with --honesty-trend

    gs = groups(parse_versions(versions) if versions else VERSIONS)
    if exclude is not None and exclude not in {g["point"] for g in gs}:
        raise SystemExit(f"--exclude-point: {exclude!r} is not a validation point")
    return [g for g in gs if g["point"] != exclude]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(auto.TABLES_PATH))
    ap.add_argument("--honesty-trend", action="store_true", help="fit the honesty trend to the auto groups")
    ap.add_argument("--exclude-point", default=None, help="leave this validation point's groups out of the trend")
    ap.add_argument("--base", default=None, help="take the other tables from this tables file")
    ap.add_argument("--versions", default=None, help="auto versions whose groups the trend is fitted to (all)")
    args = ap.parse_args()
    if args.base is not None:
        if not args.honesty_trend:
            raise SystemExit("--base only makes sense with --honesty-trend")
        tables = json.loads(Path(args.base).read_text())
        gs = trend_groups(args.exclude_point, args.versions)
        tables["honesty_trend"] = auto.honesty_trend(gs)
        tables["sources"] = dict(tables.get("sources", {})) | {
            "base": args.base,
            "honesty_trend": f"bench/results/auto_validation.json ({len(gs)} groups of {args.versions or 'all versions'}"
            + (f"; {args.exclude_point} left out)" if args.exclude_point else ")"),
        }
        Path(args.out).write_text(json.dumps(tables, sort_keys=True, allow_nan=False) + "\n")
        print(json.dumps(tables["honesty_trend"], indent=1))
        return
    trade = read_records(TRADEOFF)
    camp = read_records(CAMPAIGN)
    speeds = [r["particle_steps_per_s"] for r in camp if r.get("particle_steps_per_s")]
    tables = auto.build_tables(
        trade,
        camp,
        honesty_near_phi_c=honesty_ratio(HONESTY),
        speed=float(np.median(speeds)),
        sources={
            "tradeoff": f"bench/results/tradeoff/points ({len(trade)} runs)",
            "campaign": f"bench/results/reproduction/points ({len(camp)} runs)",
            "honesty": "bench/results/error_honesty.json",
            "skin": "bench/results/skin_speed.json",
        },
        skin_speed=json.loads(SKIN.read_text())["rows"],
        honesty_groups=trend_groups(args.exclude_point, args.versions) if args.honesty_trend else (),
    )
    Path(args.out).write_text(json.dumps(tables, sort_keys=True, allow_nan=False) + "\n")
    print(json.dumps({k: tables[k] for k in ("bias", "honesty_near_phi_c", "speed")}, indent=1))
    print(f"noise: {len(tables['noise'])} campaign runs")


if __name__ == "__main__":
    main()
