"""The measured time-step stability map: the largest stable dt / t_c, Hooke and Hertz, by bisection.

``python bench/dt_stability.py run`` measures, for Hooke and Hertz, e in {0.1, 0.3, 0.5, 0.7, 0.9, 0.99} and
mu in {0, 0.5}, the largest dt / t_c at which the engine stays stable in

* a **binary collision** (N = 2 in an 8 d box, no shear): head-on at mu = 0, at an impact parameter of d/2
  at mu = 0.5 (so the tangential spring and the spins take part); Hooke at an impact speed of 0.1
  (largest overlap ~0.05 d), Hertz at the reference collision (largest overlap ``hertz_ref_overlap`` =
  0.01 d, the one t_c is defined by) and at a fast one (0.1 d). Sixteen contact phases (the gap at the
  start spread over one step's travel) are run per dt;
* **dense sheared packings**: N = 500 at phi = 0.55, 0.60, 0.64 and 0.68 (0.68 is over-compressed for
  every mu), gamma_hat = 1e-3, prepared by the engine at random and sheared for one strain at dt = t_c/50,
  e = 0.7; each trial continues that state (``Simulation.from_state`` with its forces and tangential
  histories) at the trial's e and dt for 200 t_c.

*Unstable* means: for a collision, the engine stops it (``SimulationError``: overlap past ``max_overlap``
= 0.3 d, or non-finite), the spheres do not bounce apart (they pass through each other or stay in contact
after 8 t_c), or the phase-averaged kinetic energy (translation and rotation) after the collision exceeds
the energy before it (the collisions feed energy into a gas); for a packing, the engine stops the run
within 200 t_c, or the largest fluctuating kinetic energy of the run (one sample per t_c) exceeds 10 times
that of the same 200 t_c at dt = t_c/50, or the run's mean p departs from that at t_c/50 by more than 25 % (and by more than 3 times the
difference between the runs at t_c/50 and t_c/40, where a packing still relaxing makes p scatter)
(spurious heating: past the edge a dense packing is heated by its unstable contact modes until they
open, and p falls by tens of percent, long before anything blows up). Stable runs of a flowing packing
scatter in p between trajectories (chaos; <= 10 % mostly, once 28 % at phi = 0.55), so a move of p alone
counts only when a second trajectory, at a dt 0.1 % smaller, fails too.
Each edge is bisected in x = (dt/t_c) / L, L = the closed-form binary-contact limit of
``dem_core::stability::stable_dt_over_tc`` (reimplemented here and checked against the engine's own
refusal for every case), to hi/lo < 1.02, then probed below at 0.3, 0.5, 0.7 and 0.9 of the edge (a
failure there lowers the edge to the largest stable x below it); the binary collisions at e = 0.99,
where a collision's energy error is as large as its dissipation and the verdict is not monotone in dt,
are scanned from the bisected edge down to 0.3 of it in steps of 3 %.

The time-step refusals are lifted for the trials only, through ``jamrheo._core._with_dt_refusal_lifted``
(bench and test use only; a run made so is outside the engine's promise).

``python bench/dt_stability.py run`` caches every edge in ``bench/results/dt_stability.json`` (a rerun
skips what is there; ``--only hooke`` etc. restricts it); ``python bench/dt_stability.py report`` writes
``bench/results/dt_stability.txt`` and prints the tables of docs/stability.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "bench" / "results" / "dt_stability.json"
TEXT = ROOT / "bench" / "results" / "dt_stability.txt"

CONTACTS = ("hooke", "hertz")
ES = (0.1, 0.3, 0.5, 0.7, 0.9, 0.99)
MUS = (0.0, 0.5)
PHIS = (0.55, 0.60, 0.64, 0.68)
RATE = 1e-3
N = 500
SEED = 1
PREP_STRAIN = 1.0
PREP_DT = 0.02
PREP_E = 0.7
HORIZON_TC = 200.0
KE_FACTOR = 10.0
P_TOL = 0.25
REF_DT = 0.02
REF_DT2 = 0.025
PHASES = 16
BOX = 8.0
TOL = 1.02
PROBES = (0.3, 0.5, 0.7, 0.9)
#: The engine's refusal, dt/t_c <= min(MAX_DT_OVER_TC, SAFETY[contact] x L) (config.rs, stability.rs), as set
#: from this map; each edge records the fraction in force when it was measured (0.5 for both laws then).
MAX_DT_OVER_TC = 0.2
SAFETY = {"hooke": 0.3, "hertz": 0.5}

#: Binary scenes: name -> (contact, largest overlap of the elastic collision in d, or None for Hooke's 0.1 speed).
BINARY = {"hooke": (("binary", None),), "hertz": (("binary, delta 0.01 d", 0.01), ("binary, delta 0.1 d", 0.1))}


def _core():
    from jamrheo import _core

    return _core


def lifted(f):
    """``f()`` with the engine's time-step refusals lifted (for these trials only)."""
    return _core()._with_dt_refusal_lifted(f)


def binary_limit(cfg: dict[str, Any]) -> float:
    """``stable_dt_over_tc`` of dem-core (stability.rs), from the engine's derived constants."""
    core = _core()
    full = {**core.default_config(), **cfg}
    m = lifted(lambda: core.validate_config(**{**cfg, "n": max(cfg.get("n", N), 500), "dt_over_tc": 1e-3}))
    dmin = full["diameter"] * (1.0 - full["polydispersity"])
    meff = 0.5 * full["density"] * math.pi / 6.0 * dmin**3
    if full["contact"] == "hooke":
        sn, st, damp = 1.0, 1.0, 1.0
    else:
        f = math.sqrt(full["max_overlap"])
        sn, st, damp = 1.5 * f, f, f

    def lim(w2: float, g: float) -> float:
        return (math.sqrt(g * g + 4.0 * w2) - g) / w2

    dt = lim(sn * m["kn"] / meff, damp * m["gamma_n"])
    if full["mu"] > 0 and m["kt"] > 0:
        dt = min(dt, lim(3.5 * st * m["kt"] / meff, 3.5 * damp * m["gamma_t"]))
    return dt / m["t_c"]


def check_against_engine(cfg: dict[str, Any], L: float) -> float:
    """The engine's refusal threshold for ``cfg``, asserted to be min(0.2, SAFETY L) (so L is the engine's)."""
    core = _core()
    allowed = min(MAX_DT_OVER_TC, SAFETY[cfg["contact"]] * L)
    probe = {**cfg, "n": 500}
    core.validate_config(**{**probe, "dt_over_tc": allowed * (1 - 1e-9)})
    try:
        core.validate_config(**{**probe, "dt_over_tc": allowed * (1 + 1e-6)})
    except core.InvalidParameterError:
        return allowed
    raise AssertionError(f"the engine accepts dt/t_c above {allowed} for {cfg}")


# ----- binary collisions --------------------------------------------------------------------------------


def _kinetic(sim) -> float:
    m, d = sim.masses, sim.diameters
    v, w = sim.velocities, sim.spins
    return float(0.5 * np.sum(m * np.sum(v * v, axis=1)) + 0.5 * np.sum(0.1 * m * d * d * np.sum(w * w, axis=1)))


_MATERIALS: dict[str, dict[str, Any]] = {}


def _material(cfg: dict[str, Any]) -> dict[str, Any]:
    key = json.dumps(cfg, sort_keys=True)
    if key not in _MATERIALS:
        _MATERIALS[key] = lifted(lambda: _core().validate_config(**{**cfg, "n": 500}))
    return _MATERIALS[key]


def collide(cfg: dict[str, Any], speed: float, phase: float) -> dict[str, Any]:
    """One collision at ``cfg['dt_over_tc']``; the gap at the start is ``phase`` of a step's travel."""
    import jamrheo

    m = _material(cfg)
    dt, tc = m["dt"], m["t_c"]
    gap = speed * dt * phase
    b = 0.5 if cfg["mu"] > 0 else 0.0  # impact parameter (d)
    sep = math.sqrt(1.0 - b * b) + gap  # along x at the start; contact at distance 1
    c = BOX / 2
    x = np.array([[c - sep / 2, c - b / 2, c], [c + sep / 2, c + b / 2, c]])
    v = np.array([[speed / 2, 0.0, 0.0], [-speed / 2, 0.0, 0.0]])
    sim = lifted(
        lambda: jamrheo.Simulation.from_state(
            box=[BOX] * 3, positions=x, velocities=v, spins=np.zeros((2, 3)), diameters=[1.0, 1.0], **cfg
        )
    )
    e0 = _kinetic(sim)
    budget = math.ceil((gap / speed + 8.0 * tc) / dt) + 2
    chunk = max(1, math.ceil(0.25 * tc / dt))
    done = 0
    while True:
        try:
            sim.run(chunk)
        except jamrheo.SimulationError as err:
            return {"unstable": f"SimulationError at step {err.step}: {err.cause}"}
        done += chunk
        r = sim.positions[1] - sim.positions[0]
        r -= BOX * np.round(r / BOX)
        rel = sim.velocities[1] - sim.velocities[0]
        if not len(sim.contacts["i"]) and float(np.dot(rel, r)) > 0.0:
            break  # apart and separating
        if done >= budget:
            return {"unstable": "still in contact after 8 t_c"}
    if r[0] < 0.0:
        return {"unstable": "no bounce (the spheres passed through each other)"}
    return {"energy_ratio": _kinetic(sim) / e0}


def binary_trial(cfg: dict[str, Any], speed: float) -> dict[str, Any]:
    ratios, failure = [], None
    for k in range(PHASES):
        r = collide(cfg, speed, (k + 0.5) / PHASES)
        if "unstable" in r:
            failure = r["unstable"]
            break
        ratios.append(r["energy_ratio"])
    if failure is not None:
        return {"stable": False, "cause": failure}
    mean = float(np.mean(ratios))
    out = {"energy_ratio_mean": mean, "energy_ratio_max": float(np.max(ratios))}
    if mean > 1.0:
        return {"stable": False, "cause": f"collisions create energy (phase-mean KE after/before {mean:.4f})", **out}
    return {"stable": True, **out}


def hertz_speed(cfg: dict[str, Any], delta: float) -> float:
    """Impact speed of the elastic Hertz collision that reaches ``delta`` d (m v^2/2 = (2/5) K delta^(5/2))."""
    full = {**_core().default_config(), **cfg}
    d = full["diameter"]
    meff = 0.5 * full["density"] * math.pi / 6.0 * d**3
    kh = full["kn"] / math.sqrt(d)
    return math.sqrt(0.8 * kh * (delta * d) ** 2.5 / meff)


# ----- sheared packings ---------------------------------------------------------------------------------


def prepared_state(
    contact: str, mu: float, phi: float, n: int = N, rate: float = RATE
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A state sheared at ``rate`` for PREP_STRAIN from the engine's random packing, and its config."""
    import jamrheo

    sim = jamrheo.Simulation(
        n=n,
        phi=phi,
        mu=mu,
        contact=contact,
        restitution=PREP_E,
        shear_rate=rate,
        dt_over_tc=PREP_DT,
        seed=SEED,
        threads=1,
        sample_interval=max(1, _prep_steps(contact, rate) // 20),
    )
    sim.run(sim.steps_for_strain(PREP_STRAIN))
    s = sim.samples
    state = {
        "box": sim.box,
        "positions": sim.positions,
        "velocities": sim.velocities,
        "spins": sim.spins,
        "diameters": sim.diameters,
        "offset": sim.offset,
        "strain": sim.strain,
        "forces": sim.forces,
        "torques": sim.torques,
        "histories": sim.histories,
    }
    info = {
        "p": float(np.mean(s["p"][-5:])),
        "z": float(np.mean(s["z"][-5:])),
        "mean_overlap": float(np.mean(s["mean_overlap"][-5:])),
        "max_overlap": float(np.max(s["max_overlap"][-5:])),
    }
    return state, info


def _prep_steps(contact: str, rate: float) -> int:
    m = _core().validate_config(contact=contact, dt_over_tc=PREP_DT)
    return math.ceil(PREP_STRAIN / (rate * m["dt"]))


def reference(state: dict[str, Any], cfg: dict[str, Any], horizon_tc: float) -> dict[str, Any]:
    """The run at t_c/50, and the relative scatter of p against a second stable run (at t_c/40)."""
    ref = packing_run(state, cfg, REF_DT, horizon_tc)
    ref2 = packing_run(state, cfg, REF_DT2, horizon_tc)
    assert "stopped" not in ref and "stopped" not in ref2, (ref, ref2)
    return {**ref, "p_scatter": abs(ref2["p_mean"] / ref["p_mean"] - 1.0), "ke_t_c_40": ref2["ke_max"] / ref["ke_max"]}


def packing_run(state: dict[str, Any], cfg: dict[str, Any], f: float, horizon_tc: float) -> dict[str, Any]:
    import jamrheo

    every = max(1, round(1.0 / f))
    steps = math.ceil(horizon_tc / f)
    c = {**cfg, "dt_over_tc": f, "sample_interval": every}
    sim = lifted(lambda: jamrheo.Simulation.from_state(**state, **c))
    try:
        sim.run(steps)
    except jamrheo.SimulationError as err:
        return {"stopped": f"SimulationError at step {err.step} ({err.step * f:.1f} t_c): {err.cause}"}
    s = sim.samples
    for k in ("p", "ke_fluct", "max_overlap"):
        assert np.all(np.isfinite(s[k])), "a non-finite sample without a SimulationError"
    return {
        "ke_max": float(np.max(s["ke_fluct"])),
        "p_mean": float(np.mean(s["p"])),
        "max_overlap": float(np.max(s["max_overlap"])),
    }


def packing_trial(state, cfg, f, ref, horizon_tc, confirm: bool = True) -> dict[str, Any]:
    r = packing_run(state, cfg, f, horizon_tc)
    if "stopped" in r:
        return {"stable": False, "cause": r["stopped"]}
    ke = r["ke_max"] / ref["ke_max"]
    out = {"ke_over_ref": ke, "p_over_ref": r["p_mean"] / ref["p_mean"], "max_overlap": r["max_overlap"]}
    if ke > KE_FACTOR:
        return {"stable": False, "cause": f"spurious heating: largest KE_fluct {ke:.3g} x that at t_c/50", **out}
    if abs(out["p_over_ref"] - 1.0) > max(P_TOL, 3.0 * ref["p_scatter"]):
        # A flowing packing's p scatters between trajectories: a move of p alone counts only if a
        # second trajectory (dt 0.1 % smaller) fails too.
        if confirm and packing_trial(state, cfg, f * 0.999, ref, horizon_tc, confirm=False)["stable"]:
            return {"stable": True, "p_unconfirmed": out["p_over_ref"], **out}
        return {"stable": False, "cause": f"p moved: mean p {out['p_over_ref']:.3g} x that at t_c/50", **out}
    return {"stable": True, **out}


# ----- the bisection ------------------------------------------------------------------------------------


def bisect(trial, L: float, scan: bool = False) -> dict[str, Any]:
    """The largest stable x = (dt/t_c) / L, to hi/lo < TOL; ``trial(f)`` -> {"stable": bool, ...}.

    With ``scan``, every x = edge x 0.97^k down to 0.3 edge is tried too (for e = 0.99, where a
    collision's energy error is as large as its dissipation and the verdict is not monotone in dt)."""
    seen: dict[float, dict[str, Any]] = {}

    def at(x: float) -> dict[str, Any]:
        if x not in seen:
            seen[x] = trial(x * L)
        return seen[x]

    lo, hi = 0.25, 1.0
    while not at(lo)["stable"]:
        hi, lo = lo, lo / 2
        if lo < 1e-3:
            raise RuntimeError("unstable at x = 1e-3")
    while at(hi)["stable"]:
        lo, hi = hi, hi * 2
        if hi > 64:
            raise RuntimeError("stable up to x = 64")
    while hi / lo > TOL:
        mid = math.sqrt(lo * hi)
        if at(mid)["stable"]:
            lo = mid
        else:
            hi = mid
    probes_failed = []
    factors = list(PROBES)
    if scan:
        factors = sorted(set(factors) | {0.97**k for k in range(1, 40) if 0.97**k >= 0.3}, reverse=True)
    for p in factors:
        if not at(lo * p)["stable"]:
            probes_failed.append(round(p, 4))
    first_bad = min(x for x, r in seen.items() if not r["stable"])
    edge = max((x for x, r in seen.items() if r["stable"] and x < first_bad), default=0.0)
    return {
        "x_edge": edge,
        "x_first_unstable": first_bad,
        "at_edge": seen.get(edge, {}),
        "past_edge": seen[first_bad],
        "probes_failed": probes_failed,
        "n_trials": len(seen),
        "trials": {f"{x:.5f}": r.get("cause", "stable") for x, r in sorted(seen.items())},
    }


# ----- the map ------------------------------------------------------------------------------------------


def _key(scene: str, contact: str, mu: float, e: float) -> str:
    return f"{scene} | {contact} | mu={mu:g} | e={e:g}"


def _save(data: dict[str, Any]) -> None:
    tmp = CACHE.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=False, allow_nan=False) + "\n")
    os.replace(tmp, CACHE)


def _record(data, key, cfg, L, res, extra, t0) -> None:
    f_allowed = check_against_engine(cfg, L)
    data["edges"][key] = {
        "limit": L,
        "allowed": f_allowed,
        "safety_when_measured": SAFETY[cfg["contact"]],
        "dt_over_tc_edge": res["x_edge"] * L,
        **res,
        **extra,
        "cpu_s": time.process_time() - t0,
    }
    _save(data)
    r = data["edges"][key]
    print(
        f"{key}: L = {L:.4f}, edge x = {r['x_edge']:.3f} (dt/t_c = {r['dt_over_tc_edge']:.4f}), "
        f"allowed {f_allowed:.4f}, past it: {r['past_edge'].get('cause')}  [{r['cpu_s']:.1f} s]",
        flush=True,
    )


def setup() -> dict[str, Any]:
    return {
        "n": N,
        "seed": SEED,
        "rate": RATE,
        "prep_strain": PREP_STRAIN,
        "prep_dt_over_tc": PREP_DT,
        "prep_e": PREP_E,
        "horizon_tc": HORIZON_TC,
        "ke_factor": KE_FACTOR,
        "p_tol": P_TOL,
        "ref_dt_over_tc": REF_DT,
        "phases": PHASES,
        "tolerance": TOL,
        "probes": list(PROBES),
        "max_dt_over_tc": MAX_DT_OVER_TC,
    }


def cmd_run(only: str | None) -> None:
    data = json.loads(CACHE.read_text()) if CACHE.exists() else {"setup": setup(), "edges": {}, "states": {}}
    want = (lambda k: only in k) if only else (lambda k: True)
    for contact in CONTACTS:
        for scene, delta in BINARY[contact]:
            for mu in MUS:
                for e in ES:
                    key = _key(scene, contact, mu, e)
                    if key in data["edges"] or not want(key):
                        continue
                    t0 = time.process_time()
                    cfg = {"n": 2, "contact": contact, "restitution": e, "mu": mu, "shear_rate": 0.0}
                    cfg["sample_interval"] = 10**9
                    speed = 0.1 if delta is None else hertz_speed(cfg, delta)
                    L = binary_limit(cfg)
                    res = bisect(
                        lambda f, cfg=cfg, speed=speed: binary_trial({**cfg, "dt_over_tc": f}, speed), L, scan=e >= 0.99
                    )
                    _record(data, key, cfg, L, res, {"speed": speed}, t0)
        for mu in MUS:
            for phi in PHIS:
                scene = f"sheared phi {phi:.2f}"
                keys = [_key(scene, contact, mu, e) for e in ES]
                if all(k in data["edges"] or not want(k) for k in keys):
                    continue
                t0 = time.process_time()
                state, info = prepared_state(contact, mu, phi)
                data["states"][f"{scene} | {contact} | mu={mu:g}"] = {**info, "prep_cpu_s": time.process_time() - t0}
                base = {"n": N, "phi": phi, "contact": contact, "mu": mu, "shear_rate": RATE, "threads": 1}
                for e, key in zip(ES, keys, strict=True):
                    if key in data["edges"] or not want(key):
                        continue
                    t0 = time.process_time()
                    cfg = {**base, "restitution": e}
                    L = binary_limit(cfg)
                    ref = reference(state, cfg, HORIZON_TC)
                    res = bisect(
                        lambda f, cfg=cfg, ref=ref, state=state: packing_trial(state, cfg, f, ref, HORIZON_TC),
                        L,
                    )
                    _record(data, key, cfg, L, res, {"ref": ref}, t0)
    sensitivity(data, want)
    report(data)


def sensitivity(data: dict[str, Any], want) -> None:
    """The densest Hooke edges again with 4x the particles and with a 5x longer horizon; the densest
    frictional ones at 10x and 30x the shear rate (larger overlaps: a stiffer Hertz contact)."""
    cases = [
        (label, n, horizon, rate, contact, mu)
        for label, n, horizon, rate in (
            ("N = 2000", 2000, HORIZON_TC, RATE),
            ("horizon 1000 t_c", N, 5 * HORIZON_TC, RATE),
        )
        for contact, mu in (("hooke", 0.5), ("hooke", 0.0))
    ]
    cases += [
        (f"rate {rate:g}", N, HORIZON_TC, rate, contact, 0.5) for rate in (1e-2, 3e-2) for contact in ("hertz", "hooke")
    ]
    phi, e = 0.68, 0.7
    for label, n, horizon, rate, contact, mu in cases:
        key = f"sensitivity {label} | " + _key(f"sheared phi {phi:.2f}", contact, mu, e)
        if key in data["edges"] or not want(key):
            continue
        t0 = time.process_time()
        try:
            state, info = prepared_state(contact, mu, phi, n=n, rate=rate)
        except Exception as err:  # noqa: BLE001 -- a preparation the engine stops is a result too
            data["edges"][key] = {"preparation_failed": str(err)}
            _save(data)
            print(f"{key}: the preparation failed: {err}", flush=True)
            continue
        cfg = {"n": n, "phi": phi, "contact": contact, "mu": mu, "shear_rate": rate, "threads": 1, "restitution": e}
        L = binary_limit(cfg)
        ref = reference(state, cfg, horizon)
        res = bisect(lambda f, cfg=cfg, ref=ref, h=horizon, state=state: packing_trial(state, cfg, f, ref, h), L)
        _record(data, key, cfg, L, res, {"ref": ref, "state": info}, t0)


# ----- the report ---------------------------------------------------------------------------------------


def report(data: dict[str, Any], out=None) -> None:
    lines: list[str] = []
    edges = data["edges"]
    scenes = []
    for k in edges:
        if k.startswith("sensitivity"):
            continue
        scene, contact, mu, _ = k.split(" | ")
        if (scene, contact, mu) not in scenes:
            scenes.append((scene, contact, mu))
    lines.append(
        "Edge x = largest stable (dt/t_c) / L, L = the closed-form binary limit (stable_dt_over_tc); "
        "in brackets the edge's dt/t_c."
    )
    lines.append("")
    lines.append("| contact | mu | scene | " + " | ".join(f"e = {e:g}" for e in ES) + " |")
    lines.append("|---" * (3 + len(ES)) + "|")
    for contact in CONTACTS:
        for mu in MUS:
            for scene, c, m in scenes:
                if c != contact or m != f"mu={mu:g}":
                    continue
                cells = []
                for e in ES:
                    r = edges.get(_key(scene, contact, mu, e))
                    cells.append("" if r is None else f"{r['x_edge']:.2f} ({r['dt_over_tc_edge']:.3f})")
                lines.append(f"| {contact} | {mu:g} | {scene} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        "The closed-form limit L, the smallest edge over the map's scenes (dt/t_c, with x), the refusal "
        "when the map was made (min(0.2, 0.5 L)) and now (min(0.2, SAFETY L), SAFETY = "
        + ", ".join(f"{k} {v:g}" for k, v in SAFETY.items())
        + "), and the margin edge / refusal now:"
    )
    lines.append("")
    lines.append("| contact | e | L | smallest edge | where | refused above, then | now | margin now |")
    lines.append("|---|---|---|---|---|---|---|---|")
    main = {k: v for k, v in edges.items() if not k.startswith("sensitivity")}
    for contact in CONTACTS:
        for e in ES:
            rows = {k: v for k, v in main.items() if k.split(" | ")[1] == contact and k.endswith(f"| e={e:g}")}
            if not rows:
                continue
            k = min(rows, key=lambda k: rows[k]["dt_over_tc_edge"])
            r = rows[k]
            now = min(MAX_DT_OVER_TC, SAFETY[contact] * r["limit"])
            scene, _, mu, _ = k.split(" | ")
            lines.append(
                f"| {contact} | {e:g} | {r['limit']:.4f} | {r['dt_over_tc_edge']:.4f} (x {r['x_edge']:.3f}) | "
                f"{scene}, {mu} | {r['allowed']:.4f} | {now:.4f} | {r['dt_over_tc_edge'] / now:.2f} |"
            )
    if main:
        worst = min(main, key=lambda k: main[k]["x_edge"])
        then = min(main, key=lambda k: main[k]["dt_over_tc_edge"] / main[k]["allowed"])
        lines.append("")
        lines.append(f"Smallest edge: x = {main[worst]['x_edge']:.3f} at {worst}.")
        m = main[then]
        lines.append(
            f"Smallest margin of the refusal when the map was made: {m['dt_over_tc_edge'] / m['allowed']:.2f} "
            f"(edge {m['dt_over_tc_edge']:.4f}, refused above {m['allowed']:.4f}) at {then}."
        )
        causes: dict[str, int] = {}
        for v in main.values():
            c = v["past_edge"].get("cause", "")
            if c.startswith("SimulationError"):
                kind = "SimulationError: " + (
                    "overlap past max_overlap" if "max_overlap" in c else c.split(": ", 2)[-1]
                )
            else:
                kind = c.split(":")[0].split(" (")[0]
            causes[kind] = causes.get(kind, 0) + 1
        lines.append("")
        lines.append("What the first unstable dt did (counts over the map):")
        for k, v in sorted(causes.items(), key=lambda kv: -kv[1]):
            lines.append(f"  {v:3d}  {k}")
        fails = [k for k, v in main.items() if v["probes_failed"]]
        lines.append(f"Non-monotone cases (a probe below the bisected edge failed): {len(fails)} {fails}")
    sens = {k: v for k, v in edges.items() if k.startswith("sensitivity")}
    if sens:
        lines.append("")
        lines.append("Sensitivity of the densest edges (against N = 500, 200 t_c):")
        for k, v in sens.items():
            base = edges.get(k.split(" | ", 1)[1])
            b = f" (against {base['x_edge']:.3f})" if base else ""
            lines.append(f"  {k}: x = {v['x_edge']:.3f}{b}")
    if data.get("states"):
        lines.append("")
        lines.append("The prepared packings (last samples of the preparation, e = 0.7, dt = t_c/50):")
        lines.append("")
        lines.append("| state | p | Z | mean overlap / d | max overlap / d |")
        lines.append("|---|---|---|---|---|")
        for k, v in data["states"].items():
            lines.append(f"| {k} | {v['p']:.3g} | {v['z']:.2f} | {v['mean_overlap']:.4f} | {v['max_overlap']:.4f} |")
    cpu = sum(v.get("cpu_s", 0) for v in edges.values()) + sum(
        v.get("prep_cpu_s", 0) for v in data.get("states", {}).values()
    )
    lines.append("")
    lines.append(f"CPU: {cpu / 60:.1f} core-minutes.")
    text = "\n".join(lines) + "\n"
    TEXT.write_text(text)
    print(text, file=out or sys.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run", help="measure what is not cached, then write the report")
    run.add_argument("--only", help="only the cases whose key contains this text (e.g. 'hertz', 'binary')")
    sub.add_parser("report", help="the report from the cache")
    args = ap.parse_args()
    if args.cmd == "run":
        cmd_run(args.only)
    else:
        report(json.loads(CACHE.read_text()))


if __name__ == "__main__":
    main()
