#!/usr/bin/env python3
"""Side-by-side speed comparison of jamrheo and LAMMPS on the Chialvo-Sun-Sundaresan shear scene,
plus a --physics mode producing LAMMPS reference state points (bench/lammps/results/*.json).

LAMMPS is a benchmark/cross-check peer only (pip install lammps mpich); jamrheo never depends on it.

Speed mode (default):
    python3 bench/compare_lammps.py [--n 2000 --phi 0.60 --mu 0.5 --rate 1e-3 --steps 20000
                                     --threads 1 --repeats 3 --lmp PATH]
  Each repeat runs LAMMPS then jamrheo (interleaved); the reported ratio is the median over repeats
  of jamrheo/LAMMPS particle-steps/s.  LAMMPS timing = "Loop time" of the shear run only
  (preparation excluded); particle-steps/s = N * steps / loop_time.  jamrheo's number is the last
  line `particle_steps_per_s=<x>` of
    cargo run --release -p dem-core --example shear_bench -- --n N --phi PHI --mu MU --rate R
              --steps S --threads T
  --threads T: LAMMPS runs as T MPI ranks (mpirun from the mpich wheel), 1 OpenMP thread per rank.

Physics mode:
    python3 bench/compare_lammps.py --physics --name NAME --phi 0.5 --mu 0.5 --rate 1e-3
                                    --strain 8 --discard 2
  runs LAMMPS for `strain` units of shear strain, discards the first `discard`, and writes mean
  p, tau, Z, mean overlap, ... with block-averaged standard errors to bench/lammps/results/NAME.json.
  Sign convention (project): p > 0 in compression, tau > 0 for a positive shear rate
  (tau = -pxz of LAMMPS, whose pressure tensor is positive in compression).
  With --model hertz the deck runs jamrheo's Hertz material: gamma_n, t_c and dt are read from
  `cargo run --release -p dem-core --example state_point -- --constants-only 1 ...` (jamrheo's
  own derivation, contact.rs) and passed to the deck unchanged.

Binary collision (physics mode):
    python3 bench/compare_lammps.py --physics --collision --name NAME --model hertz [--dt-divisors 1,10,100]
  one head-on collision of two spheres at jamrheo's Hertz reference speed v0, at jamrheo's dt
  divided by each divisor; restitution and duration go to bench/lammps/results/NAME.json
  beside jamrheo's integrated reference values.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from dataclasses import replace

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(HERE, "lammps"))
from deck import (  # noqa: E402
    Scene,
    collision_from_series,
    derived,
    find_lmp,
    find_mpirun,
    lmp_command,
    make_collision_deck,
    run_lammps,
    write_lattice_data,
)

RUNS = os.path.join(HERE, "lammps", "runs")
RESULTS = os.path.join(HERE, "lammps", "results")


# ------------------------------------------------------------------ machine


def machine_info() -> dict:
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return dict(nproc=os.cpu_count(), cpu_model=cpu, platform=platform.platform(), loadavg=load)


def lammps_version(lmp: str, env: dict) -> str:
    try:
        out = subprocess.run([lmp, "-h"], env=env, capture_output=True, text=True, timeout=60).stdout
        for line in out.splitlines():
            if line.startswith("Large-scale Atomic/Molecular"):
                return line.split(" - ", 1)[1].strip()
    except Exception:  # pragma: no cover - informational only
        pass
    return "unknown"


# ------------------------------------------------------------------ jamrheo side

JAM_EXAMPLE_CANDIDATES = ["crates/dem-core/examples/shear_bench.rs", "crates/dem-core/examples/shear_bench/main.rs"]


def jamrheo_cmd(a) -> list[str]:
    return [
        "cargo",
        "run",
        "--release",
        "-p",
        "dem-core",
        "--example",
        "shear_bench",
        "--",
        "--n",
        str(a.n),
        "--phi",
        repr(a.phi),
        "--mu",
        repr(a.mu),
        "--rate",
        repr(a.rate),
        "--steps",
        str(a.steps),
        "--threads",
        str(a.threads),
        "--e",
        repr(a.e),
        "--contact",
        a.model,
    ]


def jamrheo_available() -> str | None:
    """None if usable, else a human-readable reason."""
    if not any(os.path.exists(os.path.join(REPO, c)) for c in JAM_EXAMPLE_CANDIDATES):
        return (
            "jamrheo benchmark example not found (expected "
            + " or ".join(JAM_EXAMPLE_CANDIDATES)
            + "); it is being written separately -- only LAMMPS is measured"
        )
    return None


def jamrheo_build() -> str | None:
    cmd = ["cargo", "build", "--release", "-p", "dem-core", "--example", "shear_bench"]
    print("# building jamrheo (untimed):", " ".join(cmd), flush=True)
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        return "cargo build of shear_bench failed:\n" + "\n".join(r.stderr.splitlines()[-15:])
    return None


PSS_RE = re.compile(r"particle_steps_per_s\s*=\s*([0-9.eE+-]+)")


def run_jamrheo(a) -> float:
    cmd = jamrheo_cmd(a)
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(
            f"jamrheo failed (rc={r.returncode}): {' '.join(cmd)}\n" + "\n".join(r.stderr.splitlines()[-15:])
        )
    lines = [l for l in r.stdout.strip().splitlines() if l.strip()]
    m = PSS_RE.search(lines[-1]) if lines else None
    if not m:
        raise RuntimeError("jamrheo output's last line is not `particle_steps_per_s=<x>`:\n" + "\n".join(lines[-5:]))
    return float(m.group(1))


# ------------------------------------------------------------------ speed mode


def scene_from(a, **kw) -> Scene:
    kw.setdefault("dt_frac", a.dt_frac)
    return Scene(n=a.n, phi=a.phi, mu=a.mu, rate=a.rate, e=a.e, model=a.model, seed=a.seed, steps=a.steps, **kw)


#: LAMMPS configurations raced: `plain` (the GRANULAR pair style as is) and `omp` (the OPENMP
#: package's styles, `-sf omp -pk omp 1`, one thread per rank); both `newton on`, `neighbor
#: SKIN bin` with --lmp-skin (0.1, the fastest found).
LMP_CONFIGS = {"plain": None, "omp": "omp"}


def speed(a):
    mach = machine_info()
    lmp, env = find_lmp(a.lmp)
    configs = [c.strip() for c in a.lmp_configs.split(",") if c.strip()]
    bad = [c for c in configs if c not in LMP_CONFIGS]
    if bad or not configs:
        raise SystemExit(
            f"error: invalid parameter `--lmp-configs`: {bad or configs} (known: {', '.join(LMP_CONFIGS)})"
        )
    print(f"# machine: nproc={mach['nproc']} cpu='{mach['cpu_model']}' load={mach['loadavg']}")
    print(
        f"# LAMMPS: {lmp} ({lammps_version(lmp, env)}), LD_LIBRARY_PATH={env['LD_LIBRARY_PATH']}, "
        f"OMP_NUM_THREADS={env['OMP_NUM_THREADS']}, "
        + (f"{a.threads} MPI ranks via {find_mpirun()}" if a.threads > 1 else "1 MPI rank")
        + f", configurations {', '.join(configs)}, skin {a.lmp_skin}, newton on"
    )
    # Hertz races jamrheo's own material (gamma_n, t_c, dt from state_point), as the physics mode does.
    mat = jamrheo_constants(a) if a.model == "hertz" else None
    s = physics_scene(a, mat, observables=False, thermo=max(1, a.steps // 20), skin=a.lmp_skin)
    p = derived(s)
    print(
        f"# scene: N={s.n} phi={s.phi} mu={s.mu} rate={s.rate} model={s.model} e={s.e} "
        f"kt/kn={s.kt_over_kn:.6g} gamma_t={s.gamma_t} gamma_n={p['gamma_n']:.6g} "
        f"dt=t_c/{s.dt_frac:g}={p['dt']:.6g} steps={s.steps} threads={a.threads}"
    )
    if a.prepare_once:
        # One preparation for every repeat and configuration: lattice insertion (no quadratic
        # overlap check), LAMMPS's own compression and relaxation, written out; each race then
        # reads it and runs only the shear stage.
        work = os.path.join(RUNS, "speed")
        os.makedirs(work, exist_ok=True)
        lattice, prepared = os.path.join(work, "lattice.data"), os.path.join(work, "prepared.data")
        t0 = time.perf_counter()
        write_lattice_data(s, lattice)
        run_lammps(replace(s, data_in=lattice, data_out=prepared), work, a.lmp, nprocs=a.threads, tag="prepare")
        s = replace(s, data_in=prepared, prepared=True)
        print(
            f"# LAMMPS preparation once ({time.perf_counter() - t0:.0f} s): lattice insertion, "
            f"compression {s.compress_steps} + relaxation {s.relax_steps} steps, then {prepared}"
        )
    why = jamrheo_available()
    if why is None:
        why = jamrheo_build()
    if why is not None:
        print("# NOTE:", why)
    else:
        print("# jamrheo:", " ".join(jamrheo_cmd(a)))
    lam: dict[str, list[float]] = {c: [] for c in configs}
    jam: list[float] = []
    for i in range(a.repeats):
        parts = []
        for c in configs:
            r = run_lammps(
                s, os.path.join(RUNS, "speed"), a.lmp, nprocs=a.threads, tag=f"speed{i}_{c}", suffix=LMP_CONFIGS[c]
            )
            if i == 0:
                print(f"# LAMMPS {c} command (cwd " + r["cwd"] + "):", " ".join(r["cmd"]))
            lam[c].append(r["particle_steps_per_s"])
            parts.append(f"LAMMPS {c} {r['particle_steps_per_s']:.4g} ({r['cpu_use_percent']}% CPU)")
        if why is None:
            try:
                j = run_jamrheo(a)
            except RuntimeError as ex:
                print("# NOTE: jamrheo run failed, continuing with LAMMPS only:\n" + str(ex))
                why = "jamrheo run failed"
            else:
                jam.append(j)
                best = max(lam[c][-1] for c in configs)
                parts.append(f"jamrheo {j:.4g} | ratio to this repeat's fastest LAMMPS {j / best:.3f}")
        print(f"repeat {i}: " + " | ".join(parts), flush=True)
    med = {c: statistics.median(v) for c, v in lam.items()}
    for c in configs:
        print(f"LAMMPS {c} median particle_steps_per_s = {med[c]:.4g} (range {min(lam[c]):.4g}-{max(lam[c]):.4g})")
    fastest = max(med, key=med.get)
    print(f"fastest LAMMPS configuration: {fastest}")
    print(f"LAMMPS  median particle_steps_per_s = {med[fastest]:.4g}")
    if jam:
        ratios = [j / max(lam[c][k] for c in configs) for k, j in enumerate(jam)]
        print(
            f"jamrheo median particle_steps_per_s = {statistics.median(jam):.4g} (range {min(jam):.4g}-{max(jam):.4g})"
        )
        print(
            f"median ratio jamrheo/LAMMPS (fastest configuration of each repeat) = {statistics.median(ratios):.3f} "
            f"(range {min(ratios):.3f}-{max(ratios):.3f})"
        )
    else:
        print("jamrheo: not measured (see NOTE above)")
    print(f"# load after: {os.getloadavg()}")


# ------------------------------------------------------------------ physics mode


def block_stats(x: list[float], nblocks: int) -> tuple[float, float]:
    nb = len(x) // nblocks
    means = [sum(x[k * nb : (k + 1) * nb]) / nb for k in range(nblocks)]
    m = sum(x) / len(x)
    se = statistics.stdev(means) / math.sqrt(nblocks)
    return m, se


def read_ts(path: str) -> tuple[list[str], list[list[float]]]:
    cols, rows = [], []
    for line in open(path):
        if line.startswith("# TimeStep"):
            cols = line[2:].split()
        elif line.startswith("#") or not line.strip():
            continue
        else:
            rows.append([float(v) for v in line.split()])
    return cols, rows


def jamrheo_constants(a) -> dict:
    """jamrheo's derived contact constants for this state point (its own derivation, contact.rs)."""
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "dem-core", "--example", "state_point", "--"]
    cmd += ["--contact", a.model, "--e", repr(a.e), "--mu", repr(a.mu), "--dt-over-tc", repr(1.0 / a.dt_frac)]
    cmd += ["--constants-only", "1"]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"jamrheo constants failed: {' '.join(cmd)}\n{r.stderr[-2000:]}")
    mat = json.loads(r.stdout)["material"]
    mat["command"] = " ".join(cmd)
    return mat


def physics_scene(a, mat: dict | None, **kw) -> Scene:
    """The scene of a physics run; for Hertz with jamrheo's gamma_n, t_c and dt passed in."""
    if mat is not None:
        kw.update(gamma_n_override=mat["gamma_n"], tc_override=mat["t_c"], dt_override=mat["dt"])
    s = scene_from(a, **kw)
    if mat is not None:  # the deck's own k_n, k_t must be jamrheo's
        if abs(mat["kn"] - s.kn) > 1e-12 * s.kn or abs(mat["kt"] - s.kn * s.kt_over_kn) > 1e-12 * s.kn:
            raise SystemExit(f"jamrheo's kn, kt ({mat['kn']}, {mat['kt']}) differ from the deck's")
        if mat["clamp_normal"]:
            raise SystemExit("jamrheo clamps the normal force; the deck (no limit_damping) does not")
    return s


def collision(a):
    """Binary head-on collision at jamrheo's Hertz reference speed, at dt / each divisor."""
    if a.model != "hertz":
        sys.exit("--collision checks jamrheo's Hertz reference collision: use --model hertz")
    mat = jamrheo_constants(a)
    ref = mat["reference_collision"]
    lmp, env = find_lmp(a.lmp)
    wd = os.path.join(RUNS, a.name)
    os.makedirs(wd, exist_ok=True)
    runs = []
    for div in [int(x) for x in a.dt_divisors.split(",")]:
        s = physics_scene(a, mat)
        s.dt_override = mat["dt"] / div
        steps = int(math.ceil(1.5 * ref["duration"] / s.dt_override)) + 10
        tag = f"coll_dt{div}"
        with open(os.path.join(wd, f"in.{tag}"), "w") as f:
            f.write(make_collision_deck(s, ref["v0"], steps, out_file=f"{tag}.dat"))
        cmd = lmp_command(lmp, f"in.{tag}", f"log.{tag}")
        r = subprocess.run(cmd, cwd=wd, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"LAMMPS failed: {' '.join(cmd)}\n{r.stdout[-2000:]}")
        _, rows = read_ts(os.path.join(wd, f"{tag}.dat"))
        res = collision_from_series([(row[0], row[1], row[2]) for row in rows], s.d, ref["v0"], s.dt_override)
        res.update(dt=s.dt_override, dt_divisor=div, dt_over_tc=s.dt_override / mat["t_c"], first_row=rows[0])
        res["restitution_rel_diff"] = res["restitution"] / ref["restitution"] - 1.0
        res["duration_rel_diff"] = res["duration"] / ref["duration"] - 1.0
        runs.append(res)
        print(
            f"  dt = jamrheo dt/{div:<4d} e = {res['restitution']:.6f} ({res['restitution_rel_diff']:+.2e})  "
            f"duration = {res['duration']:.5f} ({res['duration_rel_diff']:+.2e})"
        )
    p = derived(physics_scene(a, mat))
    out = {
        "name": a.name,
        "kind": "binary_collision",
        "engine": "LAMMPS " + lammps_version(lmp, env),
        "jamrheo_material": mat,
        "jamrheo_reference": ref,
        "lammps_pair_style": f"{p['pair_style']} {p['lmp_kn']:.17g} {p['lmp_kt']:.17g} {p['lmp_gamma_n']:.17g} 0 0 1",
        "note": "two spheres d = 1, rho = 1, starting at r = d with relative speed v0 along the line of "
        "centres; duration = time until r = d again (linear interpolation between steps), "
        "e = -(relative speed after) / v0. jamrheo_reference: contact.rs hertz_collision (RK4, "
        "20000 steps per t_c)",
        "runs": runs,
    }
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, a.name + ".json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"jamrheo reference: e = {ref['restitution']:.6f}, duration = {ref['duration']:.5f}, v0 = {ref['v0']:.6g}")
    print(f"wrote {path}")


def physics(a):
    if not a.name:
        sys.exit("--physics needs --name")
    if a.collision:
        return collision(a)
    mat = jamrheo_constants(a) if a.model == "hertz" else None
    s0 = physics_scene(a, mat)
    p = derived(s0)
    steps = int(math.ceil(a.strain * p["steps_per_strain"]))
    ts_every = a.ts_every or max(10, int(round(p["steps_per_strain"] / 250)))
    s = physics_scene(a, mat, ts_every=ts_every, thermo=max(ts_every, steps // 50), observables=True)
    s.steps = steps
    wd = os.path.join(RUNS, a.name)
    t0 = time.time()
    r = run_lammps(s, wd, a.lmp, nprocs=a.threads, tag=a.name)
    wall = time.time() - t0
    cols, rows = read_ts(os.path.join(wd, s.ts_file))
    ix = {c: k for k, c in enumerate(cols)}
    keep = [row for row in rows if row[ix["v_strain"]] >= a.discard]
    if len(keep) < 10 * a.blocks:
        sys.exit(f"too few steady samples ({len(keep)})")
    nc = [row[ix["v_nc"]] for row in keep]
    series = {
        "p": [row[ix["v_p"]] for row in keep],
        "tau": [row[ix["v_tau"]] for row in keep],
        "Z": [row[ix["v_Z"]] for row in keep],
        "p_kinetic": [row[ix["v_pk"]] for row in keep],
        "sxx": [row[ix["c_P[1]"]] for row in keep],
        "syy": [row[ix["c_P[2]"]] for row in keep],
        "szz": [row[ix["c_P[3]"]] for row in keep],
        "sxy": [row[ix["c_P[4]"]] for row in keep],
        "sxz": [row[ix["c_P[5]"]] for row in keep],
        "syz": [row[ix["c_P[6]"]] for row in keep],
    }
    ov = [(row[ix["v_nc"]] * s.d - row[ix["v_dsum"]]) / row[ix["v_nc"]] for row in keep if row[ix["v_nc"]] > 0]
    stats = {}
    for k, x in series.items():
        m, se = block_stats(x, a.blocks)
        stats[k] = {
            "mean": m,
            "se": se,
            "se_by_blocks": {str(b): block_stats(x, b)[1] for b in (5, 10, 20) if len(x) >= 10 * b},
            "std": statistics.pstdev(x),
        }
    if len(ov) >= 10 * a.blocks:
        m, se = block_stats(ov, a.blocks)
        stats["mean_overlap"] = {
            "mean": m,
            "se": se,
            "std": statistics.pstdev(ov),
            "note": "mean of delta = d - r over contacting pairs, time-averaged over samples with >= 1 contact",
            "samples_with_contacts": len(ov),
            "samples": len(keep),
        }
    # macroscopic friction tau/p from block means
    nb = len(keep) // a.blocks
    rat = [sum(series["tau"][k * nb : (k + 1) * nb]) / sum(series["p"][k * nb : (k + 1) * nb]) for k in range(a.blocks)]
    stats["tau_over_p"] = {
        "mean": stats["tau"]["mean"] / stats["p"]["mean"],
        "se": statistics.stdev(rat) / math.sqrt(a.blocks),
    }
    stats["mean_contacts"] = sum(nc) / len(nc)
    pm = stats["p"]["mean"]
    stats["inertial_number"] = s.rate * s.d / math.sqrt(pm / s.rho) if pm > 0 else None
    stats["p_d_over_kn"] = pm * s.d / s.kn
    # coarse time series (transient included) for eyeballing steady state
    stride = max(1, len(rows) // 200)
    coarse = {c: [row[ix[c]] for row in rows[::stride]] for c in ("v_strain", "v_p", "v_tau", "v_Z")}
    lmp, env = find_lmp(a.lmp)
    out = {
        "name": a.name,
        "engine": "LAMMPS " + lammps_version(lmp, env),
        "state_point": {
            "n": s.n,
            "phi": s.phi,
            "mu": s.mu,
            "rate": s.rate,
            "e": s.e,
            "model": s.model,
            "kn": s.kn,
            "kt_over_kn": s.kt_over_kn,
            "gamma_t": s.gamma_t,
            "dt_over_tc": 1.0 / s.dt_frac,
            "d": s.d,
            "rho_s": s.rho,
            "gammadot_hat": p["gammadot_hat"],
        },
        "derived": {
            k: p[k]
            for k in (
                "mass",
                "meff",
                "gamma_n",
                "tc",
                "dt",
                "L",
                "steps_per_strain",
                "lmp_kn",
                "lmp_kt",
                "lmp_gamma_n",
                "pair_style",
            )
        },
        "constants_source": "jamrheo state_point --constants-only (gamma_n, t_c, dt passed to the deck)"
        if mat is not None
        else "deck.py derived (LSD formulas, identical to jamrheo's Hooke material)",
        "jamrheo_material": mat,
        "run": {
            "shear_steps": steps,
            "total_strain": steps * p["dt"] * s.rate,
            "discarded_strain": a.discard,
            "averaged_strain": steps * p["dt"] * s.rate - a.discard,
            "sample_every_steps": ts_every,
            "samples": len(keep),
            "blocks": a.blocks,
            "seed": s.seed,
            "skin": s.skin,
            "loop_time_s": r["loop_time"],
            "wall_s": wall,
            "mpi_ranks": a.threads,
            "preparation": f"create_atoms random at phi={min(s.phi, 0.25)} (no overlap), "
            f"frictionless viscous compression {s.compress_steps} + relax "
            f"{s.relax_steps} steps, velocities set to the shear profile",
        },
        "conventions": "p=(sxx+syy+szz)/3 > 0 in compression; tau = -pxz(LAMMPS) > 0 for rate > 0; "
        "s** = LAMMPS pressure tensor (compressive positive, kinetic part about the "
        "streaming profile via compute temp/deform); Z = 2 N_c / N (all particles, "
        "contact = r < d); se = standard error from `blocks` block means of "
        "instantaneous samples",
        "stats": stats,
        "timeseries_coarse": coarse,
        "machine": machine_info(),
    }
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, a.name + ".json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {path}")
    for k in ("p", "tau", "Z", "mean_overlap", "tau_over_p"):
        if k in stats:
            print(f"  {k:13s} = {stats[k]['mean']:.6g} +- {stats[k]['se']:.2g}")
    print(
        f"  strain {out['run']['total_strain']:.2f} (discard {a.discard}), {steps} steps, loop {r['loop_time']:.1f} s"
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--phi", type=float, default=0.60)
    ap.add_argument("--mu", type=float, default=0.5)
    ap.add_argument("--rate", type=float, default=1e-3)
    ap.add_argument("--e", type=float, default=0.7)
    ap.add_argument("--model", choices=("hooke", "hertz"), default="hooke")
    ap.add_argument("--dt-frac", dest="dt_frac", type=float, default=Scene.dt_frac, help="dt = t_c / DT_FRAC (50)")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=1, help="LAMMPS MPI ranks / jamrheo threads")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--lmp", default=None, help="LAMMPS executable (default: the PyPI wheel's lmp)")
    ap.add_argument("--lmp-configs", default="plain,omp", help="LAMMPS configurations to race (plain, omp)")
    ap.add_argument("--lmp-skin", type=float, default=0.1, help="LAMMPS neighbor skin in the speed mode (units of d)")
    ap.add_argument(
        "--prepare-once",
        action="store_true",
        help="speed mode: prepare LAMMPS's packing once (lattice insertion) and start every race from it",
    )
    ap.add_argument("--physics", action="store_true")
    ap.add_argument("--name", default=None)
    ap.add_argument("--strain", type=float, default=8.0)
    ap.add_argument("--discard", type=float, default=2.0)
    ap.add_argument("--blocks", type=int, default=10)
    ap.add_argument("--ts-every", type=int, default=0)
    ap.add_argument("--collision", action="store_true", help="physics mode: the binary Hertz collision check")
    ap.add_argument("--dt-divisors", default="1,10,100", help="--collision: dt = jamrheo's dt / each of these")
    a = ap.parse_args(argv)
    if a.physics:
        physics(a)
    else:
        speed(a)


if __name__ == "__main__":
    main()
