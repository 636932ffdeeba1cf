"""Build the measured tables of the auto settings (python/jamrheo/data/auto_tables.json).

    python bench/auto_tables.py [--out PATH]

From saved runs only: the tradeoff study's records (time-step and finite-size bias), the
reproduction campaign's records (error amplitude and transient per regime) and the near-phi_c
error-honesty runs (ratio of seed scatter to stated error).  Rerun it when those grow, and run
bench/auto_validation.py on the result before it replaces the package's tables: the rebuild of
2026-12 (v6) chose plans whose runs missed their target near phi_c and was not adopted
(docs/tradeoff.md).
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(auto.TABLES_PATH))
    args = ap.parse_args()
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
    )
    Path(args.out).write_text(json.dumps(tables, sort_keys=True, allow_nan=False) + "\n")
    print(json.dumps({k: tables[k] for k in ("bias", "honesty_near_phi_c", "speed")}, indent=1))
    print(f"noise: {len(tables['noise'])} campaign runs")


if __name__ == "__main__":
    main()
