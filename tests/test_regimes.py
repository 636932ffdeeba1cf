"""Local slopes and regime classes on (phi, rate) grids."""

from __future__ import annotations

import numpy as np
import pytest

from jamrheo.analysis import model
from jamrheo.analysis.model import ModelParams
from jamrheo.analysis.regimes import UNDETERMINED, classify_slope, local_slopes, log_derivative, thresholds
from jamrheo.analysis.table import StateTable
from jamrheo.testing import synthetic_table


def test_log_derivative_exact_for_quadratics_on_uneven_grid() -> None:
    x = np.array([0.0, 0.3, 1.1, 1.5, 2.6])
    y = 2.0 + 0.7 * x - 0.4 * x**2
    d, _ = log_derivative(x, y)
    # Centred three-point differences are exact for quadratics at interior nodes.
    np.testing.assert_allclose(d[1:-1], 0.7 - 0.8 * x[1:-1], rtol=1e-12)
    # Ends are the two-point chord slopes.
    assert d[0] == pytest.approx((y[1] - y[0]) / 0.3)
    assert d[-1] == pytest.approx((y[-1] - y[-2]) / 1.1)


@pytest.mark.parametrize(("m", "regime"), [(0.0, "quasi-static"), (0.5, "intermediate"), (2.0, "inertial")])
def test_power_laws_give_their_exponent(m: float, regime: str) -> None:
    rates = np.array([1e-6, 3e-6, 2e-5, 1e-4, 1e-3])
    t = StateTable(phi=np.full(5, 0.6), rate=rates, mu=np.full(5, 0.5), p=0.1 * rates**m, tau=np.ones(5))
    res = local_slopes(t)
    np.testing.assert_allclose(res.slope, m, atol=1e-12)
    assert set(res.regime) == {regime}


def test_thresholds_are_the_blend_midpoints() -> None:
    assert thresholds(0.5) == (0.25, 1.25)
    assert thresholds(0.75) == (0.375, 1.375)
    np.testing.assert_array_equal(
        classify_slope([0.249, 0.25, 1.249, 1.25, np.nan]),
        ["quasi-static", "intermediate", "intermediate", "inertial", UNDETERMINED],
    )


@pytest.mark.parametrize("contact", ["hooke", "hertz"])
def test_classes_agree_with_dominant_contribution_on_model_data(contact: model.Contact) -> None:
    P = ModelParams.paper(0.3, contact)
    rates = np.logspace(-7, 0, 29)
    t = synthetic_table(P, rates=rates, noise=0.0, with_errors=False, with_fluctuations=False)
    res = local_slopes(t, m_star=P.m_star)
    truth = model.regime(t.phi, t.rate, params=P)
    exact = np.asarray(model.local_slope(t.phi, t.rate, params=P))
    lo, hi = thresholds(P.m_star)
    # Away from the class boundaries the finite-difference class must equal the model's.
    clear = np.minimum(np.abs(exact - lo), np.abs(exact - hi)) > 0.1
    assert clear.sum() > 0.7 * len(t)
    np.testing.assert_array_equal(res.regime[clear], truth[clear])
    assert np.mean(res.regime == truth) > 0.95
    # All three regimes occur on this grid.
    assert set(res.counts()) == {"quasi-static", "intermediate", "inertial"}


def test_slope_errors_propagate_from_p_err() -> None:
    rates = np.array([1e-5, 1e-4, 1e-3])
    s = np.array([0.1, 0.05, 0.2])
    p = 0.01 * np.ones(3)
    t = StateTable(phi=np.full(3, 0.6), rate=rates, mu=np.full(3, 0.5), p=p, tau=p, p_err=s * p)
    res = local_slopes(t)
    h = np.log(10.0)
    assert res.slope_err[0] == pytest.approx(np.hypot(0.1, 0.05) / h)
    assert res.slope_err[1] == pytest.approx(np.hypot(0.1, 0.2) / (2 * h))  # equal spacing: centred
    assert res.slope_err[2] == pytest.approx(np.hypot(0.05, 0.2) / h)


def test_single_rate_isochore_is_undetermined() -> None:
    t = StateTable(phi=[0.6, 0.58, 0.58], rate=[1e-3, 1e-4, 1e-3], mu=[0.5] * 3, p=[1.0, 1e-6, 1e-4], tau=[1.0] * 3)
    res = local_slopes(t)
    assert res.regime[0] == UNDETERMINED and np.isnan(res.slope[0])
    assert res.slope[1] == pytest.approx(2.0)
