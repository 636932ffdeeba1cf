"""Sweeps on a real Dask cluster: a scheduler and two workers on 127.0.0.1, one worker SIGKILLed mid-point.

The workers run without a nanny: a nanny would restart the process it watches, whereas a
cluster that loses a job loses the whole worker, which is what is killed here.  Every daemon
is started through a small launcher that asks Linux to SIGKILL it when this test process dies,
so nothing outlives a crashed or killed pytest; the fixture terminates them in any case.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from jamrheo import runstate, sweep  # noqa: E402
from jamrheo.catalog import Catalog  # noqa: E402

#: Points of about two seconds each on this machine (n = 200, 10 chunks, a checkpoint at every
#: chunk end): long enough to be killed in flight, short enough for the whole test to take ~30 s.
RUN = {"max_strain": 2.5, "min_strain": 2.5, "rel_err": 0.5, "chunk_strain": 0.25}
GRID = {"phi": [0.50, 0.56], "rate": [4e-3], "mu": [0.5], "n": 200, "seed": [3, 4]}
START_S = 60.0  # for the scheduler and the workers to come up
SWEEP_S = 180.0  # for a sweep to finish

# Runs ARGV (the rest of the command line) with PR_SET_PDEATHSIG = SIGKILL: it dies with this process.
_LAUNCH = (
    "import ctypes, os, sys; ctypes.CDLL(None).prctl(1, 9); os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"
)


def _points() -> list[sweep.Point]:
    return sweep.grid(GRID["phi"], GRID["rate"], mu=GRID["mu"], n=GRID["n"], seed=GRID["seed"])


def _numbers(rows: list[dict]) -> dict[str, tuple]:
    """key -> (p, tau, z as exact hex floats, steps)."""
    return {r["key"]: (r["p"].hex(), r["tau"].hex(), r["z"].hex(), r["steps"]) for r in rows}


def _daemon(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as fh:
        return subprocess.Popen(
            [sys.executable, "-c", _LAUNCH, *args], stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT
        )


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    """Terminate the workers, then the scheduler (a worker told to stop as its scheduler goes may hang)."""
    for group in (procs[1:], procs[:1]):
        for p in group:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 10.0
        for p in group:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10.0)


def _logs(folder: Path) -> str:
    return "\n".join(f"--- {f.name}\n{f.read_text(errors='replace')[-3000:]}" for f in sorted(folder.glob("*.log")))


class Cluster:
    def __init__(self, address: str, workers: dict[str, subprocess.Popen[bytes]], logs: Path) -> None:
        self.address = address
        self.workers = workers  # worker name -> its process (no nanny: the worker itself)
        self.logs = logs


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    logs = tmp_path / "logs"
    logs.mkdir()
    info = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    try:
        sched = _daemon(
            ["-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(info), "--idle-timeout", "300s"],
            logs / "scheduler.log",
        )
        procs.append(sched)
        deadline = time.monotonic() + START_S
        address = None
        while address is None:
            assert sched.poll() is None, "the scheduler died:\n" + _logs(logs)
            assert time.monotonic() < deadline, "no scheduler file:\n" + _logs(logs)
            try:
                address = json.loads(info.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        workers = {}
        for name in ("w0", "w1"):
            workers[name] = _daemon(
                ["-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--no-nanny"]
                + ["--no-dashboard", "--name", name, "--death-timeout", "60s"]
                + ["--local-directory", str(tmp_path / name)],
                logs / f"{name}.log",
            )
            procs.append(workers[name])
        yield Cluster(address, workers, logs)
    finally:
        _stop(procs)


_SWEEP = textwrap.dedent("""
    import json, sys
    from jamrheo import sweep
    g = {grid!r}
    pts = sweep.grid(g["phi"], g["rate"], mu=g["mu"], n=g["n"], seed=g["seed"])
    rows = sweep.run_sweep(pts, sys.argv[1], scheduler=sys.argv[2], checkpoint_every_s=0.0, **{run!r})
    print(json.dumps([r["key"] for r in rows]))
""")


def _in_flight(work: Path) -> list[Path]:
    """Point folders with a run checkpoint and no result: points being computed now."""
    if not work.is_dir():
        return []
    return [f for f in work.iterdir() if (f / "run.ckpt").exists() and not (f / "result.json").exists()]


def test_worker_killed_mid_point_loses_nothing_and_changes_no_bit(tmp_path: Path, cluster: Cluster) -> None:
    from distributed import Client

    ref_out = tmp_path / "ref.sqlite"
    ref_rows = sweep.run_sweep(_points(), ref_out, workers=2, **RUN)  # the local pool
    assert len(ref_rows) == 4 and all(r["status"] == "done" for r in ref_rows)

    out = tmp_path / "runs.sqlite"
    work = sweep.work_folder(out)
    client = Client(cluster.address, timeout="30s")  # our own view of the cluster, to find who runs what
    proc = None
    try:
        client.wait_for_workers(2, timeout=START_S)
        pid = {addr: cluster.workers[w["name"]].pid for addr, w in client.scheduler_info()["workers"].items()}
        assert sorted(client.run(os.getpid).items()) == sorted(pid.items())  # no nanny: these are the workers

        script = _SWEEP.format(grid=GRID, run=RUN)
        proc = subprocess.Popen(
            [sys.executable, "-c", script, str(out), cluster.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        victim, steps_done = None, 0
        deadline = time.monotonic() + SWEEP_S
        while victim is None and proc.poll() is None and time.monotonic() < deadline:
            for folder in _in_flight(work):
                key = f"jamrheo-point-{folder.name}"
                where = [addr for addr, keys in client.processing().items() if key in keys]
                try:
                    steps_done = runstate.load(folder / "run.ckpt")[0].steps
                except Exception:  # noqa: BLE001 -- finished (and removed) meanwhile: try another
                    continue
                if len(where) == 1 and steps_done > 0:
                    victim = where[0]
                    os.kill(pid[victim], signal.SIGKILL)
                    break
            time.sleep(0.02)
        assert victim is not None, "no point was seen in flight"
        name = next(n for n, p in cluster.workers.items() if p.pid == pid[victim])
        assert cluster.workers[name].wait(timeout=10.0) == -signal.SIGKILL
        print(f"killed worker {name} mid-point, its checkpoint at step {steps_done}")
        stdout, stderr = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        assert proc.returncode == 0, stderr.decode() + _logs(cluster.logs)
        assert len(client.scheduler_info()["workers"]) == 1  # the survivor finished the sweep
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10.0)
        client.close()

    recorded = json.loads(stdout.decode().strip().splitlines()[-1])
    assert sorted(recorded) == sorted(set(recorded)) and len(recorded) == 4  # each point recorded exactly once
    with Catalog(out) as cat, Catalog(ref_out) as ref:
        assert cat.counts() == {"queued": 0, "running": 0, "done": 4, "failed": 0}
        rows = cat.rows()
        assert _numbers(rows) == _numbers(ref.rows())  # the killed point too: bit for bit
        for key in _numbers(rows):
            a, b = cat.series(key), ref.series(key)
            assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    db = sqlite3.connect(out)
    assert db.execute("SELECT COUNT(*), COUNT(DISTINCT point_id) FROM series").fetchone() == (4, 4)
    db.close()
    assert not work.exists()  # every point folder removed once recorded


def test_scheduler_without_distributed_says_what_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from jamrheo.cli import main

    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    out = tmp_path / "runs.sqlite"
    with pytest.raises(ImportError, match=r'pip install "jamrheo\[dask\]"'):
        sweep.run_sweep(_points()[:1], out, scheduler="tcp://127.0.0.1:9", **RUN)
    with Catalog(out) as cat:
        assert cat.counts()["queued"] == 1  # nothing was started
    rc = main(
        ["sweep", "--phi", "0.5", "--rate", "4e-3", "--n", "200", "--scheduler", "tcp://127.0.0.1:9"]
        + ["--strain", "0.5", "--out", str(tmp_path / "cli.sqlite"), "--no-progress"]
    )
    err = capsys.readouterr().err
    assert rc != 0 and "distributed" in err and 'pip install "jamrheo[dask]"' in err


def test_a_worker_that_cannot_see_the_sweep_folder_runs_the_point_in_its_own(tmp_path: Path) -> None:
    import tempfile
    import warnings

    import jamrheo
    from jamrheo.sweep.cluster import _task
    from jamrheo.sweep.local import prepare_folder

    point = sweep.grid(0.56, 2e-2, n=200, seed=3, max_strain=1.0, min_strain=1.0, rel_err=0.5)[0]
    spec = json.loads((prepare_folder(tmp_path / "client.work", point, 0.0) / "point.json").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
        want = jamrheo.shear(point.config, control=point.control)
    private = Path(tempfile.gettempdir()) / "jamrheo-sweep"
    ours = not private.exists()
    # the client's path does not exist on the worker (creatable there, or not: /proc refuses)
    for folder in (tmp_path / "elsewhere" / "runs.sqlite.work" / point.key, Path("/proc/jamrheo") / point.key):
        rec = _task(str(folder), spec)
        assert rec["ok"], rec
        got = rec["result"]
        assert (got["p"], got["tau"], got["z"], got["steps"]) == (want.p, want.tau, want.z, want.steps)
        assert not folder.exists() and not (private / point.key).exists()
    if ours:
        private.rmdir()  # empty: the point's folder was removed
