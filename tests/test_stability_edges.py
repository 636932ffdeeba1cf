"""Edges where the method fails, each a test (docs/stability.md, issue 12 section 3).

* e -> 1: a flow that keeps heating has no steady state; the run says so (steady=False, a
  "no steady state: p grows" reason, never converged) and a runaway stops before the overlap limit;
* the drift test does not flag stationary series, nor a steady dense run near phi_c;
* e -> 0 still converges;
* softness: a mean overlap beyond the paper's 0.07 d warns (OverlapWarning, too_soft), below it not;
* a run that cannot converge within its strain cap says so in its result.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import jamrheo
from jamrheo import NotSteadyWarning, OverlapWarning, ShearResult, shear, stats
from jamrheo.cli import main

SMALL = {"n": 250, "contact": "hooke", "seed": 1}


def _ar1(rng: np.random.Generator, rho: float, n: int) -> np.ndarray:
    e = rng.standard_normal(n + 500)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, e.size):
        x[i] = rho * x[i - 1] + np.sqrt(1 - rho * rho) * e[i]
    return x[500:]


# -- the drift test on synthetic series ---------------------------------------------------------


def test_drift_test_leaves_correlated_stationary_series_alone() -> None:
    rng = np.random.default_rng(12)
    flagged = 0
    zs = []
    for _ in range(60):
        d = stats.drift_test(1.0 + 0.2 * _ar1(rng, 0.95, 2000))  # tau_int ~ 20 samples
        flagged += d.significant
        zs.append(d.z)
    assert flagged == 0
    assert 0.7 < np.std(zs) < 1.3  # the slope error is the right size, not just large


def test_drift_test_finds_a_ramp_and_its_size() -> None:
    rng = np.random.default_rng(13)
    x = 1.0 + 0.1 * _ar1(rng, 0.9, 2000) + np.linspace(0.0, 0.5, 2000)
    d = stats.drift_test(x)
    assert d.significant and d.rising and d.z > 10
    assert d.change == pytest.approx(0.5 / x.mean(), rel=0.15)
    down = stats.drift_test(x[::-1].copy())
    assert down.significant and not down.rising and down.slope < 0
    # too small to matter at the precision asked for: not reported
    assert not stats.drift_test(x, rel_tol=1.0).significant


def test_drift_test_gives_no_verdict_without_data() -> None:
    assert not stats.drift_test(np.linspace(0, 1, 20)).significant  # too short
    d = stats.drift_test(np.full(500, 3.0))
    assert not d.significant and d.slope == 0.0


def test_assess_puts_the_drift_in_the_verdict() -> None:
    rng = np.random.default_rng(15)
    n = 4000
    p = 1.0 + 0.05 * _ar1(rng, 0.9, n) + np.linspace(0.0, 1.0, n)
    s = stats.assess({"p": p, "tau": 0.5 * p}, drift_keys=("p",))
    assert not s.converged and not s.steady and s.drifting == ("p",)
    assert s.reasons[0].startswith("no steady state: p grows by")
    assert s["p"].drift is not None and s["p"].drift.rising
    assert stats.assess({"p": p, "tau": 0.5 * p}).drifting == ()  # only when asked
    with pytest.raises(ValueError, match="drift"):
        stats.assess({"p": p, "tau": p}, drift_keys=("ke",))


# -- e -> 1 -------------------------------------------------------------------------------------


def test_a_heating_flow_reports_no_steady_state() -> None:
    with pytest.warns(NotSteadyWarning, match="no steady state: p grows"):
        r = shear(**SMALL, phi=0.3, mu=0.0, e=1.0, rate=1e-2, max_strain=8.0)
    assert not r.converged and r.steady is False
    assert r.reasons[0].startswith("no steady state: p grows")
    assert r.p_drift > 0.01 and r.p_drift_z > stats.DRIFT_Z and r.ke_drift > 0
    back = ShearResult.from_json(r.to_json())
    assert back.steady is False and back.p_drift == r.p_drift


def test_a_runaway_ends_unstable_and_says_why() -> None:
    # e = 1 without friction: nothing dissipates; the largest overlap reaches the
    # engine's max_overlap near strain 17 while the mean is ~0.055 d.  The error says
    # the flow was heating, and what was measured rides on it, not as a result.
    with pytest.raises(jamrheo.SimulationError, match="overlap") as caught:
        shear(**SMALL, phi=0.5, mu=0.0, e=1.0, rate=1e-2, max_strain=20.0)
    assert any("heating without bound" in n and "p grows" in n for n in caught.value.__notes__)
    partial = caught.value.partial
    assert partial.steady is False and not partial.converged and 10 < partial.strain < 20
    assert "ended by the engine's overlap limit while heating" in partial.reasons


def test_heating_past_the_softness_bound_stops_there() -> None:
    # a softer engine limit lets the mean overlap pass 0.07 d first: the run stops with a result
    # (the recent mean overlap passes the bound; the steady part's mean, too_soft's measure, may not yet)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OverlapWarning)
        with pytest.warns(NotSteadyWarning, match="no steady state: p grows"):
            r = shear(**SMALL, phi=0.5, mu=0.0, e=1.0, rate=3e-2, max_overlap=0.9, max_strain=40.0)
    assert r.strain < 20 and r.steady is False and not r.converged and r.mean_overlap > 0.04
    assert any(x.startswith("stopped early: p still grows and the mean overlap") for x in r.reasons)


def test_cli_json_carries_the_verdict(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "--n", "250", "--phi", "0.3", "--mu", "0", "--e", "1", "--rate", "1e-2", "--strain", "8"]
    assert main([*args, "--json", "--no-progress"]) == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert d["steady"] is False and d["converged"] is False and d["p_drift"] > 0 and d["too_soft"] is False
    assert "warning: no steady state: p grows" in cap.err


# -- ordinary runs are not flagged --------------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 2])
def test_a_steady_dense_run_is_not_flagged(seed: int) -> None:
    # near phi_c (mu = 0.5: phi_c ~ 0.587) the stress is intermittent
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)  # the 2 % target may need more than the cap
        r = shear(n=500, phi=0.58, mu=0.5, rate=1e-2, seed=seed, max_strain=6.0)
    assert r.steady is True and abs(r.p_drift_z) < stats.DRIFT_Z and abs(r.ke_drift_z) < stats.DRIFT_Z
    assert not any(x.startswith("no steady state") for x in r.reasons)


def test_nearly_elastic_runs_settle_with_friction() -> None:
    r = shear(**SMALL, phi=0.5, mu=0.5, e=0.99, rate=1e-2, rel_err=0.05, max_strain=12.0)
    assert r.converged and r.steady is True


def test_e_to_zero_converges() -> None:
    r = shear(**SMALL, phi=0.5, mu=0.0, e=0.1, rate=1e-2, rel_err=0.05, max_strain=12.0)
    assert r.converged and r.steady is True and r.p > 0 and r.config.e == 0.1


# -- softness -----------------------------------------------------------------------------------


def test_softness_warns_beyond_the_bound() -> None:
    # gamma_hat = 0.3 at phi = 0.6: mean overlap ~0.077 d (the boundary is near gamma_hat = 0.24);
    # the engine's overlap limit is raised so that the run survives the start at this rate
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)
        with pytest.warns(OverlapWarning, match="exceeds 0.07"):
            r = shear(**SMALL, phi=0.6, mu=0.5, rate=0.3, max_overlap=0.6, max_strain=2.0)
    assert r.too_soft and r.mean_overlap > jamrheo.run.MAX_MEAN_OVERLAP
    assert any("0.07" in w for w in r.warnings)


def test_softness_is_quiet_below_the_bound() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)  # an OverlapWarning would still fail the test
        r = shear(**SMALL, phi=0.6, mu=0.5, rate=0.1, max_strain=2.0)
    assert not r.too_soft and 0.02 < r.mean_overlap < 0.07


def test_records_from_before_the_fields_still_load() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)
        r = shear(**SMALL, phi=0.5, rate=1e-2, max_strain=1.0)
    d = r.to_dict()
    for k in ("steady", "p_drift", "p_drift_z", "ke_drift", "ke_drift_z", "too_soft"):
        del d[k]
    old = ShearResult.from_dict(d)
    assert old.steady is None and old.too_soft is False and np.isnan(old.p_drift)


# -- the strain cap -----------------------------------------------------------------------------


def test_a_run_capped_short_of_its_target_says_so() -> None:
    with pytest.warns(NotSteadyWarning, match="no steady state") as seen:
        r = shear(n=500, phi=0.58, mu=0.5, rate=1e-2, max_strain=2.0)
    assert "within strain 2" in str(seen[0].message)
    assert not r.converged and r.reasons and r.strain == pytest.approx(2.0, abs=1e-3)
    assert any("above target 0.02" in x or "effective samples" in x for x in r.reasons)
    assert r.summary()["converged"] is False and r.summary()["reasons"]
