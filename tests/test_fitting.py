"""Fits recover known constants within their reported errors, and refuse what data cannot determine."""

from __future__ import annotations

import numpy as np
import pytest

from jamrheo.analysis.fitting import FitError, fit, fit_pressure, fit_stress_ratio
from jamrheo.analysis.model import ModelParams
from jamrheo.testing import DEFAULT_OFFSETS, synthetic_table

KEYS = (
    "phi_c",
    "alpha_qs",
    "alpha_int",
    "alpha_inert",
    "eta_s",
    "I0",
    "alpha_1",
    "beta_1",
    "gamma_0",
    "alpha_2",
    "beta_2",
)
PAPER = ModelParams.paper(0.5)
OTHER = ModelParams(
    phi_c=0.62,
    alpha_qs=0.35,
    alpha_int=0.07,
    alpha_inert=0.04,
    eta_s=0.3,
    I0=0.2,
    alpha_1=0.5,
    beta_1=1.2,
    gamma_0=0.05,
    alpha_2=0.1,
    beta_2=1.3,
)


def _pulls(d: dict[str, float], truth: ModelParams, keys: tuple[str, ...] = KEYS) -> dict[str, float]:
    return {k: (d[k] - getattr(truth, k)) / d[k + "_err"] for k in keys}


@pytest.mark.parametrize(("truth", "seed"), [(PAPER, 11), (OTHER, 12)])
def test_full_fit_recovers_constants_within_3_sigma(truth: ModelParams, seed: int) -> None:
    res = fit(synthetic_table(truth, mu=0.5, seed=seed))
    d = res.to_dict()
    assert set(KEYS) <= set(d) and all(k + "_err" in d for k in KEYS) and "chi2_red" in d
    pulls = _pulls(d, truth)
    assert all(abs(v) < 3 for v in pulls.values()), pulls
    assert all(d[k + "_err"] > 0 for k in KEYS)
    # Errors are given and correct: the reduced chi2 is near one.
    assert 0.7 < d["chi2_red"] < 1.4
    # The fitted constants make a model that reproduces the truth.
    assert res.model_params().phi_c == d["phi_c"]


def test_pressure_errors_cover_the_truth_over_seeds() -> None:
    """Over independent noise draws the pulls look standard-normal (not over- or under-confident)."""
    pulls = []
    for seed in range(6):
        r = fit_pressure(synthetic_table(OTHER, seed=100 + seed, rates=np.logspace(-6, 0, 7)))
        pulls.append(
            [(r.values[k] - getattr(OTHER, k)) / r.errors[k] for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert")]
        )
    z = np.array(pulls)
    assert np.all(np.abs(z) < 3.5)
    assert 0.4 < np.sqrt(np.mean(z**2)) < 1.6


def test_without_errors_uncertainties_come_from_the_scatter() -> None:
    noise = 0.05
    r = fit_pressure(synthetic_table(PAPER, seed=5, noise=noise, with_errors=False))
    assert not r.errors_given
    # chi2_red is then the residual variance of ln p.
    assert r.chi2_red == pytest.approx(noise**2, rel=0.3)
    for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"):
        assert abs(r.values[k] - getattr(PAPER, k)) < 3 * r.errors[k]


@pytest.mark.parametrize("contact", ["hooke", "hertz"])
def test_free_exponents_recover_a_and_b(contact: str) -> None:
    truth = ModelParams.paper(0.5, contact)  # type: ignore[arg-type]
    r = fit_pressure(synthetic_table(truth, seed=21), free_exponents=True)
    assert {"a", "b"} <= set(r.free)
    for k in ("phi_c", "a", "b", "alpha_qs", "alpha_int", "alpha_inert"):
        assert abs(r.values[k] - getattr(truth, k)) < 3 * r.errors[k], k
    assert r.m_star == pytest.approx(truth.m_star, abs=0.03)


def test_free_blend_exponents() -> None:
    r = fit_pressure(synthetic_table(PAPER.replace(w_qs=2.0, w_inert=-0.7), seed=4), free_blend=True)
    assert abs(r.values["w_qs"] - 2.0) < 3 * r.errors["w_qs"]
    assert abs(r.values["w_inert"] + 0.7) < 3 * r.errors["w_inert"]


def test_data_straddling_phic_closely() -> None:
    """Isochores 5e-4 from phi_c, where |phi - phi_c|^-2 is huge, are fitted soundly."""
    phis = PAPER.phi_c + np.array([-0.03, -0.01, -0.003, -5e-4, 5e-4, 0.003, 0.01, 0.03])
    r = fit_pressure(synthetic_table(PAPER, phis=phis, seed=8))
    for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"):
        assert abs(r.values[k] - getattr(PAPER, k)) < 3 * r.errors[k], k
    assert r.chi2_red < 1.5


def test_heavy_noise_near_phic_gives_larger_but_honest_errors() -> None:
    phis = PAPER.phi_c + np.array([-0.03, -0.006, -0.003, 0.003, 0.006, 0.03])
    rates = np.logspace(-6, -1, 6)
    for seed in (0, 1, 2):
        clean = fit_pressure(synthetic_table(PAPER, phis=phis, rates=rates, seed=seed))
        try:
            noisy = fit_pressure(synthetic_table(PAPER, phis=phis, rates=rates, seed=seed, near_phic=10))
        except FitError:
            continue  # refusing is acceptable
        assert noisy.errors["phi_c"] > 2 * clean.errors["phi_c"]
        assert abs(noisy.values["phi_c"] - PAPER.phi_c) < 3 * noisy.errors["phi_c"]


def test_profile_finds_phic_from_a_poor_start() -> None:
    """phi_c far from the paper's value (the fit's internal start) is still found."""
    truth = PAPER.replace(phi_c=0.64, alpha_qs=0.12)
    r = fit_pressure(synthetic_table(truth, seed=2))
    assert abs(r.values["phi_c"] - 0.64) < 3 * r.errors["phi_c"]
    # The chi2 profile has its minimum next to the truth.
    best = r.profile_phi_c[np.argmin(r.profile_chi2)]
    assert abs(best - 0.64) < 0.005


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"phis": PAPER.phi_c + DEFAULT_OFFSETS[DEFAULT_OFFSETS < 0]}, "alpha_qs"),
        ({"phis": PAPER.phi_c + DEFAULT_OFFSETS[DEFAULT_OFFSETS > 0]}, "alpha_inert"),
        ({"rates": np.logspace(-7, -6, 3)}, "alpha_int"),
        ({"phis": [0.58, 0.6], "rates": [1e-4, 1e-3]}, "phi_c"),
    ],
)
def test_undeterminable_pressure_parameters_are_refused(kwargs: dict, parameter: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(FitError) as info:
        fit_pressure(synthetic_table(PAPER, seed=0, **kwargs))
    assert info.value.parameter == parameter
    assert isinstance(info.value, ValueError)


def test_refusal_can_be_lifted_by_holding_the_parameter() -> None:
    t = synthetic_table(PAPER, seed=3, phis=PAPER.phi_c + DEFAULT_OFFSETS[DEFAULT_OFFSETS < 0])
    r = fit_pressure(t, fixed={"alpha_qs": 0.2})
    assert r.errors["alpha_qs"] == 0.0
    # phi_c then comes from the divergence of p_Inert alone (extrapolation), still within errors.
    assert abs(r.values["phi_c"] - PAPER.phi_c) < 3 * r.errors["phi_c"]


def test_stress_ratio_refusals() -> None:
    low = synthetic_table(PAPER, seed=1, rates=np.logspace(-6, -3, 7))
    with pytest.raises(FitError) as info:
        fit_stress_ratio(low)
    assert info.value.parameter in {"gamma_0", "alpha_2", "beta_2"}
    qs_only = synthetic_table(
        PAPER, seed=1, phis=PAPER.phi_c + np.array([0.03, 0.05, 0.08]), rates=np.logspace(-7, -5, 4)
    )
    with pytest.raises(FitError):
        fit_stress_ratio(qs_only)
    neg = synthetic_table(PAPER, seed=1)
    with pytest.raises(FitError) as info:
        fit_stress_ratio(neg.replace(tau=-neg.tau))
    assert info.value.parameter == "tau"


def test_unknown_fixed_parameter_and_multiple_mu() -> None:
    t = synthetic_table(PAPER, seed=0, phis=[0.58, 0.6], rates=[1e-4, 1e-3, 1e-2])
    with pytest.raises(FitError) as info:
        fit_pressure(t, fixed={"alpha_foo": 1.0})
    assert info.value.parameter == "alpha_foo"
    both = t.replace(mu=np.where(np.arange(len(t)) % 2 == 0, 0.5, 0.1))
    with pytest.raises(ValueError, match="mu"):
        fit(both)


# -- a part the data cannot determine does not sink the other -------------------------------
NEAR = PAPER.phi_c + np.array([-0.01, -0.007, -0.004, -0.002, 0.002, 0.004, 0.007, 0.01, 0.02])


def test_stress_ratio_that_never_reaches_I0_leaves_the_pressure_fit() -> None:
    """Isochores within 0.01 of phi_c at low rates: I stays below 0.08, far under I0 = 0.32."""
    t = synthetic_table(PAPER.replace(alpha_2=0.0), phis=NEAR, rates=np.logspace(-6, -3, 7), seed=1)
    assert t.inertial_number.max() < PAPER.I0 / 4
    with pytest.raises(FitError) as info:
        fit_stress_ratio(t)
    assert info.value.parameter == "I0"
    res = fit(t, systematics=False, collapse=False)
    assert res.stress_ratio is None and res.pressure is not None
    assert res.determined == ("pressure",)
    assert set(res.undetermined) == {"stress_ratio"}
    assert res.undetermined["stress_ratio"].parameter == "I0"
    assert "never reach the transition" in res.undetermined["stress_ratio"].reason
    assert abs(res.pressure.values["phi_c"] - PAPER.phi_c) < 3 * res.pressure.errors["phi_c"]
    d = res.to_dict()
    for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"):
        assert isinstance(d[k], float) and d[k + "_err"] > 0
    for k in ("eta_s", "I0", "alpha_1", "beta_1", "gamma_0", "alpha_2", "beta_2"):
        assert d[k] is None and d[k + "_err"] is None
    assert d["undetermined"]["stress_ratio"]["parameter"] == "I0"
    assert d["chi2_red"] == res.pressure.chi2_red
    with pytest.raises(FitError) as info:
        res.model_params()
    assert info.value.parameter == "I0"


def test_degenerate_softness_constants_leave_the_pressure_fit() -> None:
    """All rates far below gamma_0: alpha_2 and gamma_0 enter only as one combination."""
    t = synthetic_table(PAPER.replace(alpha_2=0.1, gamma_0=1.0), rates=np.logspace(-6, -0.5, 9), seed=1)
    with pytest.raises(FitError, match="degenerate with alpha_2") as info:
        fit_stress_ratio(t)
    assert info.value.parameter == "gamma_0"
    res = fit(t, systematics=False, collapse=False)
    assert res.determined == ("pressure",)
    assert "degenerate with alpha_2" in res.undetermined["stress_ratio"].reason
    for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"):
        assert abs(res.pressure.values[k] - getattr(PAPER, k)) < 3 * res.pressure.errors[k], k


def test_undetermined_pressure_leaves_the_stress_ratio_fit() -> None:
    t = synthetic_table(PAPER, seed=3, phis=PAPER.phi_c + DEFAULT_OFFSETS[DEFAULT_OFFSETS < 0])
    res = fit(t, systematics=False, collapse=False)
    assert res.determined == ("stress_ratio",)
    assert res.undetermined["pressure"].parameter == "alpha_qs"
    assert res.to_dict()["phi_c"] is None


def test_nothing_determined_raises() -> None:
    t = synthetic_table(PAPER.replace(alpha_2=0.0), seed=1, phis=NEAR[NEAR < PAPER.phi_c], rates=np.logspace(-6, -3, 7))
    with pytest.raises(FitError) as info:
        fit(t)
    assert info.value.parameter == "alpha_qs"
    assert "stress ratio" in str(info.value)


# -- phi_c held -------------------------------------------------------------------------------
def test_phi_c_can_be_held() -> None:
    t = synthetic_table(OTHER, seed=7)
    r = fit_pressure(t, fixed={"phi_c": OTHER.phi_c})
    assert r.values["phi_c"] == OTHER.phi_c and r.errors["phi_c"] == 0.0
    assert "phi_c" not in r.free and r.fixed == ("phi_c",)
    for k in ("alpha_qs", "alpha_int", "alpha_inert"):
        assert abs(r.values[k] - getattr(OTHER, k)) < 3 * r.errors[k], k
    res = fit(t, fixed={"phi_c": OTHER.phi_c}, systematics=False, collapse=False)
    d = res.to_dict()
    assert d["phi_c"] == OTHER.phi_c and d["phi_c_err"] == 0.0 and d["fixed"] == ["phi_c"]
    # with the exponents free too
    r2 = fit_pressure(t, fixed={"phi_c": OTHER.phi_c}, free_exponents=True)
    assert abs(r2.values["a"] - 2 / 3) < 3 * r2.errors["a"]


# -- the measured eta_err -----------------------------------------------------------------------
def _correlated(seed: int) -> tuple[object, float]:
    """p and tau with a common 2 % fluctuation, eta with only a 0.5 % one (as in dense flows)."""
    t = synthetic_table(OTHER, seed=seed, noise=0.0, with_errors=False)
    rng = np.random.default_rng(seed)
    common = np.exp(0.02 * rng.standard_normal(len(t)))
    s_eta = 0.005
    eta = t.eta * np.exp(s_eta * rng.standard_normal(len(t)))
    p = t.p * common
    tau = eta * p
    return t.replace(p=p, tau=tau, p_err=0.02 * p, tau_err=0.02 * tau, eta_err=s_eta * eta), s_eta


def test_stress_ratio_fit_uses_measured_eta_err() -> None:
    t, _ = _correlated(4)
    r = fit_stress_ratio(t)
    assert r.error_source == "eta_err"
    assert 0.6 < r.chi2_red < 1.5
    for k in ("eta_s", "I0", "alpha_1", "beta_1", "gamma_0", "alpha_2", "beta_2"):
        assert abs(r.values[k] - getattr(OTHER, k)) < 3.5 * r.errors[k], k
    # Without the column the uncorrelated combination (5.7x too large here) is used, and says so.
    r_unc = fit_stress_ratio(t.replace(eta_err=None))
    assert r_unc.error_source == "p_err+tau_err (uncorrelated)"
    assert r_unc.chi2_red < 0.1
    assert r_unc.errors["eta_s"] > 3 * r.errors["eta_s"]
    # NaN in the column: fall back to the combination as well.
    nan_one = t.eta_err.copy()
    nan_one[0] = np.nan
    assert fit_stress_ratio(t.replace(eta_err=nan_one)).error_source == "p_err+tau_err (uncorrelated)"
    assert fit_stress_ratio(t.replace(eta_err=None, p_err=None)).error_source == "none"
    d = fit(t, systematics=False, collapse=False).to_dict()
    assert d["stress_ratio_error_source"] == "eta_err"


# -- systematic (model-form and phi_c-method) errors --------------------------------------------
def test_systematics_on_data_the_paper_form_fits() -> None:
    t = synthetic_table(PAPER, seed=11, rates=np.logspace(-6, 0, 7))
    res = fit(t, collapse=False)
    sy = res.systematics
    assert sy is not None
    assert {f"pressure:{k}" for k in ("paper", "free_blend", "free_a_b", "free_a_b_m_star", "free_all")} <= set(
        sy.variants
    )
    # The paper's form is right here: freeing exponents moves phi_c by no more than a few sigma.
    assert sy.model_err["phi_c"] < 4 * res.pressure.errors["phi_c"]
    assert not res.pressure.model_limited and res.pressure.error_scale == pytest.approx(1.0, abs=0.2)
    assert set(sy.phi_c_methods) == {"joint_fit", "fluctuation_peak", "separatrix"}
    assert all(abs(v - PAPER.phi_c) < 0.005 for v in sy.phi_c_methods.values())
    assert sy.phi_c_method_err == max(abs(v - res.pressure.values["phi_c"]) for v in sy.phi_c_methods.values())
    for k in KEYS:
        assert res.total_error(k) >= res.to_dict()[k + "_err"]
    assert not any("limits the precision" in n for n in res.notes())
    bare = fit(t, systematics=False, collapse=False).to_dict()
    assert "phi_c_model_err" not in bare and "systematics" not in bare and "collapse" not in bare


def test_wrong_model_form_is_reported_as_model_limited() -> None:
    t = synthetic_table(PAPER.replace(w_qs=3.0), seed=2, noise=0.01, rates=np.logspace(-6, 0, 7))
    res = fit(t, collapse=False)
    p = res.pressure
    assert p.model_limited and p.chi2_red > 10
    assert p.error_scale == pytest.approx(np.sqrt(p.chi2_red))
    # The free-blend variant recovers the sharper blend and fits; its phi_c and prefactors differ.
    fb = res.systematics.variants["pressure:free_blend"]
    assert fb["chi2_red"] < 2 and fb["w_qs"] == pytest.approx(3.0, rel=0.2)
    assert res.dominant_error("alpha_qs") == "model form"
    assert any("the model, not the data, limits the precision" in n for n in res.notes())
