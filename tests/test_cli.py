"""The ``jamrheo`` command line: run, version, exit codes, and the analysis subcommands."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from jamrheo import ShearResult
from jamrheo.cli import main

QUICK = ["--n", "300", "--phi", "0.5", "--rate", "1e-2", "--seed", "2"]
JSON_KEYS = (
    "phi",
    "mu",
    "rate",
    "n",
    "contact",
    "p",
    "p_err",
    "tau",
    "tau_err",
    "eta",
    "z",
    "inertial_number",
    "mean_overlap",
    "strain",
    "steps",
    "wall_s",
    "particle_steps_per_s",
)


def test_run_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_file = tmp_path / "full.json"
    rc = main(["run", *QUICK, "--strain", "2", "--rel-err", "0.001", "--json", "--series", "--out", str(out_file)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    d = json.loads(cap.out)
    for k in JSON_KEYS:
        assert k in d, k
    assert (d["phi"], d["mu"], d["rate"], d["n"], d["contact"]) == (0.5, 0.5, 1e-2, 300, "hooke")
    assert d["strain"] == pytest.approx(2.0, abs=1e-3) and d["steps"] > 0 and d["p"] > 0
    assert len(d["series"]["p"]) == len(d["series"]["strain"]) > 100
    # the short run misses 0.1 %: a warning line on stderr, listed in the JSON, exit code still 0
    assert d["converged"] is False and d["warnings"]
    assert "warning: no steady state" in cap.err
    assert ShearResult.from_json(out_file.read_text()).p == d["p"]


def test_run_summary_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *QUICK, "--strain", "1", "--no-progress"]) == 0
    cap = capsys.readouterr()
    for word in ("state point", "p ", "tau", "eta = tau/p", "homogeneity", "particle-steps/s"):
        assert word in cap.out, word
    assert "strain   " not in cap.err  # no progress when not asked for and not a terminal


def test_progress_on_request(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *QUICK, "--strain", "1", "--progress", "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count("strain ") >= 2 and "/1" in err


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--phi", "0.9"], "`phi` = 0.9: must lie in (0, 0.74)"),
        (["--mu", "-1"], "`mu`"),
        (["--e", "1.5"], "`e`"),
        (["--n", "10"], "`n` = 10: box too small"),
        (["--dt-over-tc", "0.5"], "`dt_over_tc`"),
        (["--rate", "nan"], "`rate`"),
        (["--rel-err", "0"], "`rel_err`"),
    ],
)
def test_bad_parameters_exit_2_with_one_line(capsys: pytest.CaptureFixture[str], args: list[str], word: str) -> None:
    assert main(["run", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: invalid parameter") and word in err[0], err


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--contact", "rubber"],
        ["run", "--phi", "dense"],
        ["run", "--bogus"],
        ["run", "--e", "0.5", "--gamma-n", "0.1"],
        [],
    ],
)
def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str], args: list[str]) -> None:
    assert main(args) == 2
    assert capsys.readouterr().err


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    import jamrheo

    assert main(["version"]) == 0
    assert capsys.readouterr().out.strip() == f"jamrheo {jamrheo.__version__} (dem-core {jamrheo.engine_version()})"
    assert main(["version", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"jamrheo": jamrheo.__version__, "dem_core": jamrheo.engine_version()}


def test_analysis_subcommands_are_registered(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "--phi", "0.6", "--mu", "0.5", "--rate", "1e-3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["p"] > 0
    for cmd in ("fit", "regimes", "plot", "phic"):
        assert main([cmd, "--help"]) == 0
    capsys.readouterr()


def test_python_dash_m() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "jamrheo", "run", "--phi", "0.9"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2 and "`phi`" in done.stderr and done.stdout == ""
    done = subprocess.run([sys.executable, "-m", "jamrheo", "version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("jamrheo ")


def test_an_interrupted_json_run_prints_its_partial_result_marked(tmp_path):
    """Ctrl-C (a real SIGINT) mid-run: exit 130, the checkpoint saved, the partial result printed as such."""
    import json as _json
    import signal
    import subprocess
    import sys
    import time

    ckpt = tmp_path / "cut.ckpt"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "jamrheo",
            "run",
            "--n",
            "300",
            "--phi",
            "0.55",
            "--rate",
            "1e-2",
            "--strain",
            "200",
            "--rel-err",
            "0.001",
            "--json",
            "--checkpoint",
            str(ckpt),
            "--no-progress",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(6.0)  # start-up, then a few chunks of the run
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and ckpt.exists()
    res = _json.loads(out)
    assert res["partial"] is True and res["converged"] is False and res["p"] > 0 and res["steps"] > 0
