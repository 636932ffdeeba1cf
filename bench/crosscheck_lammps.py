#!/usr/bin/env python3
"""Run jamrheo at every LAMMPS reference state point (bench/lammps/results/*.json)
and print both side by side, with the difference in units of the combined
standard error. jamrheo runs through the dem-core `state_point` example, so no
Python build is needed. LAMMPS itself is not run here (see compare_lammps.py).

    python bench/crosscheck_lammps.py [--only NAME] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "lammps" / "results"


def run_jamrheo(sp: dict, run: dict) -> dict:
    cmd = [
        "cargo",
        "run",
        "--quiet",
        "--release",
        "-p",
        "dem-core",
        "--example",
        "state_point",
        "--",
        "--n",
        str(sp["n"]),
        "--phi",
        str(sp["phi"]),
        "--mu",
        str(sp["mu"]),
        "--rate",
        str(sp["rate"]),
        "--e",
        str(sp["e"]),
        "--contact",
        sp.get("model", "hooke"),
        "--dt-over-tc",
        str(sp["dt_over_tc"]),
        "--strain",
        str(round(run["total_strain"], 6)),
        "--discard",
        str(run["discarded_strain"]),
        "--blocks",
        str(run.get("blocks", 10)),
    ]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="run only the reference with this name")
    ap.add_argument("--json", type=Path, help="also write the comparison here")
    args = ap.parse_args()
    refs = sorted(RESULTS.glob("*.json"))
    if args.only:
        refs = [r for r in refs if r.stem == args.only]
    if not refs:
        print("no LAMMPS reference results found", file=sys.stderr)
        return 2
    rows = []
    for ref_path in refs:
        ref = json.loads(ref_path.read_text())
        ours = run_jamrheo(ref["state_point"], ref["run"])
        print(
            f"\n{ref_path.stem}  (strain {ref['run']['total_strain']:.0f}, first {ref['run']['discarded_strain']} discarded)"
        )
        print(f"  {'':6} {'LAMMPS':>24} {'jamrheo':>24} {'diff/sigma':>10} {'rel diff':>9}")
        for key, lk in [("p", "p"), ("tau", "tau"), ("z", "z"), ("mean_overlap", "mean_overlap")]:
            lam = ref["stats"].get(lk) or ref["stats"].get(lk.upper())
            jam = ours["stats"][key]
            if lam is None:
                continue
            sig = (lam["se"] ** 2 + jam["se"] ** 2) ** 0.5
            z = (jam["mean"] - lam["mean"]) / sig if sig > 0 else float("nan")
            rel = jam["mean"] / lam["mean"] - 1.0
            print(
                f"  {key:6} {lam['mean']:>12.4e} ± {lam['se']:<9.2e} {jam['mean']:>12.4e} ± {jam['se']:<9.2e} {z:>10.2f} {rel:>+9.2%}"
            )
            rows.append({"name": ref_path.stem, "key": key, "lammps": lam, "jamrheo": jam, "z": z, "rel": rel})
        print(
            f"  cost: LAMMPS {ref['run'].get('loop_time_s', float('nan')):.1f} s loop, jamrheo {ours['run']['wall_s']:.1f} s "
            f"({ours['run']['particle_steps_per_s']:.3g} particle-steps/s incl. transient)"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
