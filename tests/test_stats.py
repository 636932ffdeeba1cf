"""Tests of jamrheo.stats on synthetic series with known answers.

AR(1) series x_t = phi x_{t-1} + sqrt(1 - phi^2) e_t have unit variance and
rho(t) = phi^t, so tau_int = (1 + phi) / (2 (1 - phi)) and the standard error
of the mean is sqrt(var / n * (1 + phi) / (1 - phi)).  All random streams are
seeded, so the statistical assertions are deterministic; the tolerances are
~3 binomial / sampling standard deviations so a correct estimator passes for
essentially any seed while a wrong one (the naive iid error) fails.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from jamrheo.stats import (
    assess,
    autocorr_standard_error,
    block_standard_error,
    blocking_analysis,
    detect_transient,
    integrated_autocorr_time,
    ratio_estimate,
    relative_error,
)


def ar1(rng: np.random.Generator, phi: float, n: int, m: int = 1) -> np.ndarray:
    """m stationary AR(1) series of length n, zero mean and unit variance."""
    e = rng.standard_normal((m, n))
    e[:, 1:] *= math.sqrt(1.0 - phi * phi)
    return lfilter([1.0], [1.0, -phi], e, axis=-1)


def analytic_se(phi: float, n: int) -> float:
    return math.sqrt((1.0 + phi) / (1.0 - phi) / n)


def binomial_band(p: float, m: int, k: float = 3.0) -> tuple[float, float]:
    s = k * math.sqrt(p * (1.0 - p) / m)
    return p - s, p + s


# --------------------------------------------------------------------------
# accuracy on long series


@pytest.mark.parametrize("phi, n, seed", [(0.9, 2**18, 11), (0.99, 2**20, 12)])
def test_estimators_match_analytic_se_on_long_ar1(phi, n, seed):
    x = 3.0 + 2.0 * ar1(np.random.default_rng(seed), phi, n)[0]
    se_true = 2.0 * analytic_se(phi, n)
    mean, se_blk, tau_blk = block_standard_error(x)
    tau_true = (1.0 + phi) / (2.0 * (1.0 - phi))
    assert abs(mean - 3.0) < 4 * se_true
    assert se_blk == pytest.approx(se_true, rel=0.2)
    assert tau_blk == pytest.approx(tau_true, rel=0.4)
    assert autocorr_standard_error(x) == pytest.approx(se_true, rel=0.2)
    assert integrated_autocorr_time(x) == pytest.approx(tau_true, rel=0.2)


def test_blocking_on_iid_data_picks_first_level():
    x = np.random.default_rng(5).standard_normal(4096)
    r = blocking_analysis(x)
    assert r.level <= 1 and r.reliable
    assert r.se == pytest.approx(1.0 / 64.0, rel=0.1)
    assert integrated_autocorr_time(x) == pytest.approx(0.5, abs=0.1)


# --------------------------------------------------------------------------
# coverage: the error bars mean what they claim


def _coverage(means: np.ndarray, se: np.ndarray, k: float) -> float:
    return float(np.mean(np.abs(means) < k * se))


def test_interval_coverage_ar1():
    m, n, phi = 400, 8192, 0.9
    x = ar1(np.random.default_rng(2024), phi, n, m)
    means = x.mean(axis=1)  # true mean is 0
    se_blk = np.array([block_standard_error(xi).se for xi in x])
    se_ac = np.array([autocorr_standard_error(xi) for xi in x])
    se_naive = x.std(axis=1) / math.sqrt(n)
    for se in (se_blk, se_ac):
        lo, hi = binomial_band(0.6827, m)
        assert lo < _coverage(means, se, 1.0) < hi
        lo, hi = binomial_band(0.95, m)
        assert lo < _coverage(means, se, 1.96) < hi
    # Contrast: the iid error ignores the correlation and must fail badly.
    assert _coverage(means, se_naive, 1.0) < 0.4
    assert _coverage(means, se_naive, 1.96) < 0.6


# --------------------------------------------------------------------------
# transient detection


def test_detect_transient_finds_exponential_relaxation():
    n, big_t, amp = 20000, 300.0, 10.0  # offset 10 sigma decaying over 300 samples
    t = np.arange(n)
    # Known length: where the offset has decayed to the noise level.
    length = big_t * math.log(amp)
    x = ar1(np.random.default_rng(7), 0.9, n, 20) + amp * np.exp(-t / big_t)
    for xi in x:
        cut = detect_transient(xi)
        assert 0.5 * length <= cut <= 2.0 * length
        # What is left is unbiased at the level of its own error bar.
        mean, se, _ = block_standard_error(xi[cut:])
        assert abs(mean) < 4 * se


def test_detect_transient_on_stationary_series_cuts_little():
    x = ar1(np.random.default_rng(8), 0.9, 10000, 20)
    cuts = np.array([detect_transient(xi) for xi in x])
    assert np.median(cuts) < 0.01 * 10000
    assert cuts.max() < 0.1 * 10000


def test_detect_transient_short_and_constant():
    assert detect_transient([1.0, 2.0, 3.0]) == 0
    assert detect_transient(np.ones(1000)) == 0
    with pytest.raises(ValueError):
        detect_transient([1.0], batch=0)


# --------------------------------------------------------------------------
# ratio eta = <tau>/<p>


def _stress_pair(rng, m, n):
    """p and tau fluctuating together, as in a sheared packing."""
    a = ar1(rng, 0.9, n, m)
    b = ar1(rng, 0.95, n, m)
    p = 1.0 + 0.3 * a
    tau = 0.4 * p + 0.03 * b
    return p, tau


def test_ratio_error_matches_monte_carlo():
    m, n = 400, 4096
    p, tau = _stress_pair(np.random.default_rng(9), m, n)
    est = [ratio_estimate(ti, pi) for ti, pi in zip(tau, p, strict=True)]
    r = np.array([e.mean for e in est])
    se = np.array([e.se for e in est])
    assert r.mean() == pytest.approx(0.4, abs=3 * r.std() / math.sqrt(m))
    # Mean estimated error vs the actual scatter over realisations
    # (sampling error of a 400-sample std is ~3.5 %).
    assert np.sqrt(np.mean(se**2)) == pytest.approx(r.std(ddof=1), rel=0.15)
    lo, hi = binomial_band(0.95, m)
    assert lo < _coverage(r - 0.4, se, 1.96) < hi
    # Contrast: propagating the p and tau errors as if independent ignores
    # their strong correlation and overestimates the error several-fold.
    se_indep = np.array(
        [
            ei.mean * math.hypot(block_standard_error(ti).se / ti.mean(), block_standard_error(pi).se / pi.mean())
            for ei, ti, pi in zip(est[:50], tau[:50], p[:50], strict=True)
        ]
    )
    assert np.median(se_indep / se[:50]) > 3.0


def test_ratio_validation():
    with pytest.raises(ValueError):
        ratio_estimate([1.0, 2.0], [1.0])
    with pytest.raises(ValueError):
        ratio_estimate([1.0, 2.0], [1.0, -1.0])
    one = ratio_estimate([2.0], [4.0])
    assert one.mean == 0.5 and one.se == math.inf


# --------------------------------------------------------------------------
# edge cases


def test_constant_series_has_zero_error():
    x = np.full(500, 2.5)
    assert tuple(block_standard_error(x)) == (2.5, 0.0, 0.5)
    assert autocorr_standard_error(x) == 0.0
    assert integrated_autocorr_time(x) == 0.5
    s = assess({"p": x, "tau": 0.5 * x}, min_samples=10)
    assert s["p"].se == 0.0 and s["p"].rel_err == 0.0
    assert s.eta is not None and s.eta.mean == pytest.approx(0.5) and s.eta.se == 0.0
    assert s.converged


@pytest.mark.parametrize("bad", [[], np.array([1.0, np.nan, 2.0]), [1.0, np.inf]])
def test_invalid_input_raises(bad):
    with pytest.raises(ValueError):
        block_standard_error(bad)
    with pytest.raises(ValueError):
        integrated_autocorr_time(bad)
    with pytest.raises(ValueError):
        assess({"p": bad, "tau": bad})


def test_assess_argument_errors():
    x = np.ones(10)
    with pytest.raises(ValueError):
        assess({})
    with pytest.raises(ValueError):
        assess({"p": x, "tau": np.ones(11)})
    with pytest.raises(ValueError):
        assess({"p": x})  # tau requested but absent
    with pytest.raises(ValueError):
        assess({"p": np.ones((2, 5)), "tau": np.ones((2, 5))})


def test_relative_error_conventions():
    assert relative_error(-2.0, 0.1) == pytest.approx(0.05)
    assert relative_error(0.0, 0.1) == math.inf
    assert relative_error(0.0, 0.0) == 0.0


@pytest.mark.parametrize("n", [1, 2, 3, 7, 30])
def test_short_series_never_raise_and_are_not_converged(n):
    rng = np.random.default_rng(n)
    s = assess({"p": 1.0 + 0.1 * rng.standard_normal(n), "tau": 0.3 + rng.standard_normal(n)})
    assert not s.converged and s.reasons
    assert s["p"].n == n - s.start
    if n == 1:
        assert s["p"].se == math.inf and s["p"].rel_err == math.inf


def test_assess_long_good_run_converges_and_reports():
    rng = np.random.default_rng(21)
    n = 20000
    p, tau = _stress_pair(rng, 1, n)
    t = np.arange(n)
    p = p[0] + 2.0 * np.exp(-t / 200.0)  # start-up overshoot
    tau = tau[0] + 0.8 * np.exp(-t / 200.0)
    z = 5.0 + 0.2 * ar1(rng, 0.9, n)[0]
    s = assess({"p": p, "tau": tau, "Z": z}, rel_err_target=0.02, keys=("p", "tau", "eta"))
    assert s.converged, s.reasons
    assert s.start == max(s["p"].transient, s["tau"].transient) > 200
    for k in ("p", "tau", "Z"):
        o = s[k]
        assert o.start == s.start and o.n == n - s.start
        assert o.rel_err <= 0.02 and o.converged
        assert o.se == pytest.approx(o.se_autocorr, rel=0.35)
        assert o.n_eff == pytest.approx(o.n / (2 * o.tau_int))
    assert s["p"].mean == pytest.approx(1.0, abs=4 * s["p"].se)
    assert s.eta is not None and s.eta.mean == pytest.approx(0.4, abs=4 * s.eta.se)


def test_assess_reports_unmet_target_and_negative_mean():
    rng = np.random.default_rng(22)
    n = 5000
    p = 1.0 + 0.5 * ar1(rng, 0.99, n)[0]  # tau_int ~ 100: too noisy for 2 %
    tau = -0.3 + 0.01 * ar1(rng, 0.5, n)[0]  # negative sign convention
    s = assess({"p": p, "tau": tau}, rel_err_target=0.02)
    assert not s.converged
    assert any(r.startswith("p:") for r in s.reasons)
    assert not s["p"].converged and s["tau"].converged
    assert s["tau"].mean < 0 and s["tau"].rel_err == pytest.approx(s["tau"].se / 0.3, rel=0.05)
    assert s.eta is not None and s.eta.mean < 0


def test_assess_zero_mean_observable_cannot_converge():
    rng = np.random.default_rng(23)
    x = rng.standard_normal(4000)
    x -= x.mean()
    s = assess({"p": 1.0 + 0.01 * rng.standard_normal(4000), "tau": x}, ratio=None)
    assert s["tau"].rel_err > 1.0 and not s.converged and s.eta is None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=300))
def test_never_raises_on_finite_input(values):
    x = np.asarray(values)
    mean, se, tau = block_standard_error(x)
    assert mean == pytest.approx(float(np.mean(x)), rel=1e-9, abs=1e-6)
    assert se >= 0 and tau >= 0
    assert integrated_autocorr_time(x) >= 0
    assert 0 <= detect_transient(x) <= len(x)
    s = assess({"p": x, "tau": x[::-1].copy()}, ratio=None)
    assert isinstance(s.converged, bool)
