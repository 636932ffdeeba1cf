"""Fuzz campaign over every configuration keyword (strategies in :mod:`jamrheo.testing`).

Every example builds an engine (or a :func:`jamrheo.shear` run) from a random subset of the
schema's keywords with valid, edge and invalid values, and checks the engine's contract:

* no panic (``EnginePanicError``) and no other unexpected exception;
* every refusal names its parameter (``InvalidParameterError.parameter`` is a keyword;
  a ``TypeError`` quotes the keyword);
* no hang: each example is bounded (small N, short runs) and must finish within a wall limit;
* no NaN or inf in any state or measured value (Q6 excepted: NaN means "cannot judge");
* no zero-information result claimed converged.

The quick profile runs in the default suite; the long one (thousands of examples) is behind
the ``fuzz`` marker: ``python -m pytest -m fuzz tests/test_fuzz.py``.
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings

import jamrheo
from jamrheo import (
    EnginePanicError,
    InvalidParameterError,
    InvalidStateError,
    RunControl,
    ShearConfig,
    Simulation,
    SimulationError,
    _core,
    shear,
)
from jamrheo.testing import engine_configs, run_controls, shear_configs

ENGINE_NAMES = {f["name"] for f in _core.CONFIG_SCHEMA}
SHEAR_NAMES = {"rate", "e"} | ENGINE_NAMES - {"shear_rate", "restitution"}
CONTROL_NAMES = {"rel_err", "max_strain", "min_strain", "chunk_strain", "max_wall_s"}
#: Wall seconds one example may take before it counts as a hang.
HANG_S = 60.0
#: Steps run per engine example, and the particle-step budget of one shear() example.
STEPS = 60
SHEAR_BUDGET = 150_000


def _refusal(exc: BaseException, names: set[str]) -> None:
    """A refusal must be one of the engine's typed errors and name what it refuses."""
    if isinstance(exc, EnginePanicError):
        raise AssertionError(f"engine panic: {exc}") from exc
    if isinstance(exc, (InvalidParameterError, InvalidStateError)):
        assert exc.parameter in names | {"steps", "strain"}, (exc.parameter, str(exc))
        return
    if isinstance(exc, TypeError):
        assert any(f"`{n}`" in str(exc) or f"{n}:" in str(exc) for n in names), str(exc)
        return
    if isinstance(exc, SimulationError):  # a blow-up: a legitimate answer, with its step
        assert exc.step >= 0
        return
    raise AssertionError(f"unexpected {type(exc).__name__}: {exc}") from exc


def _finite_state(sim: Simulation) -> None:
    for k in ("positions", "velocities", "spins", "forces", "torques"):
        assert np.all(np.isfinite(getattr(sim, k))), k
    s = sim.samples
    for k in ("p", "tau", "z", "mean_overlap", "max_overlap", "ke_fluct"):
        assert np.all(np.isfinite(s[k])), k
    assert np.isfinite(sim.offset) and np.isfinite(sim.strain) and np.isfinite(sim.time)


def check_engine(kw: dict[str, Any]) -> str:
    """One engine example; returns its outcome ('refused', 'blew up' or 'ran')."""
    t0 = time.perf_counter()
    try:
        sim = Simulation(**kw)
    except Exception as exc:  # noqa: BLE001 - classified by _refusal
        _refusal(exc, ENGINE_NAMES)
        return "refused"
    try:
        sim.run(STEPS)
    except SimulationError as exc:
        _refusal(exc, ENGINE_NAMES)
        return "blew up"
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"run raised {type(exc).__name__}: {exc}") from exc
    finally:
        assert time.perf_counter() - t0 < HANG_S, "hang"
    _finite_state(sim)
    return "ran"


def check_shear(kw: dict[str, Any], ctl: dict[str, Any]) -> str:
    """One shear() example, its run bounded to SHEAR_BUDGET particle-steps."""
    t0 = time.perf_counter()
    try:
        cfg = ShearConfig(**kw)
        control = RunControl(**ctl)
    except Exception as exc:  # noqa: BLE001
        _refusal(exc, SHEAR_NAMES | CONTROL_NAMES)
        return "refused"
    if cfg.rate != 0 and math.isfinite(cfg.steps_per_strain()):
        cap = SHEAR_BUDGET / (cfg.n * cfg.steps_per_strain())
        if cap < 1e-9:  # not even a sliver of strain fits the budget (e.g. 2^-30 spheres: 1e18 steps a strain)
            return "beyond the budget"
        if cap < control.max_strain:
            control = RunControl(
                rel_err=control.rel_err,
                max_strain=max(cap, 1e-9),
                min_strain=min(control.min_strain, max(cap, 1e-9)),
                chunk_strain=min(control.chunk_strain, max(cap, 1e-9)),
            )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
            res = shear(cfg, control=control)
    except Exception as exc:  # noqa: BLE001
        _refusal(exc, SHEAR_NAMES | CONTROL_NAMES)
        return "refused" if not isinstance(exc, SimulationError) else "blew up"
    finally:
        assert time.perf_counter() - t0 < HANG_S, "hang"
    d = res.summary()
    for k, v in d.items():
        if isinstance(v, float) and k not in ("q6", "q6_local"):
            if k in ("eta", "eta_err", "inertial_number", "inertial_number_err", "sigma_p_over_p") and not (res.p > 0):
                continue  # undefined at p <= 0 (a result then never claims convergence)
            assert math.isfinite(v), (k, v)
    assert np.all(np.isfinite(res.stress)) and np.all(np.isfinite(res.stress_err))
    if res.converged:
        assert res.p > 0 and (res.p_err > 0 or res.tau_err > 0), "zero-information result claimed converged"
    return "measured"


QUICK = settings(
    max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow], database=None
)
LONG = settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None)


@QUICK
@given(engine_configs())
def test_fuzz_engine_quick(kw: dict[str, Any]) -> None:
    event(check_engine(kw))


@settings(QUICK, max_examples=12)
@given(shear_configs(), run_controls())
def test_fuzz_shear_quick(kw: dict[str, Any], ctl: dict[str, Any]) -> None:
    event(check_shear(kw, ctl))


@pytest.mark.fuzz
@LONG
@given(engine_configs())
def test_fuzz_engine_long(kw: dict[str, Any]) -> None:
    event(check_engine(kw))


@pytest.mark.fuzz
@settings(LONG, max_examples=400)
@given(shear_configs(), run_controls())
def test_fuzz_shear_long(kw: dict[str, Any], ctl: dict[str, Any]) -> None:
    event(check_shear(kw, ctl))


@pytest.mark.parametrize(
    "kw",
    [
        {"n": 300, "phi": 1e-5, "rate": 0.01},  # a gas: no contacts, no collisions
        {"n": 200, "phi": 0.55, "rate": 1e-25},  # uncountable
        {"n": 200, "phi": 0.55, "rate": 0.01, "e": 0.001, "dt_over_tc": 0.2},  # beyond stability
        {"n": 10**9},  # does not fit
        {"n": 200, "phi": 1e-300},  # absurdly dilute box
        {"n": 60, "diameter": 5e-324},  # found by the campaign: radius 0, a panic in the block split
        {"n": 60, "contact": "hertz", "hertz_ref_overlap": 5e-324},  # no finite collision time
    ],
)
def test_fuzz_regressions(kw: dict[str, Any]) -> None:
    """The defects the campaign was built for or found, as fixed examples."""
    check_engine({("shear_rate" if k == "rate" else "restitution" if k == "e" else k): v for k, v in kw.items()})
    check_shear(kw, {"max_strain": 0.3, "min_strain": 0.1, "chunk_strain": 0.1})


def test_fuzz_regression_tiny_spheres_prepare_without_gigabytes() -> None:
    # Found by the campaign: an absolute skin in the preparation asked for gigabytes for a box of
    # 2^-30 spheres. Sheared at the default rate such a box needs 1e18 steps a unit of strain:
    # shear() refuses the default 20 strains as uncountable, and the harness has no budget for
    # even 1e-9 strain (1e9 steps), so only the refusal and the engine are checked.
    check_engine({"n": 277, "diameter": 2.0**-30})
    with pytest.raises(jamrheo.InvalidParameterError):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
            shear(ShearConfig(n=277, diameter=2.0**-30))
