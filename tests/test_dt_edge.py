"""The measured time-step edge (docs/stability.md, "Time step: the measured edge"; bench/dt_stability.py).

The refusal lets a Hookean run use 0.3 of the closed-form binary-contact limit; a dense frictional packing
was measured to fail from 0.42 of it (e = 0.1).  These tests hold both sides: the largest accepted dt keeps
the map's worst packing bounded, the former limit (0.5 of it) did not, and a run past the edge ends with a
``SimulationError`` naming the step and the cause, with no NaN in anything it returns.  Going past the
refusal uses ``jamrheo._core._with_dt_refusal_lifted`` (bench and test use only).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import jamrheo
from jamrheo import _core

#: The map's worst scene: Hooke, mu = 0.5, phi = 0.64, gamma_hat = 1e-3 (N = 250 here, 500 in the map).
SCENE: dict[str, Any] = {"n": 250, "phi": 0.64, "mu": 0.5, "shear_rate": 1e-3, "seed": 1, "threads": 1}
HORIZON_TC = 200.0


def binary_limit(e: float) -> float:
    """stable_dt_over_tc for equal Hookean spheres: 2 (sqrt(pi^2 + 2 l^2) - l) / (pi^2 + l^2), l = -ln e."""
    lam = -math.log(e)
    return 2 * (math.sqrt(math.pi**2 + 2 * lam**2) - lam) / (math.pi**2 + lam**2)


def largest_accepted(e: float) -> float:
    """Just below the engine's refusal threshold at ``e`` for SCENE (checked on both sides)."""
    f = min(0.2, 0.3 * binary_limit(e))
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        _core.validate_config(**SCENE, restitution=e, dt_over_tc=f * (1 + 1e-6))
    assert err.value.parameter == "dt_over_tc" and "stability" in err.value.reason
    f *= 1 - 1e-9
    _core.validate_config(**SCENE, restitution=e, dt_over_tc=f)
    return f


@pytest.fixture(scope="module")
def dense_state() -> dict[str, Any]:
    """SCENE sheared for half a strain at t_c/50 from the engine's random packing (jammed: p ~ 0.03)."""
    sim = jamrheo.Simulation(**SCENE, restitution=0.7, sample_interval=1000)
    sim.run(sim.steps_for_strain(0.5))
    names = ("box", "positions", "velocities", "spins", "diameters", "offset", "forces", "torques", "histories")
    return {k: getattr(sim, k) for k in names}


def continue_at(state: dict[str, Any], e: float, f: float, *, lift: bool = False) -> jamrheo.Simulation:
    cfg = {**SCENE, "restitution": e, "dt_over_tc": f, "sample_interval": max(1, round(1 / f))}
    make = lambda: jamrheo.Simulation.from_state(**state, **cfg)  # noqa: E731
    return _core._with_dt_refusal_lifted(make) if lift else make()


def mean_p_and_peak_ke(sim: jamrheo.Simulation, f: float) -> tuple[float, float]:
    sim.run(math.ceil(HORIZON_TC / f))
    s = sim.samples
    assert all(np.all(np.isfinite(s[k])) for k in ("p", "tau", "ke_fluct", "max_overlap"))
    return float(np.mean(s["p"])), float(np.max(s["ke_fluct"]))


@pytest.mark.parametrize("e", [0.1, 0.3])
def test_the_largest_accepted_dt_holds_the_worst_dense_packing(dense_state: dict[str, Any], e: float) -> None:
    p_ref, ke_ref = mean_p_and_peak_ke(continue_at(dense_state, e, 0.02), 0.02)
    f = largest_accepted(e)
    p, ke = mean_p_and_peak_ke(continue_at(dense_state, e, f), f)  # no lift: the engine accepts it
    assert abs(p / p_ref - 1) < 0.05, (f, p / p_ref)
    assert ke < 3 * ke_ref, (f, ke / ke_ref)


@pytest.mark.parametrize("e", [0.1, 0.3])
def test_the_former_limit_was_past_the_edge(dense_state: dict[str, Any], e: float) -> None:
    """0.5 of the binary limit (the old refusal, a guess) heats the packing until p halves."""
    p_ref, _ = mean_p_and_peak_ke(continue_at(dense_state, e, 0.02), 0.02)
    f = 0.5 * binary_limit(e)
    with pytest.raises(jamrheo.InvalidParameterError):
        continue_at(dense_state, e, f)
    p, _ = mean_p_and_peak_ke(continue_at(dense_state, e, f, lift=True), f)
    assert p / p_ref < 0.75, (f, p / p_ref)


@pytest.mark.parametrize(
    ("f", "cause"),
    [(1.0, "exceeds max_overlap"), (1e3, "exceeds max_overlap"), (1e200, "non-finite position or velocity")],
)
def test_past_the_edge_a_run_stops_naming_the_step_and_the_cause(
    dense_state: dict[str, Any], f: float, cause: str
) -> None:
    sim = continue_at(dense_state, 0.7, f, lift=True)
    with pytest.raises(jamrheo.SimulationError) as err:
        sim.run(10_000)
    assert cause in err.value.cause and err.value.step < 10_000
    assert err.value.step == sim.step + 1  # the step being taken, for a drift and an overlap alike
    assert f"step {err.value.step}" in str(err.value) and cause in str(err.value)
    for k, v in sim.samples.items():
        assert np.all(np.isfinite(v)), k


def test_a_shear_run_past_the_edge_raises_and_returns_nothing_non_finite() -> None:
    """``shear()`` itself: the SimulationError names step and cause; whatever rides on it is finite."""
    with pytest.raises(jamrheo.SimulationError) as err:
        _core._with_dt_refusal_lifted(
            lambda: jamrheo.shear(n=250, phi=0.64, mu=0.5, rate=1e-3, e=0.7, dt_over_tc=0.8, seed=1, max_strain=1)
        )
    assert err.value.step > 0 and "max_overlap" in err.value.cause
    assert f"step {err.value.step}" in str(err.value)
    partial = getattr(err.value, "partial", None)  # what was measured, if the run had been heating
    if partial is not None:
        assert not partial.converged and math.isfinite(partial.p) and math.isfinite(partial.tau)
    # The refusal is back: the same call without the lift is refused before anything runs.
    with pytest.raises(jamrheo.InvalidParameterError) as refused:
        jamrheo.shear(n=250, phi=0.64, mu=0.5, rate=1e-3, e=0.7, dt_over_tc=0.8, seed=1, max_strain=1)
    assert refused.value.parameter == "dt_over_tc"
