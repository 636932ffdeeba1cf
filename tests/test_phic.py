"""phi_c three ways on synthetic data with known phi_c."""

from __future__ import annotations

import numpy as np
import pytest

from jamrheo.analysis import phic
from jamrheo.analysis.model import ModelParams
from jamrheo.testing import DEFAULT_OFFSETS, synthetic_table

PAPER = ModelParams.paper(0.5)
FINE = np.linspace(-0.02, 0.02, 17)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fluctuation_peak_finds_the_peak(seed: int) -> None:
    # The toy fluctuation law peaks at phi_c - shift.
    shift = 0.002
    t = synthetic_table(PAPER, phis=PAPER.phi_c + FINE, seed=seed, fluct_shift=shift)
    est = phic.fluctuation_peak(t)
    assert abs(est.value - (PAPER.phi_c - shift)) < 3 * est.err
    assert est.err < 0.003
    t0 = synthetic_table(PAPER, phis=PAPER.phi_c + FINE, seed=seed, fluct_shift=0.0)
    est0 = phic.fluctuation_peak(t0)
    assert abs(est0.value - PAPER.phi_c) < 3 * est0.err


def test_fluctuation_peak_refusals() -> None:
    no_std = synthetic_table(PAPER, with_fluctuations=False)
    with pytest.raises(phic.PhicError) as info:
        phic.fluctuation_peak(no_std)
    assert info.value.parameter == "p_std"
    edge = synthetic_table(PAPER, phis=PAPER.phi_c + np.array([0.01, 0.02, 0.04, 0.06]))
    with pytest.raises(phic.PhicError, match="edge"):
        phic.fluctuation_peak(edge)


@pytest.mark.parametrize("truth", [PAPER, ModelParams.paper(0.1), PAPER.replace(phi_c=0.63, alpha_qs=0.4)])
def test_separatrix_brackets_phic(truth: ModelParams) -> None:
    t = synthetic_table(truth, seed=4)
    est = phic.separatrix(t)
    assert abs(est.value - truth.phi_c) < 3 * est.err
    # The estimate lies between the isochores either side of phi_c.
    phis = np.unique(t.phi)
    assert phis[phis < truth.phi_c].max() < est.value < phis[phis > truth.phi_c].min()


def test_separatrix_exact_on_model_when_an_isochore_sits_at_phic() -> None:
    # For the model m = m* exactly at phi_c, so an isochore there is the crossing itself.
    t = synthetic_table(
        PAPER,
        phis=PAPER.phi_c + np.array([-0.01, -0.004, 0.0, 0.004, 0.01]),
        noise=0.0,
        with_errors=False,
        with_fluctuations=False,
    )
    est = phic.separatrix(t)
    assert est.value == pytest.approx(PAPER.phi_c, abs=1e-9)


def test_separatrix_refuses_one_sided_data() -> None:
    t = synthetic_table(PAPER, phis=PAPER.phi_c + DEFAULT_OFFSETS[DEFAULT_OFFSETS < 0])
    with pytest.raises(phic.PhicError, match="above m"):
        phic.separatrix(t)


def test_compare_reports_all_three_methods() -> None:
    t = synthetic_table(PAPER, seed=7)
    cmp = phic.compare(t)
    assert [e.method for e in cmp.estimates] == ["fluctuation_peak", "separatrix", "joint_fit"]
    joint = cmp.by_method("joint_fit")
    assert abs(joint.value - PAPER.phi_c) < 3 * joint.err
    sep = cmp.by_method("separatrix")
    assert abs(sep.value - PAPER.phi_c) < 3 * sep.err
    # All three agree to within their combined errors (the peak sits 0.002 below by construction).
    peak = cmp.by_method("fluctuation_peak")
    assert abs(peak.value - joint.value) < 3 * np.hypot(peak.err, joint.err) + 0.002
    d = cmp.to_dict()
    assert d["estimates"][2]["phi_c"] == joint.value


def test_compare_keeps_going_when_a_method_fails() -> None:
    t = synthetic_table(PAPER, seed=7, with_fluctuations=False)
    cmp = phic.compare(t)
    peak = cmp.by_method("fluctuation_peak")
    assert not peak.ok and "p_std" in peak.note
    assert cmp.by_method("joint_fit").ok


def test_compare_reports_the_method_spread() -> None:
    t = synthetic_table(PAPER, seed=7)
    cmp = phic.compare(t)
    v = [e.value for e in cmp.estimates]
    assert cmp.spread == pytest.approx(0.5 * (max(v) - min(v)))
    assert cmp.mean == pytest.approx(np.mean(v))
    d = cmp.to_dict()
    assert d["spread"] == cmp.spread and d["mean"] == cmp.mean
    # One method failing: the spread of the other two.
    one_off = phic.compare(synthetic_table(PAPER, seed=7, with_fluctuations=False))
    v2 = [e.value for e in one_off.estimates if e.ok]
    assert len(v2) == 2 and one_off.spread == pytest.approx(0.5 * abs(v2[0] - v2[1]))
