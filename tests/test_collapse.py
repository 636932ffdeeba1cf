"""Pressure and stress-ratio collapses."""

from __future__ import annotations

import numpy as np
import pytest

from jamrheo.analysis import model
from jamrheo.analysis.collapse import (
    CollapseError,
    collapse_quality,
    eta_collapse_rms,
    eta_star,
    eta_star_model,
    fit_collapse,
    scaled,
)
from jamrheo.analysis.model import ModelParams
from jamrheo.analysis.table import StateTable
from jamrheo.testing import synthetic_table

RATES = np.logspace(-6, 0, 10)


@pytest.mark.parametrize(("contact", "seed"), [("hooke", 1), ("hertz", 3)])
def test_collapse_finds_the_exponents(contact: model.Contact, seed: int) -> None:
    P = ModelParams.paper(0.5, contact)
    t = synthetic_table(P, seed=seed, rates=RATES)
    r = fit_collapse(t, P.phi_c)
    assert abs(r.a - P.a) < 3 * r.a_err and abs(r.b - P.b) < 3 * r.b_err
    assert abs(r.a - P.a) < 0.03 and abs(r.b - P.b) < 0.03
    assert 0 < r.a_err < 0.05 and 0 < r.b_err < 0.05
    assert r.m_star == pytest.approx(P.m_star, abs=0.03)
    # With correct errors the weighted quality is of order one.
    assert 0.4 < r.quality < 2.0


def test_collapse_finds_non_paper_exponents_from_one_branch() -> None:
    # a = 0.9, b = 1.5 (m* = 0.6): a made-up contact law, above phi_c only.
    P = ModelParams.paper(0.5).replace(a=0.9, b=1.5, m_star=0.6)
    t = synthetic_table(P, seed=2, rates=RATES, noise=0.0, with_errors=False)
    r = fit_collapse(t, P.phi_c, branch="above")
    assert r.a == pytest.approx(0.9, abs=0.02) and r.b == pytest.approx(1.5, abs=0.05)


def test_quality_is_worse_away_from_the_true_exponents() -> None:
    P = ModelParams.paper(0.5)
    t = synthetic_table(P, seed=0, rates=RATES)
    s0 = collapse_quality(t, P.phi_c, P.a, P.b)
    for da, db in ((0.1, 0), (-0.1, 0), (0, 0.1), (0, -0.1)):
        assert collapse_quality(t, P.phi_c, P.a + da, P.b + db) > 2 * s0
    # Separately per branch as well.
    for br in ("above", "below"):
        assert collapse_quality(t, P.phi_c, P.a + 0.1, P.b, branch=br) > collapse_quality(
            t, P.phi_c, P.a, P.b, branch=br
        )


def test_scaled_variables_and_rows_at_phic_dropped() -> None:
    t = StateTable(phi=[0.6, 0.587, 0.58], rate=[1e-3, 1e-3, 1e-3], mu=[0.5] * 3, p=[1e-2, 3e-3, 1e-5], tau=[1.0] * 3)
    sc = scaled(t, 0.587, 2 / 3, 4 / 3)
    assert sc.rows.tolist() == [0, 2]
    assert sc.p_star[0] == pytest.approx(1e-2 / 0.013 ** (2 / 3))
    assert sc.gamma_star[1] == pytest.approx(1e-3 / 0.007 ** (4 / 3))
    assert sc.above.tolist() == [True, False]


def test_collapse_needs_two_isochores() -> None:
    t = synthetic_table(ModelParams.paper(0.5), phis=[0.6], rates=RATES)
    with pytest.raises(CollapseError):
        fit_collapse(t, 0.587)


def test_eta_star_collapses_model_data_onto_eta_hard() -> None:
    P = ModelParams.paper(0.3)
    t = synthetic_table(P, noise=0.0, with_errors=False)
    I, es = eta_star(t, P)
    np.testing.assert_allclose(es, P.alpha_1 / ((P.I0 / I) ** P.beta_1 + 1), rtol=1e-10, atol=1e-14)
    assert eta_collapse_rms(t, P) < 1e-12
    # eta itself does not collapse on I: the softness term spreads it (Fig. 7).
    spread = np.std(t.eta - np.asarray(model.eta_hard(I, params=P)))
    assert spread > 0.01


def test_eta_star_and_tensor_reduce_to_simple_shear() -> None:
    """sigma(D) for simple shear gives p and tau = -sigma_xz whose eta* lies on eta_hard(I) - eta_s."""
    P = ModelParams.paper(0.5)
    rows = []
    for phi in (0.55, 0.58, 0.6):
        for rate in (1e-5, 1e-2, 0.3):
            D = np.zeros((3, 3))
            D[0, 2] = D[2, 0] = rate / 2
            sig = model.stress_tensor(D, phi, params=P)
            p, tau = np.trace(sig) / 3, -sig[0, 2]  # compression-positive convention
            assert p == pytest.approx(model.pressure(phi, rate, params=P))
            assert tau == pytest.approx(model.shear_stress(phi, rate, params=P)) and tau > 0
            rows.append({"phi": phi, "rate": rate, "mu": 0.5, "p": p, "tau": tau})
    from jamrheo.analysis.table import from_records

    t = from_records(rows)
    I, es = eta_star(t, P)
    np.testing.assert_allclose(es, eta_star_model(I, P), rtol=1e-10)


def test_collapse_exponents_reported_with_the_paper_values_and_phic_sensitivity() -> None:
    from jamrheo.analysis.collapse import collapse_exponents

    P = ModelParams.paper(0.5)
    t = synthetic_table(P, seed=1, rates=RATES)
    r = collapse_exponents(t, P.phi_c, 0.001)
    assert abs(r.a - P.a) < 3 * r.a_err and abs(r.b - P.b) < 3 * r.b_err
    assert r.a_paper == pytest.approx(2 / 3) and r.b_paper == pytest.approx(4 / 3)
    # Moving phi_c by its error moves the exponents: reported separately.
    assert r.a_phic_err > 0 and r.b_phic_err > 0
    d = r.to_dict()
    for k in ("phi_c", "phi_c_err", "a", "a_err", "a_phic_err", "b", "b_err", "b_phic_err", "a_paper", "b_paper"):
        assert isinstance(d[k], float), k
    assert d["method"].startswith("collapse quality")
    # Without a phi_c error there is no phi_c contribution.
    assert collapse_exponents(t, P.phi_c).a_phic_err == 0.0
    hz = collapse_exponents(
        synthetic_table(ModelParams.paper(0.5, "hertz"), seed=3, rates=RATES), P.phi_c, contact="hertz"
    )
    assert hz.a_paper == 1.0
