#!/usr/bin/env python3
"""LAMMPS input-deck generator for the Chialvo, Sun & Sundaresan (PRE 85, 021305, 2012) scene.

LAMMPS is only a *peer* for benchmarks and cross-checks of jamrheo; it is never a
runtime dependency.  Nothing here is imported by jamrheo.

Scene (paper Section II), all in reduced units d = 1, rho_s = 1, k_n = 1:
  * N monodisperse spheres, diameter d = 1, density rho_s = 1  ->  m = pi/6, m_eff = m/2.
  * periodic triclinic box (cube of side L, V = N m / (rho_s phi)).
  * simple shear, flow x, gradient z: ``fix deform xz erate <rate> remap v flip yes``.
    ``erate`` is the engineering shear rate: d(xz)/dt = rate * L_z, i.e. the image across
    the z face moves with velocity rate*L_z along x -- exactly Lees-Edwards.  ``remap v``
    adds/removes rate*L_z to vx of atoms (and ghost atoms, with ``comm_modify vel yes``)
    crossing the z boundary, so contacts across the boundary see the correct relative velocity.
  * integrator ``fix nve/sphere`` (velocity Verlet, translations + rotations).

Contact law mapping (LAMMPS doc pair_gran):
  LAMMPS Hooke:  F = (K_n delta n - m_eff gamma_n v_n) - (K_t Ds_t + m_eff gamma_t v_t)
  paper eq.(1-2) with f = 1: identical, so K_n = k_n, K_t = k_t, gamma_n(LAMMPS) = gamma_n(paper)
  (both are "per unit effective mass", units 1/time).
  Restitution of the damped linear oscillator  x'' + gamma_n x' + (k_n/m_eff) x = 0:
     omega = sqrt(k_n/m_eff - gamma_n^2/4),   t_c = pi/omega,
     e = exp(-gamma_n t_c / 2) = exp(-gamma_n pi / sqrt(4 k_n/m_eff - gamma_n^2))   (paper)
  inverted:  gamma_n = 2 sqrt(k_n/m_eff) |ln e| / sqrt(pi^2 + ln^2 e).
  For e = 0.7, k_n = 1, m_eff = pi/12: gamma_n = 0.44093, t_c = 1.61777, dt = t_c/50 = 0.032355.

  LAMMPS Hertz:  F = sqrt(delta) sqrt(R_i R_j/(R_i+R_j)) * [same bracket], i.e. the whole
  bracket (springs AND dashpots) is multiplied by sqrt(delta R_eff), R_eff = d/4 for equal spheres.
  The paper multiplies by f = sqrt(delta/d).  Equating  sqrt(delta/d) k = sqrt(delta d/4) K:
     K_n = 2 k_n / d,  K_t = 2 k_t / d,  gamma_n(LAMMPS) = 2 gamma_n(paper) / d   (all x2 for d = 1).
  Units: the paper's k_n and gamma_n keep their Hooke units (f is dimensionless); LAMMPS's Hertz
  K_n is force/distance^2 and its gamma_n is 1/(time*distance).
  jamrheo's Hertz material is NOT the Hooke formulas: it sets t_c to the duration of the elastic
  collision reaching the reference overlap hertz_ref_overlap*d (0.01 d) and gamma_n so that this
  reference collision restitutes e (crates/dem-core/src/contact.rs).  To run that material pass
  jamrheo's own constants as ``gamma_n_override`` (the paper's gamma_n, mapped x 2/d here),
  ``tc_override`` and ``dt_override``; bench/compare_lammps.py --physics --model hertz reads them
  from the dem-core ``state_point`` example and never re-derives them.  Without the overrides the
  Hertz deck keeps the LSD gamma_n(paper) and dt = t_c(LSD)/dt_frac (the old behaviour, still used
  by the speed mode): a different, velocity-dependent material from jamrheo's.
  The tangential spring of gran/hertz/history is scaled by the same sqrt(delta R_eff) as the
  normal force, and so is jamrheo's (F_t = -f k_t u), so K_t = 2 k_t/d maps it exactly; the
  Coulomb cap uses the damped, scaled normal force in both.  LAMMPS 22 Jul 2025 clamps the Hertz
  normal force at zero only with ``limit_damping`` (not used, like jamrheo's default).

Friction: LAMMPS truncates |F_t| <= xmu |F_n| where F_n *includes* the normal damping term
(and LAMMPS does not clamp the damped normal force at zero unless ``limit_damping``; we do not
use it, matching eq.(1) literally).  dampflag = 1 with gamma_t = 0 (tangential damping off).

Stress: compute pressure with the temp/deform compute -> kinetic part about the streaming
profile u_x = rate*(z - zlo).  LAMMPS's pressure tensor is positive in compression and equals the
paper's eq.(3) sigma.  For a positive shear rate pxz is NEGATIVE; the project convention is
tau = -pxz > 0 and p = (pxx+pyy+pzz)/3 > 0.

Coordination: compute contact/atom (pairs with r < R_i + R_j), Z = sum/N = 2 N_c / N.
Mean overlap: compute pair/local dist cutoff radius (contacting pairs only, each once),
   mean delta = d - sum(dist)/N_c.

Preparation (NOT timed): create_atoms random at phi_0 = min(phi, 0.25) with ``overlap 1.0`` (no
overlaps), frictionless, then isotropic compression to the target box with fix deform (remap x)
plus fix viscous, then a short damped relaxation; velocities are then set to the linear shear
profile, friction switched to mu, the timestep counter reset to 0 and the shear run started
(that run, and only that run, is the one LAMMPS reports as "Loop time of ...").
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass

PHI_INSERT = 0.25  # random sequential insertion without overlaps is easy below ~0.3


@dataclass
class Scene:
    n: int = 2000
    phi: float = 0.60
    mu: float = 0.5
    rate: float = 1e-3
    e: float = 0.7
    kn: float = 1.0  # paper k_n (Hooke: force/length; Hertz: force/length, f = sqrt(delta/d))
    kt_over_kn: float = 2.0 / 7.0
    gamma_t: float = 0.0
    model: str = "hooke"  # "hooke" or "hertz"
    dt_frac: float = 50.0  # dt = t_c / dt_frac
    d: float = 1.0
    rho: float = 1.0
    skin: float = 0.2  # neighbor skin (units of d)
    seed: int = 12345
    # preparation
    compress_steps: int = 5000
    relax_steps: int = 2000
    prep_viscous: float = 0.5
    # shear
    steps: int = 20000
    pre_steps: int = 0  # untimed shear steps before the timed/measured run
    thermo: int = 1000  # thermo (log) interval during shear
    ts_every: int = 0  # >0: write the observable time series every ts_every steps
    ts_file: str = "ts.dat"
    observables: bool = True  # compute Z / overlap at thermo/ts steps
    # jamrheo's derived constants, passed in unchanged (Hertz: see the module docstring)
    # preparation from files (the speed mode's --prepare-once): read the atoms from `data_in`
    # instead of inserting them; `prepared` says that file is already the compressed, relaxed
    # state at phi (then only the shear stage runs); `data_out` writes the prepared state there
    # and stops before the shear stage
    data_in: str | None = None
    prepared: bool = False
    data_out: str | None = None
    gamma_n_override: float | None = None  # the paper's gamma_n (per unit m_eff; f = sqrt(delta/d))
    tc_override: float | None = None  # collision time t_c (reported only; dt is dt_override)
    dt_override: float | None = None  # time step


def derived(s: Scene) -> dict:
    m = s.rho * math.pi / 6.0 * s.d**3
    meff = m / 2.0
    w0sq = s.kn / meff
    le = abs(math.log(s.e))
    gamma_n = 2.0 * math.sqrt(w0sq) * le / math.sqrt(math.pi**2 + le**2)
    tc = math.pi / math.sqrt(w0sq - gamma_n**2 / 4.0)
    e_check = math.exp(-gamma_n * math.pi / math.sqrt(4.0 * w0sq - gamma_n**2))
    if s.gamma_n_override is not None:
        gamma_n = s.gamma_n_override
        e_check = None  # the LSD formula does not apply to the passed-in constant
    if s.tc_override is not None:
        tc = s.tc_override
    dt = s.dt_override if s.dt_override is not None else tc / s.dt_frac
    vol = s.n * m / (s.rho * s.phi)
    L = vol ** (1.0 / 3.0)
    L0 = (s.n * m / (s.rho * min(s.phi, PHI_INSERT))) ** (1.0 / 3.0)
    kt = s.kn * s.kt_over_kn
    if s.model == "hooke":
        style, fac = "gran/hooke/history", 1.0
    elif s.model == "hertz":
        # paper f = sqrt(delta/d); LAMMPS sqrt(delta * R_eff), R_eff = d/4 (equal spheres)
        style, fac = "gran/hertz/history", 1.0 / math.sqrt(s.d * (s.d / 4.0))
    else:
        raise ValueError(f"unknown model {s.model!r}")
    return dict(
        mass=m,
        meff=meff,
        gamma_n=gamma_n,
        tc=tc,
        e_check=e_check,
        dt=dt,
        volume=vol,
        L=L,
        L0=L0,
        kt=kt,
        pair_style=style,
        lmp_kn=s.kn * fac,
        lmp_kt=kt * fac,
        lmp_gamma_n=gamma_n * fac,
        lmp_gamma_t=s.gamma_t * fac,
        steps_per_strain=1.0 / (s.rate * dt),
        gammadot_hat=s.rate * s.d / math.sqrt(s.kn / (s.rho * s.d)),
    )


def make_deck(s: Scene) -> str:
    p = derived(s)
    L, L0, dt = p["L"], p["L0"], p["dt"]
    pair = lambda mu: (
        f"pair_style {p['pair_style']} {p['lmp_kn']:.12g} {p['lmp_kt']:.12g} "
        f"{p['lmp_gamma_n']:.12g} {p['lmp_gamma_t']:.12g} {mu:.12g} 1\npair_coeff * *"
    )
    vtop = s.rate * L
    lines = [
        f"# jamrheo peer deck (generated by bench/lammps/deck.py) -- {s.model}, N={s.n}, phi={s.phi}, "
        f"mu={s.mu}, rate={s.rate}, e={s.e}",
        f"# m={p['mass']:.10g} m_eff={p['meff']:.10g} gamma_n(paper)={p['gamma_n']:.10g} "
        f"t_c={p['tc']:.10g} dt={dt:.10g} L={L:.10g} steps/strain={p['steps_per_strain']:.1f}",
        "units lj",
        "atom_style sphere",
        "dimension 3",
        "boundary p p p",
        "newton on",
        "comm_modify vel yes",
    ]
    if s.data_in is not None:
        lines += [f"read_data {s.data_in}"]
    else:
        lines += [
            f"region box prism 0 {L0:.12g} 0 {L0:.12g} 0 {L0:.12g} 0 0 0 units box",
            "create_box 1 box",
            f"create_atoms 1 random {s.n} {s.seed} NULL overlap {s.d:.12g} maxtry 1000 units box",
            f"set group all diameter {s.d:.12g}",
            f"set group all density {s.rho:.12g}",
        ]
    lines += [
        f"neighbor {s.skin:.12g} bin",
        "neigh_modify delay 0 every 1 check yes",
        pair(0.0),
        f"timestep {dt:.12g}",
        "fix integ all nve/sphere",
        "thermo_modify norm no flush yes",
        "thermo 1000",
    ]
    if not s.prepared:
        lines += [
            "# ---- preparation (untimed): frictionless damped isotropic compression to the target phi",
            f"fix visc all viscous {s.prep_viscous:.12g}",
        ]
        if L0 != L:
            lines += [
                f"fix comp all deform 1 x final 0 {L:.12g} y final 0 {L:.12g} z final 0 {L:.12g} remap x",
                f"run {s.compress_steps}",
                "unfix comp",
            ]
        lines += [f"run {s.relax_steps}", "unfix visc"]
    if s.data_out is not None:
        return "\n".join(lines + [f"write_data {s.data_out}"]) + "\n"
    lines += [
        "# ---- shear stage",
        "velocity all set 0 0 0 units box",
        f"velocity all ramp vx 0 {vtop:.12g} z 0 {L:.12g} sum no units box",
        pair(s.mu),
        "reset_timestep 0",
        "compute tdef all temp/deform",
        "compute P all pressure tdef",
        "compute Pk all pressure tdef ke",
        f"variable strain equal step*{dt:.12g}*{s.rate:.12g}",
        "variable p equal (c_P[1]+c_P[2]+c_P[3])/3",
        "variable tau equal -c_P[5]",
        "variable pk equal (c_Pk[1]+c_Pk[2]+c_Pk[3])/3",
    ]
    obs = ["v_strain", "v_p", "v_tau", "c_P[1]", "c_P[2]", "c_P[3]", "c_P[4]", "c_P[5]", "c_P[6]", "v_pk"]
    if s.observables:
        lines += [
            "compute cn all contact/atom",
            "compute cnsum all reduce sum c_cn",
            f"variable Z equal c_cnsum/{s.n}",
            "compute pl all pair/local dist cutoff radius",
            "compute dsum all reduce sum c_pl inputs local",
            "variable nc equal c_cnsum/2",
            "variable dsum equal c_dsum",
        ]
        obs += ["v_Z", "v_nc", "v_dsum"]
    lines += [
        "thermo_style custom step " + " ".join(obs) + " cpuremain",
        "thermo_modify norm no flush yes",
        f"thermo {s.thermo}",
        f"fix shear all deform 1 xz erate {s.rate:.12g} remap v flip yes",
    ]
    if s.pre_steps > 0:
        lines += [f"run {s.pre_steps}"]
    if s.ts_every > 0:
        lines += [f"fix ts all ave/time {s.ts_every} 1 {s.ts_every} " + " ".join(obs) + f" file {s.ts_file}"]
    lines += [f"run {s.steps}"]
    return "\n".join(lines) + "\n"


def write_lattice_data(s: Scene, path: str) -> None:
    """The atoms of `s` at phi = min(phi, PHI_INSERT) as a LAMMPS data file: N sites of a simple
    cubic lattice filling the insertion box, chosen at random (seeded), each jittered by at most
    a tenth of the free gap.  It replaces `create_atoms random ... overlap`, whose overlap check
    makes insertion quadratic in N (many minutes at N = 128 000)."""
    import random

    p = derived(s)
    L0 = p["L0"]
    side = math.ceil(s.n ** (1.0 / 3.0))
    while side**3 < s.n:
        side += 1
    a = L0 / side
    if a <= s.d:
        raise ValueError(f"lattice spacing {a:.4g} <= d at phi {min(s.phi, PHI_INSERT)}")
    rng = random.Random(s.seed)
    sites = rng.sample(range(side**3), s.n)
    jit = 0.1 * (a - s.d) / 2.0
    out = [
        f"jamrheo peer lattice insertion: N={s.n} phi={min(s.phi, PHI_INSERT)} seed={s.seed}",
        "",
        f"{s.n} atoms",
        "1 atom types",
        "",
        f"0 {L0:.12g} xlo xhi",
        f"0 {L0:.12g} ylo yhi",
        f"0 {L0:.12g} zlo zhi",
        "0 0 0 xy xz yz",
        "",
        "Atoms # sphere",
        "",
    ]
    for k, site in enumerate(sites, start=1):
        i, j, l = site % side, (site // side) % side, site // (side * side)
        x, y, z = ((c + 0.5) * a + rng.uniform(-jit, jit) for c in (i, j, l))
        out.append(f"{k} 1 {s.d:.12g} {s.rho:.12g} {x:.12g} {y:.12g} {z:.12g}")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def make_collision_deck(s: Scene, v0: float, steps: int, out_file: str = "collision.dat") -> str:
    """Two spheres of the scene's material meeting head on along x at relative speed v0.

    They start just touching (r = d), so contact begins at t = 0; every step writes
    the centre distance r and the relative velocity to ``out_file``.  Gravity-free,
    frictionless (a head-on impact has no tangential motion), in a large periodic box.
    """
    p = derived(s)
    box = 10.0 * s.d
    c = 0.5 * box
    lines = [
        f"# jamrheo peer deck (bench/lammps/deck.py): binary {s.model} collision at v0={v0:.12g}",
        f"# gamma_n(paper)={p['gamma_n']:.12g} t_c={p['tc']:.12g} dt={p['dt']:.12g}",
        "units lj",
        "atom_style sphere",
        "atom_modify map array",
        "dimension 3",
        "boundary p p p",
        "newton on",
        "comm_modify vel yes",
        f"region box block 0 {box:.12g} 0 {box:.12g} 0 {box:.12g} units box",
        "create_box 1 box",
        f"create_atoms 1 single {c - 0.5 * s.d:.17g} {c:.17g} {c:.17g} units box",
        f"create_atoms 1 single {c + 0.5 * s.d:.17g} {c:.17g} {c:.17g} units box",
        f"set group all diameter {s.d:.17g}",
        f"set group all density {s.rho:.17g}",
        f"neighbor {s.skin:.12g} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"pair_style {p['pair_style']} {p['lmp_kn']:.17g} {p['lmp_kt']:.17g} {p['lmp_gamma_n']:.17g} "
        f"{p['lmp_gamma_t']:.17g} 0 1",
        "pair_coeff * *",
        f"timestep {p['dt']:.17g}",
        "fix integ all nve/sphere",
        "group a id 1",
        "group b id 2",
        f"velocity a set {0.5 * v0:.17g} 0 0 units box",
        f"velocity b set {-0.5 * v0:.17g} 0 0 units box",
        "variable r equal x[2]-x[1]",
        "variable vrel equal vx[1]-vx[2]",
        f'fix out all ave/time 1 1 1 v_r v_vrel file {out_file} format " %.17g"',
        "thermo 1000",
        f"run {steps}",
    ]
    return "\n".join(lines) + "\n"


def collision_from_series(rows: list[tuple[float, float, float]], d: float, v0: float, dt: float) -> dict:
    """Restitution and duration of a collision from (step, r, vrel) rows starting at r = d.

    Contact lasts while r < d; the exit time is interpolated linearly between the two steps
    that bracket r = d, and e = -vrel / v0 once the spheres have separated.
    """
    inside = False
    for (s0, r0, _), (s1, r1, v1) in zip(rows, rows[1:]):
        if r1 < d:
            inside = True
        elif inside:
            frac = (d - r0) / (r1 - r0)
            t_exit = (s0 + frac * (s1 - s0)) * dt
            return dict(restitution=-v1 / v0, duration=t_exit, contact_steps=int(s1))
    raise RuntimeError("the spheres did not separate within the run")


# ---------------------------------------------------------------- running helpers


def find_lmp(explicit: str | None = None) -> tuple[str, dict]:
    """Return (path to the lmp ELF binary, env) for the PyPI `lammps` wheel.

    The wheel's binary sits in the installed `lammps` package folder and needs the mpich wheel's
    libmpi.so.12, which lives in <python prefix>/lib; we set LD_LIBRARY_PATH accordingly.
    """
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = env.get("JAMRHEO_LMP_OMP", "1")
    prefix = sys.prefix
    libdir = os.path.join(prefix, "lib")
    env["LD_LIBRARY_PATH"] = libdir + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    if explicit:
        return explicit, env
    try:
        import lammps  # noqa: F401  (only to locate the wheel's files)

        cand = os.path.join(os.path.dirname(lammps.__file__), "lmp")
        if os.path.isfile(cand):
            return cand, env
    except ImportError:
        pass
    for c in ("lmp", "lmp_serial", "lmp_mpi"):
        w = shutil.which(c)
        if w:
            return w, env
    raise FileNotFoundError("no LAMMPS executable found: `pip install lammps mpich` or pass --lmp PATH")


def find_mpirun() -> str | None:
    cand = os.path.join(sys.prefix, "bin", "mpirun")  # mpich wheel's hydra mpirun
    if os.path.isfile(cand):
        return cand
    return shutil.which("mpirun")


def lmp_command(lmp: str, deck_path: str, log_path: str, nprocs: int = 1, suffix: str | None = None) -> list[str]:
    cmd = [lmp, "-in", deck_path, "-log", log_path, "-screen", "none", "-nocite"]
    if suffix == "omp":  # the OPENMP package's styles, one thread per rank
        cmd += ["-sf", "omp", "-pk", "omp", "1"]
    elif suffix is not None:
        raise ValueError(f"invalid parameter `suffix` = {suffix!r}: only 'omp' or None")
    if nprocs > 1:
        mpirun = find_mpirun()
        if mpirun is None:
            raise FileNotFoundError("nprocs > 1 needs mpirun (pip install mpich)")
        cmd = [mpirun, "-np", str(nprocs)] + cmd
    return cmd


LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def parse_loop_times(log_text: str) -> list[tuple[float, int, int, int]]:
    return [(float(a), int(b), int(c), int(d)) for a, b, c, d in LOOP_RE.findall(log_text)]


def run_lammps(
    s: Scene, workdir: str, lmp: str | None = None, nprocs: int = 1, tag: str = "run", suffix: str | None = None
) -> dict:
    """Write the deck, run LAMMPS, return timing of the LAST run command (the shear run)."""
    os.makedirs(workdir, exist_ok=True)
    deck = os.path.join(workdir, f"in.{tag}")
    log = os.path.join(workdir, f"log.{tag}")
    with open(deck, "w") as f:
        f.write(make_deck(s))
    exe, env = find_lmp(lmp)
    cmd = lmp_command(exe, os.path.basename(deck), os.path.basename(log), nprocs, suffix)
    r = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True)
    text = open(log).read() if os.path.exists(log) else ""
    if r.returncode != 0:
        tail = "\n".join((text or r.stdout + r.stderr).splitlines()[-20:])
        raise RuntimeError(f"LAMMPS failed (rc={r.returncode}): {' '.join(cmd)}\n{tail}")
    loops = parse_loop_times(text)
    t, procs, steps, natoms = loops[-1]
    cpu = re.findall(r"([0-9.]+)% CPU use", text)
    return dict(
        cmd=cmd,
        cwd=workdir,
        env_ld=env["LD_LIBRARY_PATH"],
        loop_time=t,
        procs=procs,
        cpu_use_percent=float(cpu[-1]) if cpu else None,
        steps=steps,
        natoms=natoms,
        particle_steps_per_s=natoms * steps / t,
        log=log,
        deck=deck,
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for k, v in asdict(Scene()).items():
        kind = float if v is None else int if isinstance(v, bool) else type(v)
        ap.add_argument("--" + k.replace("_", "-"), type=kind, default=v)
    ap.add_argument("-o", "--out", default="-", help="deck file ('-' = stdout)")
    a = ap.parse_args(argv)
    s = Scene(**{k: getattr(a, k) for k in asdict(Scene())})
    deck = make_deck(s)
    if a.out == "-":
        sys.stdout.write(deck)
    else:
        with open(a.out, "w") as f:
            f.write(deck)
    for k, v in derived(s).items():
        print(f"# {k} = {v}", file=sys.stderr)


if __name__ == "__main__":
    main()
