"""The native bindings: arrays out, configs in, checkpoints, errors, threads, signals."""

from __future__ import annotations

import _thread
import pickle
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import jamrheo
from jamrheo import (
    CheckpointError,
    EnginePanicError,
    InvalidParameterError,
    InvalidStateError,
    JamrheoError,
    JamrheoIOError,
    Simulation,
    SimulationError,
    _core,
)


def test_versions() -> None:
    assert isinstance(jamrheo.__version__, str) and jamrheo.__version__.count(".") >= 2
    assert jamrheo.engine_version() == _core.engine_version()
    assert jamrheo.__version__ == _core.__version__


def test_exception_tree() -> None:
    for cls in (
        InvalidParameterError,
        InvalidStateError,
        SimulationError,
        CheckpointError,
        JamrheoIOError,
        EnginePanicError,
    ):
        assert issubclass(cls, JamrheoError)
    assert issubclass(JamrheoError, Exception)
    assert issubclass(InvalidParameterError, ValueError) and issubclass(InvalidStateError, ValueError)
    assert issubclass(JamrheoIOError, OSError)
    assert not issubclass(SimulationError, ValueError)


def test_arrays_shapes_and_dtypes(make_sim) -> None:
    sim = make_sim()
    sim.run(300)
    n = sim.n
    assert n == 200 and sim.step == 300
    for a in (sim.positions, sim.velocities, sim.spins, sim.forces, sim.torques):
        assert a.shape == (n, 3) and a.dtype == np.float64 and a.flags.c_contiguous
    assert sim.diameters.shape == (n,) and np.all(sim.diameters == 1.0)
    assert sim.masses.shape == (n,) and np.allclose(sim.masses, np.pi / 6)
    box = sim.box
    assert box.shape == (3,) and np.all((sim.positions >= 0) & (sim.positions < box))
    assert sim.volume_fraction == pytest.approx(0.55)
    assert 0.0 <= sim.offset < box[0]
    assert sim.strain == pytest.approx(300 * sim.dt * 1e-2)
    assert sim.dt == pytest.approx(sim.t_c / 50)
    assert sim.shear_rate == 1e-2

    c = sim.contacts
    m = c["i"].size
    assert m > 0 and c["i"].dtype == np.uint32 and c["j"].dtype == np.uint32
    assert np.all(c["i"] < c["j"]) and np.all(c["j"] < n)
    assert c["delta"].shape == (m,) and np.all(c["delta"] > 0)
    assert c["normal"].shape == (m, 3) and np.allclose(np.linalg.norm(c["normal"], axis=1), 1.0)
    assert c["history"].shape == (m, 3)

    s = sim.samples
    assert sim.n_samples == 6
    for k in (
        "strain",
        "time",
        "p",
        "tau",
        "z",
        "mean_overlap",
        "max_overlap",
        "ke_fluct",
        "ke_rot",
        "dissipation",
        "power_input",
    ):
        assert s[k].shape == (6,) and s[k].dtype == np.float64, k
    assert s["step"].tolist() == [50, 100, 150, 200, 250, 300]
    assert s["stress"].shape == (6, 3, 3) and s["kinetic_stress"].shape == (6, 3, 3)
    st = s["stress"]
    np.testing.assert_allclose(s["p"], np.trace(st, axis1=1, axis2=2) / 3, rtol=1e-12)
    np.testing.assert_allclose(s["tau"], -(st[:, 0, 2] + st[:, 2, 0]) / 2, rtol=1e-12)
    np.testing.assert_allclose(s["z"], 2 * s["n_contacts"] / n)

    t = sim.stage_times
    assert set(t) == {"neighbors", "forces", "integrate", "observe"} and all(v >= 0 for v in t.values())
    assert sim.neighbor_rebuilds >= 1 and sim.neighbor_pairs > m
    assert sim.momentum().shape == (3,) and sim.total_energy() > 0
    taken = sim.take_samples()
    assert taken["p"].size == 6 and sim.n_samples == 0
    assert "n=200" in repr(sim)


def test_config_and_material(make_sim) -> None:
    sim = make_sim(mu=0.3, restitution=0.8, contact="hertz")
    c = sim.config
    assert set(c) == set(_core.CONFIG_KEYS)
    assert (c["mu"], c["restitution"], c["gamma_n"], c["contact"], c["n"]) == (0.3, 0.8, None, "hertz", 200)
    m = sim.material
    assert m["restitution"] == pytest.approx(0.8, abs=1e-3) and m["t_c"] == sim.t_c
    assert _core.validate_config(**c) == m
    d = _core.default_config()
    assert (d["n"], d["phi"], d["mu"], d["shear_rate"], d["restitution"], d["contact"]) == (
        2000,
        0.6,
        0.5,
        1e-3,
        0.7,
        "hooke",
    )
    g = make_sim(gamma_n=0.3).config
    assert g["gamma_n"] == 0.3 and g["restitution"] is None


def test_from_state_copies_and_validates(make_sim) -> None:
    a = make_sim()
    a.run(100)
    x, v, w, d = a.positions, a.velocities, a.spins, a.diameters
    b = Simulation.from_state(a.box, x, v, w, d, shear_rate=1e-2, phi=0.55)
    x[:] = -1.0  # the engine holds its own copy
    assert np.array_equal(b.positions, a.positions) and b.n == a.n
    with pytest.raises(InvalidStateError) as e:
        Simulation.from_state(a.box, a.positions, a.velocities[:-1], w, d)
    assert e.value.parameter == "velocities"
    bad = a.positions
    bad[3, 1] = np.nan
    with pytest.raises(InvalidStateError, match="positions"):
        Simulation.from_state(a.box, bad, v, w, d)
    with pytest.raises(InvalidStateError, match="diameters"):
        Simulation.from_state(a.box, a.positions, v, w, -d)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        Simulation.from_state(a.box, a.positions[:, :2], v, w, d)


def _assert_same_state(a: Simulation, b: Simulation) -> None:
    assert a.step == b.step and a.strain == b.strain and a.offset == b.offset
    for k in ("positions", "velocities", "spins", "forces", "torques"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    sa, sb = a.samples, b.samples
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k


def test_checkpoint_continuation_is_bitwise(make_sim, tmp_path: Path) -> None:
    a = make_sim()
    a.run(2000)
    blob = a.checkpoint_bytes()
    path = tmp_path / "state.ckpt"
    a.save_checkpoint(path)
    a.run(1000)
    from_bytes = Simulation.from_checkpoint_bytes(blob)
    from_file = Simulation.load_checkpoint(str(path))
    from_pickle = pickle.loads(pickle.dumps(Simulation.from_checkpoint_bytes(blob)))
    for b in (from_bytes, from_file, from_pickle):
        assert b.step == 2000
        b.run(1000)
        _assert_same_state(a, b)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"phi": 0.9}, "phi"),
        ({"mu": -1.0}, "mu"),
        ({"restitution": 0.0}, "restitution"),
        ({"restitution": 1.5}, "restitution"),
        ({"kn": 0.0}, "kn"),
        ({"density": -1.0}, "density"),
        ({"n": 10}, "n"),
        ({"dt_over_tc": 0.5}, "dt_over_tc"),
        ({"shear_rate": float("nan")}, "shear_rate"),
        ({"contact": "rubber"}, "contact"),
        ({"n": -5}, "n"),
        ({"restitution": 0.5, "gamma_n": 0.1}, "gamma_n"),
        ({"gamma_n": 10.0}, "gamma_n"),
    ],
)
def test_invalid_parameters(kwargs: dict, parameter: str) -> None:
    with pytest.raises(InvalidParameterError) as e:
        Simulation(**{"n": 200, **kwargs})
    err = e.value
    assert isinstance(err, ValueError) and isinstance(err, JamrheoError)
    assert err.parameter == parameter
    assert f"`{parameter}`" in str(err) and err.reason in str(err)


def test_bad_types_are_type_errors() -> None:
    with pytest.raises(TypeError, match="phi"):
        Simulation(phi="dense")
    with pytest.raises(TypeError, match="n"):
        Simulation(n=2.5)
    with pytest.raises(TypeError, match="unexpected keyword argument `rate`"):
        Simulation(rate=1e-3)


def test_checkpoint_errors(make_sim, tmp_path: Path) -> None:
    blob = make_sim().checkpoint_bytes()
    corrupted = bytearray(blob)
    corrupted[len(blob) // 2] ^= 0xFF
    cases = {
        "corrupted": bytes(corrupted),
        "truncated": blob[: len(blob) // 3],
        "header only": blob[:10],
        "foreign": b"\x89PNG\r\n\x1a\n" + bytes(200),
        "empty": b"",
    }
    for name, data in cases.items():
        with pytest.raises(CheckpointError):
            Simulation.from_checkpoint_bytes(data)
        p = tmp_path / f"{name}.ckpt"
        p.write_bytes(data)
        with pytest.raises(CheckpointError):
            Simulation.load_checkpoint(p)
    with pytest.raises(JamrheoIOError, match="missing.ckpt") as e:
        Simulation.load_checkpoint(tmp_path / "missing.ckpt")
    assert isinstance(e.value, OSError)
    with pytest.raises(JamrheoIOError):
        make_sim().save_checkpoint(tmp_path / "no" / "such" / "dir.ckpt")


def _pair(gap: float, speed: float, **kw) -> Simulation:
    """Two spheres on the x axis of a 4^3 box, approaching at +-speed."""
    x = np.array([[1.5, 2.0, 2.0], [2.5 + gap, 2.0, 2.0]])
    v = np.array([[speed, 0.0, 0.0], [-speed, 0.0, 0.0]])
    return Simulation.from_state(np.full(3, 4.0), x, v, np.zeros((2, 3)), np.ones(2), **kw)


def test_blow_up_raises_simulation_error_with_step() -> None:
    sim = _pair(0.2, 1.0)  # impact at 2 d/t_c-ish: the overlap passes max_overlap = 0.3
    with pytest.raises(SimulationError) as e:
        sim.run(1000)
    err = e.value
    assert not isinstance(err, ValueError)
    assert err.step > 0 and f"step {err.step}" in str(err) and "max_overlap" in err.cause
    assert abs(sim.step - err.step) <= 1  # state kept at the failing step
    with pytest.raises(SimulationError) as e0:
        _pair(-0.6, 0.0)  # 60 % overlap from the start
    assert e0.value.step == 0
    gentle = _pair(0.2, 0.05)  # the same collision, slowly: fine
    gentle.run(1000)


def test_threads_do_not_change_the_answer() -> None:
    kw = {"n": 1000, "phi": 0.6, "shear_rate": 1e-2, "sample_interval": 25, "seed": 5}
    one, two = Simulation(threads=1, **kw), Simulation(threads=2, **kw)
    one.run(400)
    two.run(400)
    _assert_same_state(one, two)


def test_run_releases_the_gil(make_sim) -> None:
    sim = make_sim()
    t = threading.Thread(target=sim.run, args=(20_000,))
    ticks = 0
    t.start()
    while t.is_alive():
        ticks += 1
        time.sleep(0.001)
    t.join()
    assert sim.step == 20_000 and ticks > 20


def test_ctrl_c_stops_at_a_step_boundary(make_sim) -> None:
    sim = make_sim()
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        sim.run(10**8)
    assert time.perf_counter() - t0 < 5
    timer.join()
    assert 0 < sim.step < 10**8
    assert sim.n_samples == sim.step // 50
    step = sim.step
    sim.run(10)
    assert sim.step == step + 10


def test_engine_panic_is_an_exception() -> None:
    with pytest.raises(EnginePanicError, match="boom"):
        _core._panic_for_testing("boom")
    assert Simulation(n=200, phi=0.5).n == 200  # interpreter and engine still fine


def test_negative_step_count_is_refused_by_name(make_sim):
    sim = make_sim()
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        sim.run(-5)
    assert err.value.parameter == "steps"
    assert sim.step == 0
