"""The free-collapse pressure law: its limits in closed form, and a refit that recovers it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from jamrheo.analysis.pressure_forms import COLLAPSE, COLLAPSE_V1, COLLAPSE_V2, KINKS
from jamrheo.analysis.refit import GlobalModel, RefitError, fit_global
from jamrheo.analysis.table import StateTable, save_csv
from jamrheo.cli import main

NOISE = 0.01

#: mu = 0.5-like constants: m* = a/b = 0.538; the kinks span the data's scaling variable.
COLLAPSE_TRUTH = {
    "phi_c": 0.587,
    "a": 0.7,
    "b": 1.3,
    "ln_alpha_int": float(np.log(0.11)),
    "c_lo": 1.5,
    "c_up": 5.0,
    "xc_lo": -1.0,
    "ln_h_lo": float(np.log(1.5)),
    "xc_up": -1.0,
    "ln_h_up": float(np.log(1.5)),
    **{f"beta_lo_{k}": v for k, v in enumerate((-0.3, -0.4, -0.3, -0.2))},
    **{f"beta_up_{k}": v for k, v in enumerate((0.1, 0.15, 0.1, 0.1))},
    "ln_g_s": float(np.log(0.2)),  # version 2 softness factor: -16 % at g = 0.1
    "lambda_s": 0.8,
    "c_s": 5.0,  # version 3: g_s moves with phi, 0.2 at phi_c, 0.10 at phi = 0.45
}
SOFT = ("ln_g_s", "lambda_s", "c_s")
STRESS = {
    "eta_s": 0.38,
    "ln_alpha_1": float(np.log(0.37)),
    "ln_I0": float(np.log(0.32)),
    "beta_1": 1.5,
    "alpha_2": 0.2,
    "ln_gamma_0": float(np.log(0.1)),
    "beta_2": 1.0,
}


def _model(pressure: dict[str, float], version: int = 3) -> GlobalModel:
    def part(c: dict[str, float]) -> dict:
        return {"degree": 0, "mu_f": 0.2, "coefficients": {k: [v] for k, v in c.items()}}

    dropped = {1: SOFT, 2: ("c_s",), 3: ()}[version]  # the constants each older version lacks
    pressure = {k: v for k, v in pressure.items() if k not in dropped}
    return GlobalModel.from_dict(
        {
            "schema": {"name": "jamrheo.refit-model", "version": 1},
            "form": {"name": "refit-collapse", "version": version},
            "contact": "hooke",
            "mu_range": [0.5, 0.5],
            "pressure": part(pressure),
            "stress_ratio": part(STRESS),
        }
    )


def _synthetic(truth: GlobalModel, seed: int) -> StateTable:
    """70 state points of ``truth`` at mu = 0.5 around phi_c, 1 % noise on p and eta, errors saying so."""
    rng = np.random.default_rng(seed)
    rows: dict[str, list[float]] = {k: [] for k in ("phi", "rate", "mu", "p", "tau", "p_err", "eta_err")}
    for d in (-0.15, -0.1, -0.06, -0.03, -0.015, -0.006, 0.006, 0.015, 0.03, 0.05):
        for rate in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1):
            pt = truth.evaluate(0.587 + d, 0.5, rate)
            p = pt.p * np.exp(NOISE * rng.standard_normal())
            eta = pt.eta * (1.0 + NOISE * rng.standard_normal())
            for k, v in zip(rows, (0.587 + d, rate, 0.5, p, eta * p, NOISE * p, NOISE * eta), strict=True):
                rows[k].append(v)
    return StateTable(**{k: np.array(v) for k, v in rows.items()})


def _slope(gm: GlobalModel, phi: float, rate: float) -> float:
    h = 1e-4
    lp = [np.log(gm.pressure_at(phi, 0.5, rate * np.exp(s))) for s in (-h, h)]
    return float((lp[1] - lp[0]) / (2 * h))


def test_the_asymptotic_slopes_are_bagnold_quasi_static_and_critical() -> None:
    gm = _model(COLLAPSE_TRUTH)
    m_star = 0.7 / 1.3
    assert _slope(gm, 0.45, 1e-7) == pytest.approx(2.0, abs=1e-3)  # far below phi_c, slow: p ~ g**2
    assert _slope(gm, 0.65, 1e-9) == pytest.approx(0.0, abs=1e-3)  # above, slow: p ~ |d|**a
    assert _slope(gm, 0.587 + 1e-9, 1e-4) == pytest.approx(m_star, abs=1e-3)  # at phi_c: p ~ g**m*
    assert _slope(gm, 0.587 - 1e-9, 1e-4) == pytest.approx(m_star, abs=1e-3)  # (g << g_s)
    # far above g_s the softness factor takes 2 lambda_s off every slope
    assert _slope(gm, 0.45, 1e3) - _slope(_model(COLLAPSE_TRUTH, 1), 0.45, 1e3) == pytest.approx(-1.6, abs=1e-3)
    for phi, rate in ((0.5, 1e-3), (0.58, 1e-2), (0.6, 1e-4), (0.62, 3e-2)):  # the stated local slope
        assert gm.local_slope_at(phi, 0.5, rate) == pytest.approx(_slope(gm, phi, rate), abs=1e-5)


def test_pressure_is_continuous_at_phi_c_and_the_prefactors_are_its_limits() -> None:
    gm = _model(COLLAPSE_TRUTH)
    c = gm.constants(0.5)
    below, above = gm.pressure_at(0.587 - 1e-10, 0.5, 1e-3), gm.pressure_at(0.587 + 1e-10, 0.5, 1e-3)
    assert below == pytest.approx(above, rel=1e-6)
    soft = (1.0 + (1e-3 / c["g_s"]) ** 2) ** c["lambda_s"]
    assert below == pytest.approx(c["alpha_int"] * 1e-3 ** c["m_star"] / soft, rel=1e-6)
    # the derived prefactors are the far asymptotes: alpha_qs |d|**a and alpha_inert g**2 |d|**(a - 2b)
    d = 0.06
    qs = gm.pressure_at(0.587 + d, 0.5, 1e-12) * np.exp(-5.0 * d)  # c_up d removed
    assert qs == pytest.approx(c["alpha_qs"] * d**0.7, rel=1e-4)
    g = 1e-9
    inert = gm.pressure_at(0.587 - d, 0.5, g) * np.exp(1.5 * d)
    assert inert == pytest.approx(c["alpha_inert"] * g**2 * d ** (0.7 - 2.6), rel=1e-4)
    # the constrained last kink closes the slope budget
    assert sum(c[f"beta_lo_{k}"] for k in range(KINKS)) == pytest.approx(c["m_star"] - 2.0)
    assert sum(c[f"beta_up_{k}"] for k in range(KINKS)) == pytest.approx(c["m_star"])


def test_the_softness_factor_is_the_only_change_from_version_1() -> None:
    v1, v2 = _model(COLLAPSE_TRUTH, 1), _model(COLLAPSE_TRUTH, 2)
    assert v1.form is COLLAPSE_V1 and v2.form is COLLAPSE_V2
    phi = np.array([0.45, 0.55, 0.586, 0.588, 0.62, 0.65])
    for rate in (1e-4, 1e-2, 0.1, 1.0):
        ratio = v2.pressure_at(phi, 0.5, rate) / v1.pressure_at(phi, 0.5, rate)
        np.testing.assert_allclose(ratio, (1.0 + (rate / 0.2) ** 2) ** -0.8, rtol=1e-12)
    assert v1.constants(0.5).keys() <= v2.constants(0.5).keys()


def test_version_3_moves_the_softness_scale_with_phi_and_is_version_2_at_c_s_0() -> None:
    v1, v2, v3 = _model(COLLAPSE_TRUTH, 1), _model(COLLAPSE_TRUTH, 2), _model(COLLAPSE_TRUTH)
    assert v3.form is COLLAPSE
    phi = np.array([0.45, 0.55, 0.586, 0.588, 0.62, 0.65])
    for rate in (1e-4, 1e-2, 0.1, 1.0):
        g_s = 0.2 * np.exp(5.0 * (phi - 0.587))
        ratio = v3.pressure_at(phi, 0.5, rate) / v1.pressure_at(phi, 0.5, rate)
        np.testing.assert_allclose(ratio, (1.0 + (rate / g_s) ** 2) ** -0.8, rtol=1e-12)
    flat = _model({**COLLAPSE_TRUTH, "c_s": 0.0})
    for phi, rate in ((0.45, 0.1), (0.58, 1e-3), (0.62, 3e-2)):
        assert flat.evaluate(phi, 0.5, rate) == v2.evaluate(phi, 0.5, rate)
    # p stays continuous at phi_c, and the stated local slope is the derivative there too
    assert v3.pressure_at(0.587 - 1e-10, 0.5, 0.05) == pytest.approx(v3.pressure_at(0.587 + 1e-10, 0.5, 0.05), rel=1e-6)
    for phi, rate in ((0.45, 0.1), (0.57, 3e-2), (0.62, 0.3)):
        assert v3.local_slope_at(phi, 0.5, rate) == pytest.approx(_slope(v3, phi, rate), abs=1e-5)


def test_regimes_follow_the_asymptotes() -> None:
    gm = _model(COLLAPSE_TRUTH)
    assert gm.regime_at(0.45, 0.5, 1e-5) == "inertial"
    assert gm.regime_at(0.64, 0.5, 1e-6) == "quasi-static"
    assert gm.regime_at(0.5871, 0.5, 1e-2) == "intermediate"


@pytest.fixture(scope="module")
def collapse_fit() -> tuple[GlobalModel, StateTable, GlobalModel]:
    truth = _model(COLLAPSE_TRUTH)
    t = _synthetic(truth, seed=3)
    return truth, t, fit_global(t, contact="hooke", form="refit-collapse")


def test_collapse_refit_recovers_the_critical_constants(collapse_fit) -> None:
    truth, t, fitted = collapse_fit
    assert fitted.form is COLLAPSE
    want, got = truth.constants(0.5), fitted.constants(0.5)
    for k, tol in {"phi_c": 0.002, "a": 0.08, "b": 0.1, "m_star": 0.03}.items():
        assert abs(got[k] - want[k]) < tol, (k, got[k], want[k])
    # alpha_int is measured at the high rates where the softness factor acts too, so the two trade
    # off (here 1.9 stated errors): 8 %.
    for k, tol in {"alpha_int": 0.08, "alpha_qs": 0.15, "alpha_inert": 0.25}.items():
        assert abs(got[k] / want[k] - 1.0) < tol, (k, got[k], want[k])

    # The data reach g = 0.1 = g_s / 2: what they determine is the factor there, not g_s,
    # lambda_s and c_s apart; it is checked at phi_c and far below.
    def factor(c: dict[str, float], d: float) -> float:
        return (1.0 + (0.1 / (c["g_s"] * np.exp(c["c_s"] * d))) ** 2) ** -c["lambda_s"]

    for d in (0.0, -0.137):
        assert factor(got, d) == pytest.approx(factor(want, d), abs=0.03), d
    # The fit reaches at least the truth's chi2 (not a local minimum), and the floor stays below
    # the noise (chi2_red of this draw at the truth is 83/52).
    chi2 = [float(np.sum((np.log(m.pressure_at(t.phi, t.mu, t.rate) / t.p) / NOISE) ** 2)) for m in (fitted, truth)]
    assert chi2[0] <= chi2[1], chi2
    assert fitted.info["fit"]["pressure"]["floor"] < NOISE


def test_collapse_model_file_round_trips_and_the_cli_evaluates_it(collapse_fit, tmp_path: Path, capsys) -> None:
    _truth, _t, fitted = collapse_fit
    path = tmp_path / "c.json"
    fitted.to_json(path)
    back = GlobalModel.from_json(path)
    assert back.form is COLLAPSE
    for phi, rate in ((0.5, 1e-3), (0.59, 1e-4), (0.62, 1e-2)):
        assert back.evaluate(phi, 0.5, rate) == fitted.evaluate(phi, 0.5, rate)
    argv = ["model", "--params", str(path), "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--json"]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["p"] == pytest.approx(fitted.evaluate(0.6, 0.5, 1e-3).p, rel=1e-12)
    d = json.loads(path.read_text())
    d["pressure"]["coefficients"].pop("beta_lo_0")
    (tmp_path / "short.json").write_text(json.dumps(d))
    with pytest.raises(RefitError, match="pressure.beta_lo_0"):
        GlobalModel.from_json(tmp_path / "short.json")


def test_the_form_is_named_and_checked(tmp_path: Path, capsys) -> None:
    t = _synthetic(_model(COLLAPSE_TRUTH), seed=4)
    with pytest.raises(RefitError, match="form"):
        fit_global(t, form="refit-spline")
    csv = save_csv(t, tmp_path / "t.csv")
    assert main(["fit", str(csv), "--form", "collapse"]) == 2  # --form without --out
    assert capsys.readouterr().err.startswith("jamrheo fit: form:")


def test_a_prefactor_the_data_never_approach_is_named_an_extrapolation() -> None:
    from jamrheo.analysis.refit import _asymptote_notes

    truth = _model(COLLAPSE_TRUTH)
    full = _synthetic(truth, seed=5)
    assert _asymptote_notes(truth.pressure, full, full.mus()) == []
    near = full.select((np.abs(full.phi - 0.587) < 0.02) & (full.rate >= 1e-2))  # no Bagnold, no plateau
    notes = _asymptote_notes(truth.pressure, near, near.mus())
    assert [n.split(": ")[-1] for n in notes] == ["alpha_inert is an extrapolation", "alpha_qs is an extrapolation"]
