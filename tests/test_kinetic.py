"""Known limits of the Enskog kinetic theory of simple shear (jamrheo.analysis.kinetic); no DEM here."""

from __future__ import annotations

import numpy as np
import pytest

from jamrheo.analysis import kinetic as kt

PHIS = np.array([0.01, 0.1, 0.2, 0.3, 0.4, 0.45, 0.5])


def test_chi_forms():
    assert kt.chi_carnahan_starling(0.0) == pytest.approx(1.0)
    # CS at phi = 0.3: (1 - 0.15)/0.7^3
    assert kt.chi_carnahan_starling(0.3) == pytest.approx(0.85 / 0.343)
    below = np.array([0.1, 0.3, 0.48])
    np.testing.assert_allclose(kt.chi_torquato(below), kt.chi_carnahan_starling(below))
    # continuous at freezing, diverging at random close packing
    assert kt.chi_torquato(0.49 + 1e-12) == pytest.approx(float(kt.chi_carnahan_starling(0.49)), rel=1e-9)
    assert kt.chi_torquato(0.6399) > 100 * kt.chi_torquato(0.5)


def test_sonine_c():
    assert kt.sonine_c(1.0) == 0.0
    assert kt.sonine_c(1 / np.sqrt(2)) == pytest.approx(0.0, abs=1e-15)  # c changes sign at e^2 = 1/2
    # van Noije & Ernst's a_2 = 16 (1-e)(1-2e^2)/(81 - 17 e + 30 e^2 (1-e)) and c = 2 a_2
    e = 0.7
    a2 = 16 * (1 - e) * (1 - 2 * e**2) / (81 - 17 * e + 30 * e**2 * (1 - e))
    assert kt.sonine_c(e) == pytest.approx(2 * a2)
    assert abs(kt.sonine_c(0.7)) < 0.003


def test_elastic_limit_is_chapman_cowling_enskog():
    k = kt.gd99_coefficients(PHIS, 1.0)
    np.testing.assert_allclose(k["zeta_star"], 0.0)
    np.testing.assert_allclose(k["eta_star"], kt.elastic_enskog_viscosity(PHIS), rtol=1e-12)
    chi = kt.chi_carnahan_starling(PHIS)
    # kinetic, collisional and bulk parts separately (Chapman & Cowling, first Sonine approximation)
    np.testing.assert_allclose(k["eta_k_star"], (1 + 1.6 * PHIS * chi) / chi)
    np.testing.assert_allclose(k["kappa_star"], 256 / (5 * np.pi) * PHIS**2 * chi)
    np.testing.assert_allclose(k["p_star"], 1 + 4 * PHIS * chi)  # the Carnahan-Starling / Enskog EOS
    # dimensional bulk viscosity: kappa = (4/9) n^2 sigma^4 chi sqrt(pi m T) (sigma = rho_s = 1, T = 1)
    m, n = np.pi / 6, 6 * PHIS / np.pi
    eta0 = 5 / 16 * np.sqrt(m / np.pi)
    np.testing.assert_allclose(k["kappa_star"] * eta0, 4 / 9 * n**2 * chi * np.sqrt(np.pi * m))
    # e -> 1: the steady shear rate a* -> 0 and NS and Grad-type agree
    ns, gr = kt.ns_shear(0.3, 0.999), kt.grad_shear(0.3, 0.999)
    assert float(gr["a_star"]) < 0.05
    assert float(gr["p_bagnold"]) == pytest.approx(float(ns["p_bagnold"]), rel=2e-3)
    assert float(gr["tau_over_p"]) == pytest.approx(float(ns["tau_over_p"]), rel=2e-3)


def test_dilute_limit():
    e = np.array([0.5, 0.7, 0.9, 1.0])
    k = kt.gd99_coefficients(1e-9, e)
    c = kt.sonine_c(e)
    # Brey, Dufty, Kim & Santos (1998), dilute: eta* = 1/(nu* - zeta*/2), nu* = (1 - (1-e)^2/4)(1 - c/64)
    nu = (1 - 0.25 * (1 - e) ** 2) * (1 - c / 64)
    zeta = 5 / 12 * (1 - e**2) * (1 + 3 * c / 32)
    np.testing.assert_allclose(k["eta_star"], 1 / (nu - zeta / 2), rtol=1e-6)
    np.testing.assert_allclose(k["p_star"], 1.0, atol=1e-8)
    assert k["eta_star"][-1] == pytest.approx(1.0, rel=1e-8)  # eta -> eta_0 (elastic, dilute)
    # the dense Grad-type closure tends to the closed-form dilute Grad solution
    for ei in (0.5, 0.7, 0.9):
        d = kt.dilute_grad_shear(ei)
        g = kt.grad_shear(1e-7, ei)
        assert float(g["p_bagnold"]) * 1e-7 == pytest.approx(d["phi_p_bagnold"], rel=1e-5)
        assert float(g["tau_over_p"]) == pytest.approx(d["tau_over_p"], rel=1e-5)


def test_issue_value_dilute_grad_0p0214_over_phi():
    d = kt.dilute_grad_shear(0.7)
    assert d["phi_p_bagnold"] == pytest.approx(0.0214, abs=5e-5)
    # without the Sonine correction it is the same to 3 digits
    assert kt.dilute_grad_shear(0.7, sonine=False)["phi_p_bagnold"] == pytest.approx(0.0214, abs=5e-5)
    # Navier-Stokes, which keeps the -zeta*/2 of the Chapman-Enskog reference, is 43 % higher
    ns = kt.ns_shear(1e-8, 0.7)
    assert float(ns["p_bagnold"]) * 1e-8 == pytest.approx(0.0307, abs=1e-4)


def _heating_and_cooling(phi, e, sol, chi="cs"):
    """Viscous heating tau gammadot and cooling (3/2) n T zeta from a solution, dimensionally (gammadot = 1)."""
    k = kt.gd99_coefficients(phi, e, chi=chi)
    m, n = np.pi / 6, 6 * phi / np.pi
    p = sol["p_bagnold"]
    tau = sol["tau_over_p"] * p
    temp = p / (n * k["p_star"])
    nu0 = 16 / 5 * n * np.sqrt(np.pi * temp / m)
    return tau, 1.5 * n * temp * k["zeta_star"] * nu0


@pytest.mark.parametrize("e", [0.5, 0.7, 0.9])
def test_dissipation_balance(e):
    for chi in ("cs", "torquato"):
        for sol in (kt.ns_shear(PHIS, e, chi=chi), kt.grad_shear(PHIS, e, chi=chi)):
            heat, cool = _heating_and_cooling(PHIS, e, sol, chi)
            np.testing.assert_allclose(heat, cool, rtol=1e-9)
    # the NS stress is Newtonian: tau = eta gammadot with eta = eta_0 eta*
    ns = kt.ns_shear(PHIS, e)
    temp = ns["p_bagnold"] / (6 * PHIS / np.pi * ns["p_star"])
    eta0 = 5 / 16 * np.sqrt(np.pi / 6 * temp / np.pi)
    np.testing.assert_allclose(ns["tau_over_p"] * ns["p_bagnold"], eta0 * ns["eta_star"], rtol=1e-9)
    np.testing.assert_allclose(ns["t_bagnold"], temp / (np.pi / 6))


def test_bagnold_numbers_shape():
    gr = kt.grad_shear(PHIS, 0.7)
    ns = kt.ns_shear(PHIS, 0.7)
    # p / gammadot^2 has its minimum at moderate phi (dilute 1/phi rise, dense chi rise)
    assert np.argmin(gr["p_bagnold"]) in (2, 3)
    # Grad's steady state is less sheared per collision than NS implies: lower p and tau/p
    assert np.all(gr["p_bagnold"] < ns["p_bagnold"])
    assert np.all(gr["tau_over_p"] < ns["tau_over_p"])
    assert np.all((gr["tau_over_p"] > 0.3) & (gr["tau_over_p"] < 0.6))
    # more dissipation -> colder -> lower p / gammadot^2
    assert float(kt.grad_shear(0.3, 0.5)["p_bagnold"]) < float(kt.grad_shear(0.3, 0.9)["p_bagnold"])
    with pytest.raises(ValueError):
        kt.gd99_coefficients(0.3, 0.7, chi="nope")


def test_grad_closure_choice_brackets():
    # the one free choice of the dense closure does not matter in the dilute limit and brackets the default
    d = kt.dilute_grad_shear(0.7)
    for w in (0.0, 0.5):
        assert float(kt.grad_shear(1e-7, 0.7, yy_share=w)["p_bagnold"]) * 1e-7 == pytest.approx(d["phi_p_bagnold"])
    lo, mid, hi = (kt.grad_shear(PHIS, 0.7, yy_share=w)["p_bagnold"] for w in (0.0, 1 / 3, 0.5))
    assert np.all(lo <= mid) and np.all(mid <= hi)
    assert np.all(hi / lo < 1.12)
    with pytest.raises(ValueError):
        kt.grad_shear(0.3, 0.7, yy_share=0.9)
