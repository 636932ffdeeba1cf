"""Particle snapshots: extended-XYZ frames read back with ASE, against the engine's own state.

Frames must hold exactly what the engine holds (positions, velocities, spins, radii and the
Lees-Edwards cell), never change a run, come out byte for byte the same from identical runs,
from a run killed and resumed, from the command line and from a sweep's worker.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import jamrheo
from jamrheo import runstate, sweep
from jamrheo.cli import main

ase_io = pytest.importorskip("ase.io")

#: The run every frame here comes from (1 strain, 3091 steps, a frame every 0.25).
RUN = {"n": 200, "phi": 0.55, "rate": 1e-2, "max_strain": 1.0, "min_strain": 1.0, "rel_err": 0.5}
EVERY = 0.25


def _shear(**kw) -> jamrheo.ShearResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jamrheo.NotSteadyWarning)  # 1 strain is not a steady state
        return jamrheo.shear(**kw)


def _step_of(frame: Path) -> int:
    """The engine step in a frame's header."""
    return int(re.search(r" step=(\d+) ", frame.read_text().splitlines()[1]).group(1))


def _frames(folder: Path) -> dict[str, bytes]:
    return {f.name: f.read_bytes() for f in sorted(folder.glob("frame_*.xyz"))}


@pytest.fixture(scope="module")
def framed(tmp_path_factory: pytest.TempPathFactory) -> tuple[jamrheo.ShearResult, Path]:
    folder = tmp_path_factory.mktemp("frames")
    return _shear(**RUN, snapshots=folder, snapshot_every=EVERY), folder


def test_frames_hold_the_engine_state_in_the_sheared_cell(framed) -> None:
    res, folder = framed
    names = [f"frame_{k:06d}.xyz" for k in range(5)]
    assert list(_frames(folder)) == names  # strain 0, 0.25, ..., 1
    # the same trajectory stepped by hand, stopping at every frame
    sim = jamrheo.Simulation(**jamrheo.ShearConfig(n=200, phi=0.55, rate=1e-2).engine_kwargs())
    step_strain = abs(sim.shear_rate) * sim.dt
    for k, name in enumerate(names):
        atoms = ase_io.read(folder / name, format="extxyz")
        info = atoms.info
        sim.run(int(info["step"]) - sim.step)
        assert sim.step == info["step"]
        assert abs(info["strain"] - k * EVERY) <= step_strain  # the frame is at its strain, to a step
        assert info["strain"] == sim.strain and info["time"] == sim.time and info["le_offset"] == sim.offset
        assert len(atoms) == sim.n == 200
        assert np.array_equal(atoms.positions, sim.positions)  # bit for bit (repr round-trips)
        assert np.array_equal(atoms.arrays["velo"], sim.velocities)  # OVITO's Velocity
        assert np.array_equal(atoms.arrays["omega"], sim.spins)  # OVITO's Angular Velocity
        assert np.array_equal(atoms.arrays["radius"], 0.5 * sim.diameters)
        lx, ly, lz = sim.box
        off = info["le_offset"]
        assert np.array_equal(atoms.cell[:], [[lx, 0, 0], [0, ly, 0], [off, 0, lz]])  # Lees-Edwards cell
        assert math.isclose(off, (info["strain"] * lz) % lx, abs_tol=1e-9)  # the image above is strain L_z ahead
        assert atoms.pbc.tolist() == [True, True, True]
    assert sim.step == res.steps  # the last frame is the final state
    assert info["strain"] == pytest.approx(1.0, abs=step_strain) and np.any(atoms.arrays["velo"] != 0)


def test_polydisperse_radii_are_half_the_diameters(tmp_path: Path) -> None:
    from jamrheo.snapshots import write_frame

    sim = jamrheo.Simulation(n=200, phi=0.55, shear_rate=1e-2, polydispersity=0.2, seed=4)
    sim.run(100)
    atoms = ase_io.read(write_frame(tmp_path, 7, sim), format="extxyz")
    assert (tmp_path / "frame_000007.xyz").exists()
    assert np.unique(sim.diameters).size > 100 and np.array_equal(atoms.arrays["radius"], sim.diameters / 2)


def test_frames_never_change_the_result_and_identical_runs_write_identical_bytes(framed, tmp_path: Path) -> None:
    res, folder = framed
    plain = _shear(**RUN)
    assert (plain.p.hex(), plain.tau.hex(), plain.z.hex(), plain.steps) == (
        res.p.hex(),
        res.tau.hex(),
        res.z.hex(),
        res.steps,
    )
    assert all(np.array_equal(plain.series[k], res.series[k]) for k in ("strain", "p", "tau", "z"))
    again = _shear(**RUN, snapshots=tmp_path, snapshot_every=EVERY)
    assert again.p.hex() == res.p.hex() and _frames(tmp_path) == _frames(folder)


_KILLED = textwrap.dedent("""
    import sys, warnings
    import jamrheo
    warnings.simplefilter("ignore")
    jamrheo.shear(**{run!r}, checkpoint=sys.argv[1], checkpoint_every_s=0.0, snapshots=sys.argv[2],
                  snapshot_every={every!r})
""")


def test_a_run_killed_and_resumed_rewrites_the_same_frames(tmp_path: Path) -> None:
    # long enough to be killed mid-chunk: 3 strain at a low rate, checkpoints at chunk ends, frames in between
    run = {"n": 200, "phi": 0.55, "rate": 2e-3, "max_strain": 3.0, "min_strain": 3.0, "rel_err": 0.5}
    run["chunk_strain"], every = 0.5, 0.1
    ref_dir, dir_ = tmp_path / "ref", tmp_path / "killed"
    ref_dir.mkdir()
    dir_.mkdir()
    ref = _shear(**run, snapshots=ref_dir, snapshot_every=every)
    ckpt = tmp_path / "run.ckpt"
    chunk = jamrheo.Simulation(**jamrheo.ShearConfig(n=200, phi=0.55, rate=2e-3).engine_kwargs()).steps_for_strain(0.5)
    proc = subprocess.Popen([sys.executable, "-c", _KILLED.format(run=run, every=every), str(ckpt), str(dir_)])
    try:
        deadline = time.monotonic() + 120.0
        killed_at: int | None = None
        while killed_at is None and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
            try:
                saved = runstate.load(ckpt)[0].steps
            except jamrheo.CheckpointError:
                continue
            # two chunks saved, and a frame of the third written: killed mid-chunk, past its checkpoint
            if saved >= 2 * chunk and any(_step_of(f) > saved for f in dir_.glob("frame_*.xyz")):
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = saved
        proc.wait(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30.0)
    assert killed_at is not None and proc.returncode == -signal.SIGKILL, "the run was not caught mid-way"
    killed_at = runstate.load(ckpt)[0].steps  # the checkpoint it left (it may have saved once more)
    # a file replaced atomically has a new inode (the new file exists before the rename)
    before = {f.name: (f.stat().st_ino, _step_of(f)) for f in dir_.glob("frame_*.xyz")}
    assert 0 < len(before) < len(_frames(ref_dir))
    res = _shear(resume=ckpt, checkpoint=ckpt, snapshots=dir_, snapshot_every=every)
    assert (res.p.hex(), res.tau.hex(), res.steps) == (ref.p.hex(), ref.tau.hex(), ref.steps)
    assert _frames(dir_) == _frames(ref_dir)  # every frame, the rewritten ones included, byte for byte
    rewritten = {n for n, (ino, _) in before.items() if (dir_ / n).stat().st_ino != ino}
    # exactly the frames from the checkpoint on were written again, the same; those before it were kept
    assert rewritten == {n for n, (_, step) in before.items() if step >= killed_at} != set()


def test_cli_run_writes_frames(framed, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, folder = framed
    args = ["run", "--n", "200", "--phi", "0.55", "--rate", "1e-2", "--strain", "1", "--min-strain", "1"]
    args += ["--rel-err", "0.5", "--no-progress"]
    assert main([*args, "--snapshots", str(tmp_path), "--snapshot-every", "0.5"]) == 0
    got = _frames(tmp_path)
    want = _frames(folder)
    assert got == {f"frame_{k:06d}.xyz": want[f"frame_{2 * k:06d}.xyz"] for k in range(3)}  # strain 0, 0.5, 1
    capsys.readouterr()
    assert main([*args, "--snapshots", str(tmp_path / "missing"), "--snapshot-every", "0.5"]) != 0
    assert "`snapshots`" in capsys.readouterr().err
    assert main([*args, "--snapshot-every", "0.5"]) != 0
    assert "`snapshots`" in capsys.readouterr().err


def test_sweep_points_write_frames_per_point(framed, tmp_path: Path) -> None:
    _, folder = framed
    point = sweep.grid(0.55, 1e-2, n=200, seed=1, max_strain=1.0, min_strain=1.0, rel_err=0.5)[0]
    snaps = tmp_path / "frames"
    snaps.mkdir()
    point = sweep.Point(point.config, point.control, sweep.Snapshots(str(snaps), EVERY))
    rows = sweep.run_sweep([point], tmp_path / "runs.sqlite")
    assert [r["status"] for r in rows] == ["done"]
    assert _frames(snaps / point.key) == _frames(folder)  # a worker process writes the same bytes


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"snapshots": "missing", "snapshot_every": EVERY}, "snapshots"),
        ({"snapshot_every": EVERY}, "snapshots"),
        ({"snapshots": "."}, "snapshot_every"),
        ({"snapshots": ".", "snapshot_every": 0.0}, "snapshot_every"),
        ({"snapshots": ".", "snapshot_every": -0.25}, "snapshot_every"),
        ({"snapshots": ".", "snapshot_every": math.nan}, "snapshot_every"),
        ({"snapshots": ".", "snapshot_every": math.inf}, "snapshot_every"),
        ({"snapshots": ".", "snapshot_every": 1e-9}, "snapshot_every"),  # less than a time step
    ],
)
def test_refusals_name_the_parameter(tmp_path: Path, kw: dict, name: str) -> None:
    kw = {k: (str(tmp_path / v) if k == "snapshots" else v) for k, v in kw.items()}
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        _shear(**RUN, **kw)
    assert err.value.parameter == name and f"`{name}`" in str(err.value)
    assert list(tmp_path.iterdir()) == []  # nothing written, no folder made
