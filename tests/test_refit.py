"""The refit model: recovery of known constants, the JSON file, the command line and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from jamrheo.analysis import model
from jamrheo.analysis.refit import GlobalModel, RefitError, fit_global, misfit, table_hash
from jamrheo.analysis.table import StateTable, save_csv
from jamrheo.cli import main

NOISE = 0.01


def _truth(contact: str, mu_range: tuple[float, float], degree: int, coef: dict[str, dict[str, list[float]]]):
    parts = {
        part: {"degree": degree, "mu_f": 0.2, "mu_f_fitted": False, "coefficients": coef[part]}
        for part in ("pressure", "stress_ratio")
    }
    stress_version = 2 if "kappa" in coef["stress_ratio"] else 1
    return GlobalModel.from_dict(
        {
            "schema": {"name": "jamrheo.refit-model", "version": 1},
            "form": {"name": "refit-blend", "version": 1},
            "stress_form": {"name": "refit-eta", "version": stress_version},
            "contact": contact,
            "mu_range": list(mu_range),
            **parts,
        }
    )


HOOKE = {  # q(mu) = q0 + q1 s, s = 1 - exp(-mu/0.2)
    "pressure": {
        "phi_c": [0.634, -0.05, 0.0],
        "ln_alpha_qs": [np.log(0.5), -0.7, 0.0],
        "ln_alpha_int": [np.log(0.16), -0.35, 0.0],
        "ln_alpha_inert": [np.log(0.02), 0.5, 0.0],
        "a": [1.1, -0.4, 0.0],
        "b": [1.7, -0.4, 0.0],
        "m_star": [0.65, -0.1, 0.0],
        "ln_w_qs": [0.0, 0.5, 0.0],
        "ln_w_inert_mag": [0.0, 0.3, 0.0],
        "c_int": [1.0, 5.0, 0.0],
        "c_inert": [-3.0, 6.0, 0.0],
    },
    "stress_ratio": {
        "eta_s": [0.12, 0.28, 0.0],
        "ln_alpha_1": [np.log(0.6), 0.0, 0.0],
        "ln_I0": [np.log(0.7), 0.0, 0.0],
        "beta_1": [1.0, 0.0, 0.0],
        "alpha_2": [0.15, 0.1, 0.0],
        # softness variable g p**kappa: mostly the overlap p at mu = 0, mostly the rate at mu = 1
        "ln_gamma_0": [np.log(0.1) + 1.2 * np.log(3e-3), 5.8, 0.0],
        "beta_2": [0.8, 0.0, 0.0],
        "kappa": [1.2, -1.0, 0.0],
    },
}

HERTZ = {  # the paper's Hertzian exponents a = 1, b = 4/3, m* = 3/4, invented prefactors
    "pressure": {
        "phi_c": [0.587],
        "ln_alpha_qs": [np.log(0.8)],
        "ln_alpha_int": [np.log(0.25)],
        "ln_alpha_inert": [np.log(0.02)],
        "a": [1.0],
        "b": [4.0 / 3.0],
        "m_star": [0.75],
        "ln_w_qs": [0.0],
        "ln_w_inert_mag": [0.0],
        "c_int": [0.0],
        "c_inert": [0.0],
    },
    "stress_ratio": {
        "eta_s": [0.38],
        "ln_alpha_1": [np.log(0.37)],
        "ln_I0": [np.log(0.32)],
        "beta_1": [1.5],
        "alpha_2": [0.2],
        "ln_gamma_0": [np.log(0.1)],
        "beta_2": [1.0],
    },
}


def _synthetic(truth: GlobalModel, mus: list[float], seed: int) -> StateTable:
    """State points of ``truth`` around each phi_c, with 1 % noise on p and eta and errors saying so."""
    rng = np.random.default_rng(seed)
    rows: dict[str, list[float]] = {k: [] for k in ("phi", "rate", "mu", "p", "tau", "p_err", "eta_err")}
    for mu in mus:
        pc = truth.constants(mu)["phi_c"]
        for d in (-0.15, -0.1, -0.06, -0.03, -0.015, -0.006, 0.006, 0.015, 0.03, 0.05):
            for rate in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1):
                pt = truth.evaluate(pc + d, mu, rate)
                p = pt.p * np.exp(NOISE * rng.standard_normal())
                eta = pt.eta * (1.0 + NOISE * rng.standard_normal())
                for k, v in zip(rows, (pc + d, rate, mu, p, eta * p, NOISE * p, NOISE * eta), strict=True):
                    rows[k].append(v)
    return StateTable(**{k: np.array(v) for k, v in rows.items()})


@pytest.fixture(scope="module")
def hooke() -> tuple[GlobalModel, StateTable, GlobalModel]:
    truth = _truth("hooke", (0.0, 1.0), 2, HOOKE)
    t = _synthetic(truth, [0.0, 0.3, 1.0], seed=1)
    return truth, t, fit_global(t, contact="hooke")


@pytest.fixture(scope="module")
def hertz() -> tuple[GlobalModel, StateTable, GlobalModel]:
    truth = _truth("hertz", (0.5, 0.5), 0, HERTZ)
    t = _synthetic(truth, [0.5], seed=2)
    return truth, t, fit_global(t, contact="hertz")


TOL = {"phi_c": 0.002, "a": 0.08, "b": 0.1, "m_star": 0.03, "eta_s": 0.02, "beta_1": 0.2, "kappa": 0.3}
REL = {"alpha_qs": 0.15, "alpha_int": 0.05, "alpha_inert": 0.2, "alpha_1": 0.1, "I0": 0.15}


def _check_recovery(truth: GlobalModel, fitted: GlobalModel, mu: float) -> None:
    want, got = truth.constants(mu), fitted.constants(mu)
    want.setdefault("kappa", 0.0)  # a version-1 truth: the softness variable is the rate alone
    for k, tol in TOL.items():
        assert abs(got[k] - want[k]) < tol, (mu, k, got[k], want[k])
    for k, tol in REL.items():
        assert abs(got[k] / want[k] - 1.0) < tol, (mu, k, got[k], want[k])


@pytest.mark.parametrize("mu", [0.0, 0.3, 1.0, 0.6])
def test_hooke_global_fit_recovers_the_constants(hooke, mu: float) -> None:
    truth, _t, fitted = hooke
    _check_recovery(truth, fitted, mu)  # 0.6 is between the fitted mu values: the smooth function's work


def test_hooke_global_fit_describes_its_data_to_the_noise(hooke) -> None:
    truth, t, fitted = hooke
    info = fitted.info
    assert info["fit"]["pressure"]["floor"] < 0.005  # the stated 1 % errors explain the scatter
    assert fitted.misfit(t)["all"].p_max < 5 * NOISE
    assert fitted.misfit(t)["all"].tau_max < 6 * NOISE
    assert set(info["misfit"]) == {"quasi-static", "intermediate", "inertial", "all"}
    assert all(info["misfit"][r]["n"] > 0 for r in ("quasi-static", "intermediate", "inertial"))
    assert info["data"]["mu"] == [0.0, 0.3, 1.0] and info["data"]["rows"] == len(t)
    assert info["data"]["sha256"] == table_hash(t)
    assert fitted.pressure.degree == 2 and not fitted.pressure.fit_mu_f  # 3 mu: mu_f held
    row = info["fit"]["pressure"]["at_mu"]["0.3"]["phi_c"]
    assert 0.0 < row["error"] < 0.003
    assert abs(row["value"] - truth.constants(0.3)["phi_c"]) < 4 * row["error"] + 5e-4


def test_hertz_fit_recovers_exponents_and_prefactors(hertz) -> None:
    truth, t, fitted = hertz
    assert fitted.contact == "hertz" and fitted.mu_range == (0.5, 0.5)
    assert fitted.pressure.degree == 0
    _check_recovery(truth, fitted, 0.5)
    assert fitted.misfit(t)["all"].p_max < 5 * NOISE
    with pytest.raises(model.ModelDomainError, match="contact"):
        fitted.evaluate(0.6, 0.5, 1e-3, "hooke")
    with pytest.raises(model.ModelDomainError, match="mu"):
        fitted.evaluate(0.6, 0.4, 1e-3)


def test_json_round_trip_evaluates_identically(hooke, tmp_path: Path) -> None:
    _truth_, _t, fitted = hooke
    path = tmp_path / "m.json"
    fitted.to_json(path)
    back = GlobalModel.from_json(path)
    for phi, mu, rate in ((0.55, 0.0, 1e-3), (0.6, 0.45, 3e-2), (0.62, 1.0, 1e-4)):
        assert back.evaluate(phi, mu, rate) == fitted.evaluate(phi, mu, rate)
    assert json.loads(path.read_text())["fit"] == json.loads(fitted.to_json())["fit"]


def test_stress_ratio_version_1_is_version_2_at_kappa_0() -> None:
    v1 = _truth("hertz", (0.5, 0.5), 0, HERTZ)
    coef = {**HERTZ, "stress_ratio": {**HERTZ["stress_ratio"], "kappa": [0.0]}}
    v2 = _truth("hertz", (0.5, 0.5), 0, coef)
    assert v1.to_dict()["stress_form"]["version"] == 1 and v2.to_dict()["stress_form"]["version"] == 2
    for phi, rate in ((0.5, 1e-3), (0.58, 0.1), (0.62, 1e-4)):
        assert v1.evaluate(phi, 0.5, rate) == v2.evaluate(phi, 0.5, rate)
    # and kappa moves the softness with p: at the same I and rate, a denser flow is softer
    soft = _truth("hertz", (0.5, 0.5), 0, {**HERTZ, "stress_ratio": {**HERTZ["stress_ratio"], "kappa": [0.5]}})
    I, g = np.array([0.1, 0.1]), np.array([1e-2, 1e-3])
    eta = soft.stress_ratio_at(I, 0.5, g)
    hard = v1.stress_ratio_at(I, 0.5, g) + 0.2 / ((0.1 / g) + 1.0)  # v1's softness term put back
    s = g * (g / I) ** 1.0  # g p**0.5, p = (g/I)**2
    np.testing.assert_allclose(eta, hard - 0.2 / ((0.1 / s) + 1.0), rtol=1e-12)


def test_model_agrees_with_paper_module_in_paper_form() -> None:
    # With c = 0 and the paper's Hooke exponents, blends and constants, the form is the paper's.
    P = model.ModelParams.paper(0.5)
    coef = {
        "pressure": {
            "phi_c": [P.phi_c],
            "ln_alpha_qs": [np.log(P.alpha_qs)],
            "ln_alpha_int": [np.log(P.alpha_int)],
            "ln_alpha_inert": [np.log(P.alpha_inert)],
            "a": [P.a],
            "b": [P.b],
            "m_star": [P.m_star],
            "ln_w_qs": [0.0],
            "ln_w_inert_mag": [0.0],
            "c_int": [0.0],
            "c_inert": [0.0],
        },
        "stress_ratio": {
            "eta_s": [P.eta_s],
            "ln_alpha_1": [np.log(P.alpha_1)],
            "ln_I0": [np.log(P.I0)],
            "beta_1": [P.beta_1],
            "alpha_2": [P.alpha_2],
            "ln_gamma_0": [np.log(P.gamma_0)],
            "beta_2": [P.beta_2],
        },
    }
    gm = _truth("hooke", (0.5, 0.5), 0, coef)
    for phi, rate in ((0.5, 1e-3), (0.586, 1e-2), (0.6, 1e-4), (0.62, 0.1)):
        a, b = gm.evaluate(phi, 0.5, rate), model.evaluate(phi, rate, params=P)
        for k in ("p", "tau", "eta", "inertial_number", "local_slope"):
            assert getattr(a, k) == pytest.approx(getattr(b, k), rel=1e-10), k
        assert a.regime == b.regime


# -- the command line ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def cli_model(hertz, tmp_path_factory) -> tuple[Path, Path]:
    _truth_, t, _fitted = hertz
    folder = tmp_path_factory.mktemp("refit_cli")
    csv = save_csv(t, folder / "hertz.csv")
    lines = csv.read_text().splitlines()  # a sweep's CSV carries the contact law in a column
    csv.write_text("\n".join([lines[0] + ",contact"] + [r + ",hertz" for r in lines[1:]]) + "\n")
    out = folder / "model.json"
    return csv, out


def test_cli_fit_out_then_model_params(cli_model, capsys) -> None:
    csv, out = cli_model
    assert main(["fit", str(csv), "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    assert printed["contact"] == "hertz"  # read from the data's contact column
    assert printed["data"]["path"] == str(csv) and printed["data"]["rows"] == 70
    assert printed["pressure"]["coefficients"]["a"][0] == pytest.approx(1.0, abs=0.08)
    assert main(["model", "--params", str(out), "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    pt = GlobalModel.from_json(out).evaluate(0.6, 0.5, 1e-3)
    assert got["p"] == pt.p and got["tau"] == pt.tau and got["contact"] == "hertz"
    assert main(["model", "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--json"]) == 0
    paper = json.loads(capsys.readouterr().out)
    assert set(paper) == set(got)  # the same keys as the paper's model
    assert paper["p"] != got["p"]


def _bad(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_cli_model_params_refusals(cli_model, tmp_path: Path, capsys) -> None:
    csv, out = cli_model
    if not out.exists():
        assert main(["fit", str(csv), "--out", str(out)]) == 0
    good = json.loads(out.read_text())
    wrong_version = {**good, "schema": {"name": "jamrheo.refit-model", "version": 99}}
    wrong_form = {**good, "form": {"name": "refit-blend", "version": 7}}
    wrong_stress = {**good, "stress_form": {"name": "refit-eta", "version": 7}}
    short = json.loads(out.read_text())
    short["pressure"]["coefficients"]["phi_c"] = [0.58, 0.01]
    cases = [
        (tmp_path / "missing.json", "params", []),
        (_bad(tmp_path, "text.json", "not json"), "params", []),
        (_bad(tmp_path, "list.json", "[1, 2]"), "params", []),
        (_bad(tmp_path, "v.json", json.dumps(wrong_version)), "schema", []),
        (_bad(tmp_path, "f.json", json.dumps(wrong_form)), "form", []),
        (_bad(tmp_path, "e.json", json.dumps(wrong_stress)), "stress_form", []),
        (_bad(tmp_path, "s.json", json.dumps(short)), "pressure.phi_c", []),
        (out, "mu", []),  # mu = 0.3 is outside the fitted mu = 0.5
        (out, "contact", ["--contact", "hooke"]),
        (out, "extrapolate", ["--extrapolate"]),
    ]
    for path, param, extra in cases:
        mu = "0.3" if param == "mu" else "0.5"
        argv = ["model", "--params", str(path), "--phi", "0.6", "--mu", mu, "--rate", "1e-3", *extra]
        assert main(argv) == 2, param
        err = capsys.readouterr().err
        assert err.startswith(f"jamrheo model: {param}:"), err
        assert "Traceback" not in err


def test_cli_fit_refusals(hooke, tmp_path: Path, capsys) -> None:
    _truth_, t, _fitted = hooke
    csv = save_csv(t, tmp_path / "multi.csv")
    assert main(["fit", str(csv)]) == 2  # several mu without --out: say how to fit them
    assert "--out" in capsys.readouterr().err
    assert main(["fit", str(csv), "--out", str(tmp_path / "m.json"), "--fix", "phi_c=0.6"]) == 2
    assert capsys.readouterr().err.startswith("jamrheo fit: fix:")
    assert not (tmp_path / "m.json").exists()
    assert main(["fit", str(tmp_path), "--out", str(tmp_path / "m.json")]) == 2  # a folder without records
    assert capsys.readouterr().err.startswith("jamrheo fit: data:")


def test_fit_global_refuses_too_little_data() -> None:
    t = StateTable(phi=[0.5, 0.6], rate=[1e-3, 1e-3], mu=[0.5, 0.5], p=[1e-4, 1e-2], tau=[5e-5, 4e-3])
    with pytest.raises(RefitError, match="data"):
        fit_global(t)


def test_misfit_counts_what_the_noise_cannot_explain() -> None:
    """Within 10 % counts both stresses; beyond noise needs a miss past 10 % and 2 standard errors."""
    t = StateTable(
        phi=np.array([0.55, 0.58, 0.60, 0.62]),
        rate=np.full(4, 1e-3),
        mu=np.full(4, 0.5),
        p=np.ones(4),
        tau=np.ones(4),
        p_err=np.array([0.01, 0.15, 0.01, 0.01]),
        tau_err=np.array([0.01, 0.15, 0.01, 0.01]),
    )
    p = np.array([1.05, 1.25, 1.25, 1.0])  # in, off within its 15 % error, off past its 1 %, in
    tau = np.array([0.95, 1.0, 1.0, 1.12])  # the last point's tau misses past its error
    m = misfit(t, p, tau, np.array(["inertial", "inertial", "intermediate", "quasi-static"]))
    assert (m["all"].within_10, m["all"].beyond_noise) == (1, 2)
    assert (m["inertial"].within_10, m["inertial"].beyond_noise) == (1, 0)
    assert m["all"].p_max == pytest.approx(0.25) and m["all"].tau_max == pytest.approx(0.12)
