#!/usr/bin/env python3
"""Shear jamrheo from the very configuration a LAMMPS reference run starts from.

Separates the two suspects when jamrheo and LAMMPS disagree at a state point:
the preparation (each engine makes its own packing) and the dynamics. LAMMPS
runs the deck of `compare_lammps.py --physics` up to the start of shear and
dumps positions, velocities and diameters; jamrheo then shears that state with
the same parameters, and the mean p and tau are printed beside the LAMMPS
reference of the same seed (bench/lammps/results/).

    python bench/lammps/start_from_lammps.py --seed 3 [--phi 0.6 --mu 0.5 --rate 1e-3
                                             --strain 15 --discard 3 --out FILE.json]
    python bench/lammps/start_from_lammps.py --seed 3 --trajectory 3000

The second form runs both engines from the same start for a few thousand steps,
sampling every 10, and prints p and Z side by side: the same dynamics agree
closely until chaos separates the trajectories.

Needs the `lammps` wheel (benchmark peer only) and jamrheo importable.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import deck as lmpdeck  # noqa: E402


def lammps_start(s: "lmpdeck.Scene", workdir: str) -> dict:
    """Run the deck's preparation only and return the start-of-shear state."""
    text = lmpdeck.make_deck(s)
    lines = text.rstrip("\n").split("\n")
    assert lines[-1].startswith("run "), lines[-1]
    # Everything up to the shear run, then a full-precision dump instead of it.
    lines[-1] = (
        "write_dump all custom start.dump id x y z vx vy vz omegax omegay omegaz diameter "
        "modify sort id format float %.17g"
    )
    os.makedirs(workdir, exist_ok=True)
    with open(os.path.join(workdir, "in.start"), "w") as f:
        f.write("\n".join(lines) + "\n")
    exe, env = lmpdeck.find_lmp(None)
    cmd = lmpdeck.lmp_command(exe, "in.start", "log.start")
    r = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"LAMMPS failed: {r.stdout[-2000:]}{r.stderr[-2000:]}")
    with open(os.path.join(workdir, "start.dump")) as f:
        dump = f.read().split("\n")
    k = (
        dump.index("ITEM: BOX BOUNDS xy xz yz pp pp pp")
        if "ITEM: BOX BOUNDS xy xz yz pp pp pp" in dump
        else dump.index("ITEM: BOX BOUNDS pp pp pp")
    )
    bounds = np.array([[float(v) for v in dump[k + 1 + a].split()[:2]] for a in range(3)])
    h = dump.index(next(x for x in dump if x.startswith("ITEM: ATOMS")))
    data = np.array([[float(v) for v in row.split()] for row in dump[h + 1 :] if row.strip()])
    lo = bounds[:, 0]
    box = bounds[:, 1] - bounds[:, 0]
    return dict(box=box, x=data[:, 1:4] - lo, v=data[:, 4:7], w=data[:, 7:10], d=data[:, 10])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, required=True, help="LAMMPS preparation seed")
    ap.add_argument("--phi", type=float, default=0.60)
    ap.add_argument("--mu", type=float, default=0.5)
    ap.add_argument("--rate", type=float, default=1e-3)
    ap.add_argument("--strain", type=float, default=15.0)
    ap.add_argument("--discard", type=float, default=3.0)
    ap.add_argument("--blocks", type=int, default=10)
    ap.add_argument("--dt-frac", type=float, default=50.0, help="dt = t_c / this (both engines)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--trajectory", type=int, default=0, help="compare p(t) over this many steps instead")
    a = ap.parse_args()

    import jamrheo

    if a.trajectory > 0:
        return trajectory(a, jamrheo)

    s = lmpdeck.Scene(phi=a.phi, mu=a.mu, rate=a.rate, seed=a.seed, steps=0, dt_frac=a.dt_frac)
    with tempfile.TemporaryDirectory() as tmp:
        st = lammps_start(s, tmp)
    n = len(st["d"])
    # LAMMPS ramps v_x from 0 at z = 0 to rate L at z = L; jamrheo's streaming
    # profile is rate (z - L/2): the same flow seen from a frame moving by rate L/2.
    v = st["v"].copy()
    v[:, 0] -= a.rate * 0.5 * st["box"][2]
    sim = jamrheo.Simulation.from_state(
        st["box"],
        st["x"],
        v,
        st["w"],
        st["d"],
        n=n,
        phi=a.phi,
        mu=a.mu,
        shear_rate=a.rate,
        restitution=0.7,
        dt_over_tc=1.0 / a.dt_frac,
        threads=1,
    )
    sim.run_strain(a.discard)
    sim.take_samples()
    sim.run_strain(a.strain - a.discard)
    smp = sim.samples
    out = {
        "lammps_seed": a.seed,
        "dt_over_tc": 1.0 / a.dt_frac,
        "n": n,
        "phi_of_start": float(np.sum(np.pi / 6 * st["d"] ** 3) / np.prod(st["box"])),
    }
    for q in ("p", "tau", "z"):
        x = np.asarray(smp[q])
        b = len(x) // a.blocks
        bm = x[: b * a.blocks].reshape(a.blocks, b).mean(axis=1)
        out[q] = {"mean": float(x.mean()), "se": float(bm.std(ddof=1) / np.sqrt(a.blocks))}
    ref = os.path.join(
        HERE,
        "results",
        f"phi{a.phi:.2f}_mu{a.mu:g}_rate{a.rate:.0e}".replace("e-0", "e-")
        + ("" if a.seed == 12345 else f"_seed{a.seed}")
        + ".json",
    )
    if os.path.exists(ref) and a.dt_frac == 50.0:
        r = json.load(open(ref))
        out["lammps_same_start"] = {q: r["stats"][q]["mean"] for q in ("p", "tau")}
    print(json.dumps(out, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)
    return 0


def trajectory(a, jamrheo) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        st = lammps_start(lmpdeck.Scene(phi=a.phi, mu=a.mu, rate=a.rate, seed=a.seed, steps=0), tmp)
        sc = lmpdeck.Scene(phi=a.phi, mu=a.mu, rate=a.rate, seed=a.seed, steps=a.trajectory, thermo=10)
        r = lmpdeck.run_lammps(sc, tmp, tag="traj")
        log = open(r["log"]).read().split("\n")
    h = max(i for i, line in enumerate(log) if line.strip().startswith("Step"))
    cols, rows = log[h].split(), []
    for line in log[h + 1 :]:
        if line.startswith("Loop time"):
            break
        try:
            rows.append([float(x) for x in line.split()])
        except ValueError:
            pass
    lmp = dict(zip(cols, np.array(rows).T))
    v = st["v"].copy()
    v[:, 0] -= a.rate * 0.5 * st["box"][2]
    sim = jamrheo.Simulation.from_state(
        st["box"],
        st["x"],
        v,
        st["w"],
        st["d"],
        n=len(st["d"]),
        phi=a.phi,
        mu=a.mu,
        shear_rate=a.rate,
        restitution=0.7,
        dt_over_tc=0.02,
        sample_interval=10,
        threads=1,
    )
    sim.run(a.trajectory)
    smp = sim.samples
    jstep, jp, jz = (np.asarray(smp[k]) for k in ("step", "p", "z"))
    print(f"{'step':>6} {'LAMMPS p':>13} {'jamrheo p':>13} {'ratio':>8} {'LAMMPS Z':>9} {'jamrheo Z':>9}")
    for stp in [10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000]:
        li, ji = np.where(lmp["Step"] == stp)[0], np.where(jstep == stp)[0]
        if len(li) and len(ji):
            lp_, jp_ = lmp["v_p"][li[0]], jp[ji[0]]
            print(f"{stp:>6} {lp_:>13.6e} {jp_:>13.6e} {jp_ / lp_:>8.5f} {lmp['v_Z'][li[0]]:>9.4f} {jz[ji[0]]:>9.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
