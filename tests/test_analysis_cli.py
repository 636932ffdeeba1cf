"""The analysis subcommands through a test-only parser."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from jamrheo.analysis import model
from jamrheo.analysis.table import save_csv
from jamrheo.cli.analysis import register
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


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="jamrheo")
    sub = parser.add_subparsers()
    register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.fixture(scope="module")
def data_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_csv(synthetic_table(seed=9, rates=np.logspace(-6, 0, 9)), tmp_path_factory.mktemp("d") / "d.csv")


def _one_line_error(capsys: pytest.CaptureFixture[str], word: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err


def test_model_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["model", "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    pt = model.evaluate(0.6, 1e-3, 0.5)
    assert out["p"] == pt.p and out["tau"] == pt.tau and out["eta"] == pt.eta
    assert out["inertial_number"] == pt.inertial_number and out["regime"] == "quasi-static"
    assert run(["model", "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--contact", "hertz", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["p"] == pytest.approx(model.pressure(0.6, 1e-3, 0.5, contact="hertz"))


def test_model_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["model", "--phi", "0.55", "--mu", "0.5", "--rate", "1e-4"]) == 0
    out = capsys.readouterr().out
    assert "inertial_number" in out and "regime" in out and "inertial" in out


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (["model", "--phi", "0.6", "--mu", "1.5", "--rate", "1e-3"], "mu"),
        (["model", "--phi", "abc", "--mu", "0.5", "--rate", "1e-3"], "phi"),
        (["model", "--phi", "0.6", "--mu", "0.5", "--rate", "-1"], "rate"),
        (["model", "--phi", "0.6", "--mu", "0.5", "--rate", "nan"], "rate"),
        (["fit", "/nonexistent/data.csv"], "data"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(argv: list[str], word: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(argv) == 2
    _one_line_error(capsys, word)


def test_fit_json(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["fit", str(data_csv), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert isinstance(d[k], float) and isinstance(d[k + "_err"], float)
    assert "chi2_red" in d
    truth = model.ModelParams.paper(0.5)
    assert abs(d["phi_c"] - truth.phi_c) < 3 * d["phi_c_err"]


def test_fit_free_exponents_and_text(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["fit", str(data_csv), "--free-exponents", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert abs(d["a"] - 2 / 3) < 3 * d["a_err"] and abs(d["b"] - 4 / 3) < 3 * d["b_err"]
    assert run(["fit", str(data_csv)]) == 0
    assert "phi_c" in capsys.readouterr().out


def test_fit_bad_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("phi,rate,mu,p\n0.6,1e-3,0.5,0.01\n")
    assert run(["fit", str(bad)]) == 2
    _one_line_error(capsys, "tau")
    # Nothing determined (no rows above phi_c, inertial numbers far below I0): exit 2, one line.
    none = synthetic_table(
        model.ModelParams.paper(0.5).replace(alpha_2=0.0),
        seed=1,
        phis=0.587 + np.array([-0.01, -0.007, -0.004, -0.002]),
        rates=np.logspace(-6, -3, 7),
    )
    assert run(["fit", str(save_csv(none, tmp_path / "none.csv"))]) == 2
    _one_line_error(capsys, "alpha_qs")


def test_fit_reports_the_determined_part(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Rows below phi_c only: the pressure is undetermined, the stress ratio is still fitted (exit 0).

    (This exited 2 before: one undeterminable part sank the whole fit.)
    """
    below = save_csv(synthetic_table(phis=0.587 + DEFAULT_OFFSETS[DEFAULT_OFFSETS < 0]), tmp_path / "below.csv")
    assert run(["fit", str(below), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["determined"] == ["stress_ratio"]
    assert d["undetermined"]["pressure"]["parameter"] == "alpha_qs"
    assert d["phi_c"] is None and isinstance(d["eta_s"], float)
    assert "collapse" in d and "note" in d["collapse"]
    assert run(["fit", str(below)]) == 0
    out = capsys.readouterr().out
    assert "undetermined" in out and "alpha_qs" in out and "eta_s" in out


def test_fit_stress_ratio_undetermined(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t = synthetic_table(
        model.ModelParams.paper(0.5).replace(alpha_2=0.0),
        seed=1,
        phis=0.587 + np.array([-0.01, -0.007, -0.004, -0.002, 0.002, 0.004, 0.007, 0.01, 0.02]),
        rates=np.logspace(-6, -3, 7),
    )
    path = save_csv(t, tmp_path / "dense.csv")
    assert run(["fit", str(path), "--json", "--no-systematics", "--no-collapse"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["determined"] == ["pressure"] and d["undetermined"]["stress_ratio"]["parameter"] == "I0"
    assert isinstance(d["phi_c"], float) and d["I0"] is None
    assert "systematics" not in d and "collapse" not in d
    assert run(["fit", str(path)]) == 0
    out = capsys.readouterr().out
    assert "stress ratio: undetermined" in out and "I0" in out


def test_fit_reports_collapse_exponents_and_systematics(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["fit", str(data_csv), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    c = d["collapse"]
    assert c["a_paper"] == pytest.approx(2 / 3) and c["b_paper"] == pytest.approx(4 / 3)
    assert abs(c["a"] - 2 / 3) < 3 * np.hypot(c["a_err"], c["a_phic_err"])
    assert abs(c["b"] - 4 / 3) < 3 * np.hypot(c["b_err"], c["b_phic_err"])
    for k in ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"):
        assert d[k + "_model_err"] >= 0 and d[k + "_total_err"] >= d[k + "_err"]
    assert d["phi_c_method_err"] > 0
    assert set(d["systematics"]["phi_c_methods"]) == {"joint_fit", "fluctuation_peak", "separatrix"}
    assert "pressure:free_blend" in d["systematics"]["variants"]
    assert d["pressure_model_limited"] is False
    assert run(["fit", str(data_csv)]) == 0
    out = capsys.readouterr().out
    assert "a = " in out and "paper 2/3" in out and "paper 4/3" in out
    assert "model form" in out and "phi_c methods" in out


def test_fit_says_when_the_model_limits_the_precision(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A sharper quasi-static blend than the paper's w = 1: the paper's form misfits.
    t = synthetic_table(model.ModelParams.paper(0.5).replace(w_qs=3.0), seed=2, noise=0.01)
    path = save_csv(t, tmp_path / "w3.csv")
    assert run(["fit", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["chi2_red_pressure"] > 10 and d["pressure_model_limited"] is True
    assert d["pressure_error_scale"] == pytest.approx(np.sqrt(d["chi2_red_pressure"]))
    assert any("the model, not the data, limits the precision" in n for n in d["notes"])
    assert run(["fit", str(path)]) == 0
    assert "the model, not the data, limits the precision" in capsys.readouterr().out


def test_fit_with_phi_c_held(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["fit", str(data_csv), "--fix", "phi_c=0.587", "--json", "--no-systematics"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["phi_c"] == 0.587 and d["phi_c_err"] == 0.0 and d["fixed"] == ["phi_c"]
    assert run(["fit", str(data_csv), "--fix", "phi_c=0.587", "--no-systematics"]) == 0
    assert "held" in capsys.readouterr().out
    assert run(["fit", str(data_csv), "--fix", "phi_c"]) == 2
    _one_line_error(capsys, "fix")


def test_regimes_json(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["regimes", str(data_csv), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 14 * 9
    assert {r["regime"] for r in rows} == {"quasi-static", "intermediate", "inertial"}
    low_dense = [r for r in rows if r["rate"] == min(x["rate"] for x in rows) and r["phi"] > 0.62]
    assert all(abs(r["slope"]) < 0.25 for r in low_dense)


def test_phic_json(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["phic", str(data_csv), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    methods = {e["method"]: e for e in d["estimates"]}
    assert set(methods) == {"fluctuation_peak", "separatrix", "joint_fit"}
    for e in methods.values():
        assert e["phi_c"] is not None and e["phi_c_err"] > 0
    assert run(["phic", str(data_csv)]) == 0
    assert "separatrix" in capsys.readouterr().out


def test_plot(data_csv: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "figs"
    assert run(["plot", str(data_csv), "--out", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert len(printed) == 6 and all(Path(p).is_file() for p in printed)


def test_phic_reports_the_method_spread(data_csv: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["phic", str(data_csv), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["spread"] > 0 and abs(d["mean"] - 0.587) < 0.005
    assert run(["phic", str(data_csv)]) == 0
    assert "method spread" in capsys.readouterr().out
