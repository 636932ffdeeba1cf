#!/usr/bin/env python3
"""Run jamrheo at every LAMMPS reference state point (bench/lammps/results/*.json)
and print both side by side, with the difference in units of the combined
standard error. jamrheo runs through the dem-core `state_point` example, so no
Python build is needed. LAMMPS itself is not run here (see compare_lammps.py).

    python bench/crosscheck_lammps.py [--only NAME|GLOB] [--seeds 1,2] [--json OUT]
    python bench/crosscheck_lammps.py --collision NAME

References of one state point (several LAMMPS seeds, e.g. NAME and NAME_seed2) are
grouped; jamrheo runs once per seed of --seeds (its own preparations), and the seed
means are compared with an error that is the larger of the block errors' and the
seed-to-seed scatter's. jamrheo's derived constants (gamma_n, dt) must be those the
LAMMPS run used (checked). --collision NAME repeats a LAMMPS binary collision
(compare_lammps.py --physics --collision) in jamrheo's engine from the same start
(Python API) and compares restitution, duration and the trajectories step by step.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "lammps" / "results"
KEYS = ("p", "tau", "z", "mean_overlap")


def run_jamrheo(sp: dict, run: dict, seed: int | None = None) -> dict:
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
    if seed is not None:
        cmd += ["--seed", str(seed)]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def check_constants(ref: dict, ours: dict) -> str:
    """jamrheo's gamma_n and dt against those the LAMMPS run used (its `derived` block)."""
    mat = ours.get("material")
    if mat is None:
        return "constants: not reported by state_point"
    bad = [k for k, lk in (("gamma_n", "gamma_n"), ("dt", "dt")) if abs(mat[k] / ref["derived"][lk] - 1.0) > 1e-12]
    if bad:
        raise SystemExit(
            f"{ref['name']}: jamrheo's {bad} differ from the LAMMPS run's "
            f"({[mat[k] for k in bad]} vs {[ref['derived'][k] for k in bad]}): not the same material"
        )
    return f"constants: gamma_n {mat['gamma_n']:.10g}, dt {mat['dt']:.10g} (same in both)"


def seed_mean(runs: list[dict]) -> dict:
    """Mean over runs, with sigma = max(block errors combined, seed scatter / sqrt(n))."""
    m = sum(r["mean"] for r in runs) / len(runs)
    se_blocks = math.sqrt(sum(r["se"] ** 2 for r in runs)) / len(runs)
    se_seeds = statistics.stdev([r["mean"] for r in runs]) / math.sqrt(len(runs)) if len(runs) > 1 else 0.0
    return {"mean": m, "se": max(se_blocks, se_seeds), "se_blocks": se_blocks, "se_seeds": se_seeds, "n": len(runs)}


def line(key: str, lam: dict, jam: dict) -> tuple[str, float, float]:
    sig = (lam["se"] ** 2 + jam["se"] ** 2) ** 0.5
    z = (jam["mean"] - lam["mean"]) / sig if sig > 0 else float("nan")
    rel = jam["mean"] / lam["mean"] - 1.0
    txt = (
        f"  {key:6} {lam['mean']:>12.4e} ± {lam['se']:<9.2e} {jam['mean']:>12.4e} ± {jam['se']:<9.2e}"
        f" {z:>10.2f} {rel:>+9.2%}"
    )
    return txt, z, rel


def group_key(ref: dict) -> str:
    return json.dumps([ref["state_point"], round(ref["run"]["total_strain"], 6), ref["run"]["discarded_strain"]])


def collision(name: str) -> int:
    """jamrheo's engine on the LAMMPS binary collision, from the same start at the same dts."""
    import numpy as np

    import jamrheo

    sys.path.insert(0, str(ROOT / "bench" / "lammps"))
    from deck import collision_from_series

    ref = json.loads((RESULTS / f"{name}.json").read_text())
    mat, cref = ref["jamrheo_material"], ref["jamrheo_reference"]
    v0 = cref["v0"]
    L = 10.0
    c = 0.5 * L
    print(f"{name}: head-on Hertz collision at v0 = {v0:.6g} (reference overlap {cref['delta_ref']:g} d)")
    print(
        f"  jamrheo reference (contact.rs hertz_collision): e = {cref['restitution']:.6f}, "
        f"duration = {cref['duration']:.5f} (elastic t_c = {mat['t_c']:.5f}, dt = {mat['dt']:.5g})"
    )
    print(f"  {'dt':>10} {'e LAMMPS':>10} {'e jamrheo':>10} {'dur LAMMPS':>11} {'dur jamrheo':>11} {'max|dr|':>9}")
    print("  (max|dr|: largest difference of the centre distance, step by step, from the LAMMPS run's output)")
    for run in ref["runs"]:
        sim = jamrheo.Simulation.from_state(
            np.array([L, L, L]),
            np.array([[c - 0.5, c, c], [c + 0.5, c, c]]),
            np.array([[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]]),
            np.zeros((2, 3)),
            np.ones(2),
            contact="hertz",
            mu=0.0,
            restitution=0.7,
            shear_rate=0.0,
            dt_over_tc=mat["dt"] / run["dt_divisor"] / mat["t_c"],
        )
        if abs(sim.dt / run["dt"] - 1.0) > 1e-12 or abs(sim.material["gamma_n"] / mat["gamma_n"] - 1.0) > 1e-12:
            raise SystemExit(f"jamrheo's dt/gamma_n ({sim.dt}, {sim.material['gamma_n']}) are not the LAMMPS run's")
        rows = []
        for k in range(run["contact_steps"] + 1):
            x, v = sim.positions, sim.velocities
            rows.append((k, x[1, 0] - x[0, 0], v[0, 0] - v[1, 0]))
            sim.run(1)
        ours = collision_from_series(rows, 1.0, v0, sim.dt)
        lmp_rows = _lammps_rows(name, run["dt_divisor"])
        dr = max(abs(a[1] - b[1]) for a, b in zip(rows, lmp_rows)) if lmp_rows else float("nan")
        print(
            f"  {run['dt']:>10.5g} {run['restitution']:>10.6f} {ours['restitution']:>10.6f}"
            f" {run['duration']:>11.5f} {ours['duration']:>11.5f} {dr:>9.1e}"
        )
    return 0


def _lammps_rows(name: str, div: int) -> list[tuple[float, float, float]]:
    """The LAMMPS run's per-step (step, r, vrel) rows, if its scratch output is still there."""
    path = ROOT / "bench" / "lammps" / "runs" / name / f"coll_dt{div}.dat"
    if not path.exists():
        return []
    return [tuple(float(v) for v in ln.split()) for ln in path.read_text().splitlines() if not ln.startswith("#")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="run only the references with this name (or fnmatch pattern)")
    ap.add_argument("--seeds", help="jamrheo seeds, comma-separated (default: state_point's default seed)")
    ap.add_argument("--collision", help="compare the binary collision of this LAMMPS result instead")
    ap.add_argument("--json", type=Path, help="also write the comparison here")
    args = ap.parse_args()
    if args.collision:
        return collision(args.collision)
    refs = sorted(RESULTS.glob("*.json"))
    if args.only:
        refs = [r for r in refs if r.stem == args.only or fnmatch.fnmatch(r.stem, args.only)]
    refs = [r for r in refs if json.loads(r.read_text()).get("kind") != "binary_collision"]
    if not refs:
        print("no LAMMPS reference results found", file=sys.stderr)
        return 2
    if args.seeds:
        return grouped(refs, [int(x) for x in args.seeds.split(",")], args.json)
    rows = []
    for ref_path in refs:
        ref = json.loads(ref_path.read_text())
        ours = run_jamrheo(ref["state_point"], ref["run"])
        print(
            f"\n{ref_path.stem}  (strain {ref['run']['total_strain']:.0f}, first {ref['run']['discarded_strain']} discarded)"
        )
        print("  " + check_constants(ref, ours))
        print(f"  {'':6} {'LAMMPS':>24} {'jamrheo':>24} {'diff/sigma':>10} {'rel diff':>9}")
        for key, lk in [("p", "p"), ("tau", "tau"), ("z", "z"), ("mean_overlap", "mean_overlap")]:
            lam = ref["stats"].get(lk) or ref["stats"].get(lk.upper())
            jam = ours["stats"][key]
            if lam is None:
                continue
            txt, z, rel = line(key, lam, jam)
            print(txt)
            rows.append({"name": ref_path.stem, "key": key, "lammps": lam, "jamrheo": jam, "z": z, "rel": rel})
        print(
            f"  cost: LAMMPS {ref['run'].get('loop_time_s', float('nan')):.1f} s loop, jamrheo {ours['run']['wall_s']:.1f} s "
            f"({ours['run']['particle_steps_per_s']:.3g} particle-steps/s incl. transient)"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


def grouped(refs: list[Path], seeds: list[int], out: Path | None) -> int:
    """Seed means of each state point: every LAMMPS seed against every jamrheo seed."""
    groups: dict[str, list[dict]] = {}
    for r in refs:
        ref = json.loads(r.read_text())
        groups.setdefault(group_key(ref), []).append(ref)
    rows = []
    for lams in groups.values():
        sp, run = lams[0]["state_point"], lams[0]["run"]
        jams = [run_jamrheo(sp, run, seed) for seed in seeds]
        print(
            f"\n{' + '.join(r['name'] for r in lams)}  ({sp.get('model', 'hooke')}, N {sp['n']}, phi {sp['phi']}, "
            f"mu {sp['mu']}, rate {sp['rate']}; strain {run['total_strain']:.0f}, first {run['discarded_strain']} "
            "discarded)"
        )
        for r in lams:
            print("  " + check_constants(r, jams[0]))
        print(f"  per run: {'':14} {'p':>22} {'tau':>22} {'z':>18} {'mean_overlap':>22}")
        for label, st in [(f"LAMMPS seed {r['run']['seed']}", r["stats"]) for r in lams] + [
            (f"jamrheo seed {sd}", j["stats"]) for sd, j in zip(seeds, jams)
        ]:
            xs = [st.get(k) or st.get(k.upper()) for k in KEYS]
            cells = [f"{x['mean']:.4e} ± {x['se']:.1e}" if x else "-" for x in xs]
            print(f"  {label:<22}" + " ".join(f"{c:>22}" for c in cells))
        print(
            f"  seed means ({len(lams)} LAMMPS, {len(jams)} jamrheo; sigma = max(block errors, seed scatter/sqrt n)):"
        )
        print(f"  {'':6} {'LAMMPS':>24} {'jamrheo':>24} {'diff/sigma':>10} {'rel diff':>9}")
        for k in KEYS:
            lam = seed_mean([r["stats"].get(k) or r["stats"][k.upper()] for r in lams])
            jam = seed_mean([j["stats"][k] for j in jams])
            txt, z, rel = line(k, lam, jam)
            print(txt)
            rows.append({"names": [r["name"] for r in lams], "seeds": seeds, "key": k, "lammps": lam, "jamrheo": jam})
            rows[-1].update(z=z, rel=rel)
        lcost = ", ".join(f"{r['run']['loop_time_s']:.0f}" for r in lams)
        jcost = ", ".join(f"{j['run']['wall_s']:.0f}" for j in jams)
        print(f"  cost: LAMMPS {lcost} s loop; jamrheo {jcost} s (incl. preparation and transient)")
    if out:
        out.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
