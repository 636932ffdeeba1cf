"""The blended model against hand-worked values and its own structural properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jamrheo.analysis import model
from jamrheo.analysis.model import ModelDomainError, ModelParams
from jamrheo.testing import model_params, state_points


# ---- hand-worked values -------------------------------------------------------------
def test_pressure_above_phic_by_hand() -> None:
    # mu = 0.5: phi_c = 0.587, alpha_QS = 0.20, alpha_Int = 0.099 (Tables I, II).
    # phi = 0.6: dphi = 0.013, 0.013^(1/3) = 0.23513 (0.23513^3 = 0.013000), so
    # 0.013^(2/3) = 0.055286 and p_QS = 0.20 * 0.055286 = 0.011057.
    # rate = 1e-3: p_Int = 0.099 * sqrt(1e-3) = 0.099 * 0.0316228 = 0.0031307.
    # Additive blend (w = +1): p = 0.011057 + 0.0031307 = 0.014188.
    assert model.pressure(0.6, 1e-3, 0.5) == pytest.approx(0.014188, rel=2e-4)


def test_stress_ratio_and_tau_by_hand() -> None:
    # Continuing: I = 1e-3 / sqrt(0.014188) = 1e-3 / 0.119113 = 0.0083954.
    # eta_hard = 0.382 + 0.37 / ((0.32 / 0.0083954)^1.5 + 1); 0.32/0.0083954 = 38.116,
    # 38.116^1.5 = 38.116 * 6.1739 = 235.32, so 0.37 / 236.32 = 0.0015657 -> 0.3835657.
    # eta_soft = 0.2 / (0.1 / 1e-3 + 1) = 0.2 / 101 = 0.0019802.
    # eta = 0.3835657 - 0.0019802 = 0.3815855, tau = eta p = 0.3815855 * 0.014188 = 0.0054140.
    pt = model.evaluate(0.6, 1e-3, 0.5)
    assert pt.inertial_number == pytest.approx(0.0083954, rel=2e-4)
    assert pt.eta == pytest.approx(0.3815855, rel=1e-5)
    assert pt.tau == pytest.approx(0.0054140, rel=2e-4)
    assert pt.regime == model.QUASI_STATIC  # p_QS = 0.011 > p_Int = 0.0031


def test_pressure_below_phic_by_hand() -> None:
    # phi = 0.55, rate = 1e-4, mu = 0.5: dphi = 0.037, dphi^2 = 0.001369.
    # p_Inert = 0.021 * 1e-8 / 0.001369 = 1.53397e-7; p_Int = 0.099 * 1e-2 = 9.9e-4.
    # Harmonic blend: p = 1.53397e-7 / (1 + 1.53397e-7 / 9.9e-4) = 1.53397e-7 / 1.000155 = 1.53373e-7.
    assert model.pressure(0.55, 1e-4, 0.5) == pytest.approx(1.53373e-7, rel=1e-5)
    assert model.regime(0.55, 1e-4, 0.5) == model.INERTIAL


def test_mu_interpolation_by_hand() -> None:
    # Halfway between mu = 0.3 and 0.5: phi_c = (0.596 + 0.587)/2, eta_s = (0.357 + 0.382)/2,
    # alpha_QS = (0.14 + 0.20)/2.
    P = ModelParams.paper(0.4)
    assert P.phi_c == pytest.approx(0.5915)
    assert P.eta_s == pytest.approx(0.3695)
    assert P.alpha_qs == pytest.approx(0.17)
    # Extrapolating the last segment (0.5 -> 1.0, slope -0.012 per unit mu) to mu = 1.2: 0.581 - 0.0024.
    assert ModelParams.paper(1.2, extrapolate=True).phi_c == pytest.approx(0.5786)
    assert ModelParams.paper(0.0).phi_c == 0.636


# ---- domain errors --------------------------------------------------------------------
@pytest.mark.parametrize(
    ("call", "parameter"),
    [
        (lambda: ModelParams.paper(1.2), "mu"),
        (lambda: ModelParams.paper(-0.1, extrapolate=True), "mu"),
        (lambda: ModelParams.paper(0.5, contact="jkr"), "contact"),  # type: ignore[arg-type]
        (lambda: model.pressure(1.2, 1e-3, 0.5), "phi"),
        (lambda: model.pressure(0.9, 1e-3, 0.5), "phi"),  # beyond the densest packing
        (lambda: model.evaluate(0.9, 1e-3, 0.5), "phi"),
        (lambda: model.evaluate(0.6, -1e-3, 0.5), "rate"),
        (lambda: model.evaluate(0.6, 1e-3, 1.5), "mu"),
        (lambda: model.pressure(0.6, -1e-3, 0.5), "rate"),
        (lambda: model.pressure(0.6, 0.0, 0.5), "rate"),
        (lambda: model.pressure(float("nan"), 1e-3, 0.5), "phi"),
        (lambda: model.pressure(0.6, 1e-3), "mu"),
        (lambda: ModelParams.paper(0.5).replace(w_inert=1.0), "w_inert"),
        (lambda: ModelParams.paper(0.5).replace(alpha_qs=0.0), "alpha_qs"),
        (lambda: model.phi_from_pressure(-1.0, 1e-3, 0.5), "p"),
        (lambda: model.phi_from_pressure(50.0, 1e-3, 0.5), "p"),
        (lambda: model.stress_tensor(np.zeros((3, 3)), 0.6, 0.5), "D"),
        (lambda: model.stress_tensor(np.triu(np.ones((3, 3))), 0.6, 0.5), "D"),
        (lambda: model.stress_tensor(np.eye(2), 0.6, 0.5), "D"),
    ],
)
def test_domain_errors_name_the_parameter(call, parameter) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ModelDomainError) as info:
        call()
    assert info.value.parameter == parameter
    assert isinstance(info.value, ValueError)
    assert str(info.value).startswith(parameter)


# ---- structure of the pressure model ----------------------------------------------------
def test_continuous_at_phic_and_equal_to_p_int() -> None:
    P = ModelParams.paper(0.3)
    for rate in (1e-6, 1e-3, 1e-1):
        p_int = P.alpha_int * rate**P.m_star
        assert model.pressure(P.phi_c, rate, params=P) == pytest.approx(p_int, rel=1e-12)
        for eps in (1e-12, -1e-12):  # p_QS ~ eps^(2/3) vanishes slowly
            assert model.pressure(P.phi_c + eps, rate, params=P) == pytest.approx(p_int, rel=1e-4)


def test_low_and_high_rate_asymptotes() -> None:
    P = ModelParams.paper(0.5)
    # Above phi_c, rate -> 0: p -> alpha_QS dphi^(2/3), rate independent.
    assert model.pressure(0.6, 1e-12, params=P) == pytest.approx(0.2 * 0.013 ** (2 / 3), rel=1e-3)
    # Below, rate -> 0: Bagnold p = alpha_Inert rate^2 / dphi^2.
    assert model.pressure(0.55, 1e-9, params=P) == pytest.approx(0.021 * 1e-18 / 0.037**2, rel=1e-4)
    # Local slopes in the three limits.
    assert model.local_slope(0.6, 1e-12, params=P) == pytest.approx(0.0, abs=1e-3)
    assert model.local_slope(0.55, 1e-12, params=P) == pytest.approx(2.0, abs=1e-3)
    assert model.local_slope(P.phi_c, 1e-12, params=P) == pytest.approx(0.5)
    assert model.local_slope(0.55, 1e3, params=P) == pytest.approx(0.5, abs=1e-2)


@pytest.mark.parametrize("contact", ["hooke", "hertz"])
def test_collapse_eq5_holds_exactly_for_the_model(contact: model.Contact) -> None:
    """p/|dphi|^a is one function of rate/|dphi|^b on each side (a = b m* makes Int phi-free)."""
    P = ModelParams.paper(0.5, contact)
    assert P.collapse_consistent
    gstar = np.logspace(-3, 4, 15)
    for sign in (+1, -1):
        curves = []
        for d in (0.003, 0.01, 0.05):
            phi = P.phi_c + sign * d
            rate = gstar * d**P.b
            curves.append(np.asarray(model.pressure(phi, rate, params=P)) / d**P.a)
        np.testing.assert_allclose(curves[0], curves[1], rtol=1e-12)
        np.testing.assert_allclose(curves[0], curves[2], rtol=1e-12)


def test_hertzian_contributions_scale_as_derived() -> None:
    # Hertz: a = 1, m* = 3/4, b = 4/3 -> p_QS ~ dphi, p_Int ~ rate^(3/4), p_Inert ~ rate^2 / dphi^(5/3).
    P = ModelParams.paper(0.5, "hertz")
    assert P.inert_exponent == pytest.approx(5.0 / 3.0)
    q1, i1, n1 = model.contributions(P.phi_c - 0.01, 1e-4, params=P)
    q2, i2, n2 = model.contributions(P.phi_c - 0.02, 1e-2, params=P)
    assert q2 / q1 == pytest.approx(2.0)
    assert i2 / i1 == pytest.approx(100.0**0.75)
    assert n2 / n1 == pytest.approx(100.0**2 * 2.0 ** (-5.0 / 3.0))


@settings(max_examples=60, deadline=None)
@given(state_points(), st.floats(1.001, 1.2))
def test_pressure_increases_with_phi_and_rate(pt, factor) -> None:  # type: ignore[no-untyped-def]
    phi, rate, mu = pt
    p = model.pressure(phi, rate, mu)
    assert model.pressure(min(phi * factor, 0.7399), rate, mu) > p
    assert model.pressure(phi, rate * factor, mu) > p


@settings(max_examples=60, deadline=None)
@given(state_points(phi_range=(0.5, 0.7)))
def test_phi_from_pressure_inverts_pressure(pt) -> None:  # type: ignore[no-untyped-def]
    phi, rate, mu = pt
    P = ModelParams.paper(mu)
    p = model.pressure(phi, rate, params=P)
    if abs(phi - P.phi_c) < 1e-6:
        return
    assert model.phi_from_pressure(p, rate, params=P) == pytest.approx(phi, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(model_params(), st.floats(-0.05, 0.05), st.floats(-7, 0))
def test_local_slope_matches_finite_difference_and_regime(P, dphi, lg) -> None:  # type: ignore[no-untyped-def]
    phi, rate = P.phi_c + dphi, 10.0**lg
    m = model.local_slope(phi, rate, params=P)
    h = 1e-5
    fd = (
        np.log(model.pressure(phi, rate * np.exp(h), params=P))
        - np.log(model.pressure(phi, rate * np.exp(-h), params=P))
    ) / (2 * h)
    assert m == pytest.approx(fd, abs=1e-6)
    # The dominant-contribution regime equals classifying the slope at the midpoints m*/2, (m*+2)/2
    # (away from a tie, where rounding could go either way).
    lo, hi = P.m_star / 2, (P.m_star + 2) / 2
    if min(abs(m - lo), abs(m - hi)) > 1e-9 and dphi != 0.0:
        expected = model.QUASI_STATIC if m < lo else model.INERTIAL if m >= hi else model.INTERMEDIATE
        assert model.regime(phi, rate, params=P) == expected


def test_regime_boundary_rates_are_where_contributions_tie() -> None:
    P = ModelParams.paper(0.5)
    for phi in (0.55, 0.6):
        g = model.regime_boundary_rates(phi, params=P)
        q, i, n = model.contributions(phi, g, params=P)
        assert (q if phi > P.phi_c else n) == pytest.approx(i, rel=1e-10)


# ---- stress ratio ------------------------------------------------------------------------
def test_stress_ratio_limits() -> None:
    P = ModelParams.paper(0.5)
    assert model.eta_hard(0.0, params=P) == P.eta_s
    assert model.eta_hard(P.I0, params=P) == pytest.approx(P.eta_s + P.alpha_1 / 2)
    assert model.eta_hard(1e12, params=P) == pytest.approx(P.eta_s + P.alpha_1, rel=1e-9)
    assert model.eta_soft(P.gamma_0, params=P) == pytest.approx(P.alpha_2 / 2)
    assert model.eta_soft(0.0, params=P) == 0.0
    assert model.stress_ratio(P.I0, P.gamma_0, params=P) == pytest.approx(P.eta_s + (P.alpha_1 - P.alpha_2) / 2)


# ---- tensor form, Eqs. 14-15 ---------------------------------------------------------------
def _simple_shear(rate: float) -> np.ndarray:
    D = np.zeros((3, 3))
    D[0, 2] = D[2, 0] = rate / 2
    return D


def test_stress_tensor_reduces_to_simple_shear() -> None:
    phi, mu, rate = 0.6, 0.5, 1e-3
    D = _simple_shear(rate)
    assert model.shear_rate_from_D(D) == pytest.approx(rate)
    pt = model.evaluate(phi, rate, mu)
    sig = model.stress_tensor(D, phi, mu)
    # Compression-positive (Eq. 15): trace/3 = p and sigma_xz = -eta p = -tau.
    assert np.trace(sig) / 3 == pytest.approx(pt.p)
    assert sig[0, 2] == pytest.approx(-pt.eta * pt.p)
    assert sig[2, 0] == pytest.approx(-pt.tau)
    np.testing.assert_allclose(np.diag(sig), pt.p)
    assert sig[0, 1] == sig[1, 2] == 0.0
    # Tension-positive: sigma_xz = +tau, trace = -3 p.
    sig_t = model.stress_tensor(D, phi, mu, compression_positive=False)
    assert sig_t[0, 2] == pytest.approx(+pt.tau)
    assert np.trace(sig_t) == pytest.approx(-3 * pt.p)


def test_stress_tensor_is_objective_and_deviatoric_part_follows_S() -> None:
    phi, mu, rate = 0.57, 0.3, 1e-2
    D = _simple_shear(rate)
    th = 0.7
    R = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    np.testing.assert_allclose(
        model.stress_tensor(R @ D @ R.T, phi, mu), R @ model.stress_tensor(D, phi, mu) @ R.T, rtol=1e-12, atol=1e-18
    )
    # Planar extension D = diag(e, -e, 0): |D| = e, gamma_hat = 2e, S_hat = diag(1, -1, 0).
    e = 3e-3
    sig = model.stress_tensor(np.diag([e, -e, 0.0]), phi, mu)
    p = model.pressure(phi, 2 * e, mu)
    eta = model.stress_ratio(model.inertial_number(2 * e, p), 2 * e, mu)
    np.testing.assert_allclose(np.diag(sig), [p * (1 - eta), p * (1 + eta), p], rtol=1e-12)
    # An isotropic part of D changes the rate (Eq. 14) but not the deviatoric direction.
    sig2 = model.stress_tensor(np.diag([e, -e, 0.0]) + 1e-3 * np.eye(3), phi, mu)
    dev = sig2 - np.trace(sig2) / 3 * np.eye(3)
    assert dev[2, 2] == pytest.approx(0.0, abs=1e-15)
    assert dev[0, 0] == pytest.approx(-dev[1, 1])
