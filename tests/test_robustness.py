"""Robustness: sizes that cannot fit, absurd boxes, sheared states rebuilt, uncountable runs, output paths
checked before the run, zero-information results, numpy scalars, and the integrator's stability limit."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from jamrheo import (
    InvalidParameterError,
    InvalidStateError,
    NotSteadyWarning,
    RunControl,
    ShearConfig,
    Simulation,
    shear,
)
from jamrheo.cli import main

SMALL = {"n": 200, "phi": 0.55, "shear_rate": 1e-2, "sample_interval": 50, "seed": 3}


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "jamrheo", *args], capture_output=True, text=True, timeout=timeout, check=False
    )


# -- 1. sizes that cannot fit in memory -----------------------------------------------------


def test_huge_n_is_refused_in_the_engine_not_aborted() -> None:
    with pytest.raises(InvalidParameterError) as e:
        Simulation(n=10**9, phi=0.5)
    assert e.value.parameter == "n" and "memory" in e.value.reason
    with pytest.raises(InvalidParameterError) as e:
        ShearConfig(n=10**9)
    assert e.value.parameter == "n"


def test_cli_huge_n_exits_2_naming_n() -> None:
    r = _cli("run", "--n", "1000000000", "--phi", "0.5", "--rate", "1e-2", "--strain", "0.01")
    assert r.returncode == 2, r.stderr
    assert "`n`" in r.stderr and "Traceback" not in r.stderr


# -- 2. absurd boxes --------------------------------------------------------------------------


@pytest.mark.parametrize("side", [1e30, 1e300, 1e15, math.inf, -5.0, 0.0])
def test_from_state_refuses_absurd_box_sides(side: float) -> None:
    a = Simulation(**SMALL)
    box = np.array([side, a.box[1], a.box[2]])
    with pytest.raises(InvalidStateError) as e:
        Simulation.from_state(box, a.positions, a.velocities, a.spins, a.diameters, phi=0.55)
    assert e.value.parameter == "box"


def _reseal(data: bytes) -> bytes:
    """Recompute a checkpoint's FNV-1a-64 trailer (layout: 20-byte header, payload, 8-byte hash)."""
    payload = data[20:-8]
    h = 0xCBF29CE484222325
    for b in payload:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return data[:-8] + h.to_bytes(8, "little")


def test_crafted_checkpoint_with_a_huge_box_is_refused() -> None:
    from jamrheo import CheckpointError

    a = Simulation(**SMALL)
    data = bytearray(a.checkpoint_bytes())
    lx = float(a.box[0])
    raw = np.float64(lx).tobytes()
    k = bytes(data).find(raw)
    assert k > 0
    data[k : k + 8] = np.float64(1e300).tobytes()
    sealed = _reseal(bytes(data))
    with pytest.raises((CheckpointError, InvalidStateError, InvalidParameterError)) as e:
        Simulation.from_checkpoint_bytes(sealed)
    assert "box" in str(e.value) or "L_x" in str(e.value)


def test_a_huge_diameter_blames_the_diameters_not_n() -> None:
    a = Simulation(**SMALL)
    d = a.diameters.copy()
    d[0] = 50.0
    with pytest.raises((InvalidParameterError, InvalidStateError)) as e:
        Simulation.from_state(a.box, a.positions, a.velocities, a.spins, d, phi=0.55)
    assert e.value.parameter == "diameters"


# -- 3. a sheared state rebuilt -----------------------------------------------------------------


def test_from_state_continues_a_sheared_state() -> None:
    a = Simulation(**SMALL)
    a.run(200)
    args = (a.box, a.positions, a.velocities, a.spins, a.diameters)
    cfg = {k: v for k, v in a.config.items() if v is not None}
    b = Simulation.from_state(*args, offset=a.offset, step=a.step, strain=a.strain, **cfg)
    assert (b.offset, b.step, b.strain, b.time) == (a.offset, a.step, a.strain, a.time)
    # the full state (forces of the last step and the tangential histories) continues bit for bit
    h = a.histories
    c = Simulation.from_state(
        *args,
        offset=a.offset,
        step=a.step,
        strain=a.strain,
        forces=a.forces,
        torques=a.torques,
        histories=(h["i"], h["j"], h["history"]),
        **cfg,
    )
    a.run(137)
    b.run(137)
    c.run(137)
    for k in ("positions", "velocities", "spins", "forces"):
        assert np.array_equal(getattr(a, k), getattr(c, k)), k
    # without histories the trajectory differs slightly but nothing blows up
    assert np.allclose(a.positions, b.positions, atol=0.05)


@pytest.mark.parametrize(
    ("kw", "parameter"),
    [
        ({"offset": math.nan}, "offset"),
        ({"offset": math.inf}, "offset"),
        ({"step": -1}, "step"),
        ({"strain": math.inf}, "strain"),
    ],
)
def test_from_state_extras_are_validated(kw: dict, parameter: str) -> None:
    a = Simulation(**SMALL)
    with pytest.raises((InvalidParameterError, InvalidStateError)) as e:
        Simulation.from_state(a.box, a.positions, a.velocities, a.spins, a.diameters, phi=0.55, **kw)
    assert e.value.parameter == parameter


def test_from_state_accepts_what_numpy_users_pass() -> None:
    a = Simulation(**SMALL)
    b = Simulation.from_state(
        list(a.box),
        a.positions.astype(np.float32).astype(np.float64),
        a.velocities.astype(np.float32),
        np.zeros((a.n, 3), dtype=np.int64),
        np.ones(a.n, dtype=np.int32),
        phi=0.55,
    )
    assert b.n == a.n and b.diameters.dtype == np.float64


# -- 4. runs that cannot be counted -------------------------------------------------------------


def test_a_rate_too_small_to_count_the_steps_is_refused_as_rate() -> None:
    for rate in (1e-25, 1e-300):
        with pytest.raises(InvalidParameterError) as e:
            shear(n=200, phi=0.55, rate=rate, max_strain=0.001)
        assert e.value.parameter == "rate", e.value
    r = _cli("run", "--n", "200", "--phi", "0.55", "--rate", "1e-300", "--strain", "0.001")
    assert r.returncode == 2 and "`rate`" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_huge_integers_are_named_errors() -> None:
    sim = Simulation(**SMALL)
    with pytest.raises(InvalidParameterError) as e:
        sim.run(2**64)
    assert e.value.parameter == "steps"
    with pytest.raises(InvalidParameterError) as e:
        Simulation(**{**SMALL, "sample_interval": 10**40})
    assert e.value.parameter == "sample_interval"
    with pytest.raises(InvalidParameterError) as e:
        sim.steps_for_strain(1e300)
    assert e.value.parameter in ("strain", "shear_rate")


# -- 5. output paths checked before the run -------------------------------------------------------


@pytest.mark.parametrize("flag", ["--out", "--checkpoint"])
def test_unwritable_destination_is_refused_before_the_run(flag: str, tmp_path: Path) -> None:
    bad = str(tmp_path / "no" / "such" / "dir" / "x.json")
    r = _cli("run", "--n", "200", "--phi", "0.5", "--rate", "1e-2", "--strain", "0.2", flag, bad, "--json")
    assert r.returncode == 2, r.stderr
    assert flag.lstrip("-") in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""  # refused before running: nothing measured


def test_snapshots_folder_checked_before_the_run(tmp_path: Path) -> None:
    r = _cli(
        "run", "--n", "200", "--phi", "0.5", "--rate", "1e-2", "--strain", "0.2",
        "--snapshots", str(tmp_path / "nope"), "--snapshot-every", "0.1",
    )  # fmt: skip
    assert r.returncode == 2 and "snapshots" in r.stderr and "Traceback" not in r.stderr


def test_a_failed_write_after_the_run_keeps_the_result(tmp_path: Path, monkeypatch, capsys) -> None:
    from jamrheo.cli import run as cli_run

    out = tmp_path / "res.json"
    real = cli_run._write_result

    def failing(path, text):
        if Path(path) == out:
            raise OSError(28, "No space left on device")
        return real(path, text)

    monkeypatch.setattr(cli_run, "_write_result", failing)
    rc = main(["run", "--n", "200", "--phi", "0.5", "--rate", "1e-2", "--strain", "0.2", "--out", str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 1
    assert "saved" in cap.err
    rescued = Path(cap.err.split("saved to ")[1].split()[0].strip("'\""))
    assert rescued.exists() and json.loads(rescued.read_text())["p"] > 0
    rescued.unlink()


# -- 6. non-text tables -------------------------------------------------------------------------


def test_fit_refuses_a_png(tmp_path: Path) -> None:
    png = tmp_path / "fig.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    r = _cli("fit", str(png))
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.strip()


# -- 7. zero-information results ----------------------------------------------------------------


def test_a_gas_without_contacts_is_not_a_converged_stress() -> None:
    with pytest.warns(NotSteadyWarning, match="no contacts"):
        r = shear(n=300, phi=1e-5, rate=0.01, max_strain=3, seed=1)
    assert not r.converged and any("no contacts" in x for x in r.reasons)


# -- 8. Q6 in a gas -------------------------------------------------------------------------------


def test_q6_cannot_judge_a_dilute_gas() -> None:
    from jamrheo.homogeneity import bond_order, check_homogeneity

    rng = np.random.default_rng(3)
    for phi in (0.001, 0.01):
        n = 500
        L = (n * math.pi / 6 / phi) ** (1 / 3)
        pos = rng.uniform(0, L, (n, 3))
        bo = bond_order(pos, [L, L, L])
        assert math.isnan(bo.Q) and not bo.judged
        rep = check_homogeneity(pos, np.zeros_like(pos), 1.0, [L, L, L], 0.0, 0.01)
        assert math.isnan(rep.q6) and not any("Q6" in w for w in rep.warnings)


# -- 9. the integrator's stability limit ------------------------------------------------------------


def _binary_limit(e: float) -> float:
    """dt/t_c where velocity Verlet with the dashpot on half-step velocities loses stability (see docs)."""
    lam = -math.log(e)
    return 2 * (math.sqrt(math.pi**2 + 2 * lam**2) - lam) / (math.pi**2 + lam**2)


def _oscillator_growth(e: float, frac: float, steps: int = 4000) -> float:
    """The engine's step on a persistent damped linear spring: |x| after many steps over |x0|."""
    lam = -math.log(e)
    tc = 1.0
    g = 2 * lam / tc
    w0sq = (math.pi**2 + lam**2) / tc**2
    dt = frac * tc
    x, v = 1.0, 0.0
    a = -w0sq * x
    for _ in range(steps):
        v += 0.5 * dt * a
        x += dt * v
        a = -w0sq * x - g * v  # the dashpot sees the half-step velocity
        v += 0.5 * dt * a
    return abs(x) + abs(v) * dt


@pytest.mark.parametrize("e", [1.0, 0.7, 0.1, 0.001])
def test_the_derived_limit_is_where_the_scheme_goes_unstable(e: float) -> None:
    f = _binary_limit(e)
    assert _oscillator_growth(e, 0.99 * f) < 10
    assert not _oscillator_growth(e, 1.01 * f) < 1e6  # grows (or overflows to NaN)


@pytest.mark.parametrize(
    "kw",
    [
        {"e": 0.001, "dt_over_tc": 0.2},
        {"contact": "hertz", "hertz_ref_overlap": 0.001, "dt_over_tc": 0.2},
    ],
)
def test_configurations_beyond_the_stability_limit_are_refused(kw: dict) -> None:
    with pytest.raises(InvalidParameterError) as e:
        ShearConfig(n=200, phi=0.55, rate=0.01, **kw)
    assert e.value.parameter == "dt_over_tc" and "stability" in e.value.reason


def test_configurations_inside_the_limit_run() -> None:
    sim = Simulation(n=200, phi=0.55, shear_rate=0.01, restitution=0.001, dt_over_tc=0.03, seed=1)  # limit 0.0349
    sim.run(300)


# -- 11. numpy scalars -------------------------------------------------------------------------------


def test_numpy_scalars_are_accepted_everywhere() -> None:
    c = RunControl(rel_err=np.float32(0.1), max_strain=np.float32(2), min_strain=np.int64(1))
    assert c.rel_err == pytest.approx(0.1) and isinstance(c.rel_err, float)
    cfg = ShearConfig(n=np.int64(200), phi=np.float32(0.55), mu=np.float64(0.5), seed=np.uint8(3))
    assert cfg.n == 200
    Simulation(n=np.int32(200), phi=np.float32(0.55), sample_interval=np.int16(10))


# -- 13. smaller ones -----------------------------------------------------------------------------------


def test_negative_numbers_are_values_not_flags() -> None:
    r = _cli("run", "--phi", "-inf", "--n", "200")
    assert r.returncode == 2 and "`phi`" in r.stderr, r.stderr
    r = _cli("run", "--phi", "0.5", "--rate", "-1e-2", "--n", "200", "--strain", "0.01", "--json")
    assert r.returncode == 0, r.stderr


def test_phi_none_means_the_default_and_negative_rate_is_mirrored() -> None:
    assert ShearConfig(phi=None).phi == 0.60
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = shear(n=200, phi=0.5, rate=-1e-2, max_strain=0.5, seed=1)
    assert r.tau < 0 < r.p  # tau follows the sign of the rate (documented)


def test_ctrl_c_during_start_up_is_a_clean_exit() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "jamrheo", "run", "--n", "20000", "--phi", "0.6", "--rate", "1e-3"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    import time

    time.sleep(float(os.environ.get("JAMRHEO_TEST_SIGINT_DELAY", "1.5")))
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    # 130, or killed by SIGINT: CPython ends with SIGINT itself when the Ctrl-C passed through a nested
    # interpreter eval (pybind11 modules of scipy run code so) even if it was caught; shells see 130 both ways.
    assert proc.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err and "interrupted" in err


def test_ctrl_c_turned_into_an_import_error_is_still_ctrl_c() -> None:
    from jamrheo import _caused_by_ctrl_c

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as stop:
            raise ImportError("initialization failed") from stop
    except ImportError as exc:
        assert _caused_by_ctrl_c(exc)
    assert not _caused_by_ctrl_c(ImportError("no module named x"))


# -- 12. the model outside its domain ------------------------------------------------------------


def test_model_refuses_phi_beyond_the_densest_packing(capsys) -> None:
    assert main(["model", "--phi", "0.9", "--mu", "0.5", "--rate", "1e-3"]) == 2
    assert "phi" in capsys.readouterr().err
