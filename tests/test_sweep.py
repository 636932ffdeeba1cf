"""Sweeps: points and their identity, plans, the catalog and the CSV, crash safety with real kills."""

from __future__ import annotations

import csv
import json
import math
import os
import random
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import jamrheo
from jamrheo import sweep
from jamrheo.catalog import Catalog, CatalogError
from jamrheo.sweep.plan import PlanError, parse_plan

FAST = {"max_strain": 1.0, "min_strain": 0.5, "rel_err": 0.5}
#: Points long enough (a few seconds) to be killed in flight, checkpointed every chunk.
#: (a few seconds each even on a fast, idle machine: the kill tests need points still in flight)
SLOW = {"max_strain": 6.0, "min_strain": 6.0, "rel_err": 0.5, "chunk_strain": 0.25}


def _points(seeds=(3,)):
    return sweep.grid([0.50, 0.56], [2e-2], mu=[0.5], n=200, seed=list(seeds))


def _by_point(rows):
    return {(r["phi"], r["seed"]): (r["p"], r["tau"], r["steps"], r["z"]) for r in rows}


# -- points and plans -------------------------------------------------------------------------


def test_grid_orders_validates_and_keys_identify_measurements():
    pts = sweep.grid([0.5, 0.6], [1e-3, 1e-2], mu=[0.0, 0.5], n=300, seed=[1, 2])
    assert len(pts) == 16
    assert pts[0].config.rate == 1e-2  # cheapest first
    assert len({p.key for p in pts}) == 16
    a = sweep.grid(0.5, 1e-2, n=300)[0]
    assert a.key == sweep.Point(jamrheo.ShearConfig(phi=0.5, rate=1e-2, n=300)).key
    assert a.key == sweep.grid(0.5, 1e-2, n=300, threads=2)[0].key  # threads never change the bits
    assert a.key != sweep.grid(0.5, 1e-2, n=300, max_strain=5.0)[0].key  # run control is identity
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        sweep.grid([0.5, 0.9], [1e-2])
    assert err.value.parameter == "phi"


def test_run_settings_are_validated_before_anything_runs(tmp_path):
    out = tmp_path / "s.csv"
    for bad, name in (({"rel_err": 0.0}, "rel_err"), ({"max_strain": -1.0}, "max_strain")):
        with pytest.raises(jamrheo.InvalidParameterError) as err:
            sweep.run_sweep(_points(), out, **bad)
        assert err.value.parameter == name
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        sweep.run_sweep([{"phi": 0.5, "rate": 0.0, "n": 200}], out)
    assert err.value.parameter == "rate"
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        sweep.run_sweep(_points(), tmp_path / "no" / "such" / "x.csv")
    assert err.value.parameter == "out"
    assert not (tmp_path / "no").exists()  # a missing folder is not created
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        sweep.run_sweep(_points(), tmp_path / "x.txt")
    assert err.value.parameter == "out"
    assert not out.exists()


def test_plan_axes_points_and_errors_with_lines():
    pts = parse_plan(
        textwrap.dedent("""
        [config]
        n = 200
        [run]
        rel_err = 0.1
        [[grid]]
        phi = [0.5, 0.55]
        rate = [1e-3, 1e-2]
        seed = [1, 2]
        max_strain = 4
        [[point]]
        phi = 0.6
        rate = 1e-4
        mu = 0.1
        contact = "hertz"
    """)
    )
    assert len(pts) == 9
    assert pts[0].config.rate == 1e-2 and pts[0].control.max_strain == 4 and pts[0].control.rel_err == 0.1
    last = pts[-1]
    assert (last.config.contact, last.config.mu, last.config.n, last.control.max_strain) == ("hertz", 0.1, 200, 20.0)
    bad = "[[grid]]\nphi = [0.5]\nrate = [1e-2]\nfrction = 0.5\n"
    with pytest.raises(PlanError) as err:
        parse_plan(bad, source="p.toml")
    assert err.value.key == "frction" and err.value.line == 4 and "p.toml:4" in str(err.value)
    with pytest.raises(PlanError) as err:
        parse_plan("[run]\nmax_strain = 2\n[[grid]]\nphi = [0.5, 0.95]\nrate = 1e-2\n")
    assert err.value.key == "phi" and err.value.line == 4
    with pytest.raises(PlanError) as err:
        parse_plan("[run]\nrel_err = 2\n[[point]]\nphi = 0.5\n")
    assert err.value.key == "rel_err" and err.value.line == 2
    with pytest.raises(PlanError, match="not valid TOML"):
        parse_plan("[[grid]\nphi = 1")


# -- the catalog ------------------------------------------------------------------------------


def test_catalog_sweep_resumes_adds_only_new_points_and_keeps_series(tmp_path):
    out = tmp_path / "runs.sqlite"
    rows = sweep.run_sweep(_points(), out, **FAST)
    assert len(rows) == 2 and all(r["status"] == "done" for r in rows)
    assert sweep.run_sweep(_points(), out, **FAST) == []  # identical points never run twice
    as_dicts = [{"phi": 0.5, "rate": 2e-2, "mu": 0.5, "n": 200, "seed": 3}]
    assert sweep.run_sweep(as_dicts, out, **FAST) == []  # the same point spelled otherwise
    more = sweep.run_sweep(_points(seeds=(3, 4)), out, **FAST)
    assert sorted(r["seed"] for r in more) == [4, 4]  # only the new replicates ran
    again = sweep.run_sweep(_points(), out, rel_err=0.5, max_strain=1.5, min_strain=0.5)
    assert len(again) == 2  # another strain cap is another measurement
    with Catalog(out) as cat:
        assert cat.counts() == {"queued": 0, "running": 0, "done": 6, "failed": 0}
        cols = cat.columns()
        assert np.all(cols["p"] > 0) and set(cols["max_strain"]) == {1.0, 1.5}
        row = cat.rows()[0]
        assert row["engine_version"] == jamrheo.engine_version() and row["host"] and row["cpu_s"] > 0
        assert row["started_at"] <= row["ended_at"]
        s = cat.series(row["key"])
        assert s["p"].size == s["strain"].size > 10
        # the series re-blocks to the recorded mean
        summary = json.loads(row["summary"])
        steady = s["p"][s["strain"] >= summary["transient_strain"] - 1e-12]
        assert math.isclose(steady.mean(), row["p"], rel_tol=1e-12)
    from jamrheo.sweep.status import status

    st = status(out)
    assert st["counts"]["done"] == 6 and st["sweep_running"] is False and st["core_hours_spent"] > 0
    db = sqlite3.connect(out)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db.close()


def test_catalog_refuses_foreign_damaged_and_newer_files(tmp_path):
    out = tmp_path / "runs.sqlite"
    sweep.run_sweep(_points()[:1], out, **FAST)
    text = tmp_path / "text.sqlite"
    text.write_text("phi,rate\n0.5,0.01\n")
    with pytest.raises(CatalogError, match="not an SQLite file"):
        Catalog(text)
    other = tmp_path / "other.db"
    db = sqlite3.connect(other)
    db.execute("CREATE TABLE t (x)")
    db.commit()
    db.close()
    with pytest.raises(CatalogError, match="not a jamrheo catalog"):
        Catalog(other)
    with pytest.raises(jamrheo.JamrheoError):
        sweep.run_sweep(_points(), other, **FAST)
    newer = tmp_path / "newer.sqlite"
    newer.write_bytes(out.read_bytes())
    db = sqlite3.connect(newer)
    db.execute("PRAGMA user_version = 99")
    db.commit()
    db.close()
    with pytest.raises(CatalogError, match="newer"):
        Catalog(newer)
    cut = tmp_path / "cut.sqlite"
    data = out.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(CatalogError):
        with Catalog(cut) as cat:
            cat.rows(None)
    with pytest.raises(CatalogError, match="no such catalog"):
        Catalog(tmp_path / "missing.sqlite")
    # a creation cut short (an SQLite file with nothing in it yet) is taken as new, not refused
    blank = tmp_path / "blank.sqlite"
    db = sqlite3.connect(blank)
    db.execute("CREATE TABLE t (x)")
    db.execute("DROP TABLE t")
    db.commit()
    db.close()
    assert blank.stat().st_size > 0
    with Catalog(blank, create=True) as cat:
        assert len(cat) == 0


def test_failures_are_recorded_and_retried_on_request(tmp_path):
    out = tmp_path / "runs.sqlite"
    # rate 1 at dt = t_c/50 blows up (overlaps pass the limit within a few steps)
    pts = sweep.grid([0.56], [1.0, 2e-2], n=200, seed=3)
    rows = sweep.run_sweep(pts, out, **FAST)
    bad = [r for r in rows if r["rate"] == 1.0][0]
    assert bad["status"] == "failed" and "SimulationError" in bad["error"]
    assert [r["status"] for r in rows if r["rate"] == 2e-2] == ["done"]
    assert sweep.run_sweep(pts, out, **FAST) == []
    again = sweep.run_sweep(pts, out, retry_failed=True, **FAST)
    assert [r["rate"] for r in again] == [1.0] and again[0]["status"] == "failed"
    with Catalog(out) as cat:
        assert cat.counts()["failed"] == 1 and "SimulationError" in cat.rows("failed")[0]["error"]


def test_the_host_recorded_is_the_machine_that_ran_the_point(tmp_path):
    # A Dask driver marks a point running (with its own host name) when it submits it; the
    # worker's record says where it ran, and that is what the catalog keeps, done or failed.
    import socket

    from jamrheo.sweep.local import prepare_folder
    from jamrheo.sweep.sinks import CatalogSink
    from jamrheo.sweep.worker import run_point

    pts = sweep.grid([0.56], [2e-2, 1.0], n=200, seed=3, **FAST)
    good, bad = sorted(pts, key=lambda pt: pt.config.rate)
    sink = CatalogSink(tmp_path / "runs.sqlite")
    sink.add([good, bad])
    recs = {}
    for pt in (good, bad):
        sink.started(pt)
        recs[pt.key] = run_point(prepare_folder(tmp_path / "work", pt, 0.0))
        assert recs[pt.key]["host"] == socket.gethostname()
    assert recs[good.key]["ok"] and not recs[bad.key]["ok"]  # rate 1 blows up
    sink.finished(good, {**recs[good.key], "host": "node-7"})
    sink.finished(bad, {**recs[bad.key], "host": "node-8"})
    hosts = {r["key"]: (r["status"], r["host"]) for r in sink.cat.rows("done") + sink.cat.rows("failed")}
    assert hosts == {good.key: ("done", "node-7"), bad.key: ("failed", "node-8")}
    # a record without a host (written before workers said) keeps the one marked at the start
    sink.started(good)
    sink.finished(good, {k: v for k, v in recs[good.key].items() if k != "host"})
    assert {r["key"]: r["host"] for r in sink.cat.rows()}[good.key] == socket.gethostname()
    sink.close()


def test_local_pool_and_serial_give_the_same_bits(tmp_path):
    serial = sweep.run_sweep(_points(), tmp_path / "a.sqlite", **FAST)
    pooled = sweep.run_sweep(_points(), tmp_path / "b.sqlite", workers=2, **FAST)
    assert _by_point(serial) == _by_point(pooled)


# -- the CSV (today's format, its defects mended) ---------------------------------------------


def test_csv_sweep_skips_failures_in_analysis_and_repairs_a_torn_line(tmp_path):
    from jamrheo.analysis import table

    out = tmp_path / "s.csv"
    pts = sweep.grid([0.5, 0.56], [1.0, 2e-2], n=200, seed=3)
    rows = sweep.run_sweep(pts, out, **FAST)
    assert sorted(r["status"] for r in rows) == ["done", "done", "failed", "failed"]
    with pytest.warns(UserWarning, match="2 failed"):
        t = table.load_csv(out)
    assert len(t.phi) == 2 and (t.p > 0).all()
    assert sweep.run_sweep(pts, out, **FAST) == []  # failures are not redone unless asked
    # a kill mid-write leaves a torn last line: it is cut, not counted, and the point reruns
    lines = out.read_text().splitlines(keepends=True)
    good = [ln for ln in lines if ",done," in ln]
    failed = [ln for ln in lines if ",failed," in ln]
    out.write_text("".join(lines[:1] + failed + good[:1]) + good[1][: len(good[1]) // 2])
    redo = sweep.run_sweep(pts, out, **FAST)
    assert [r["status"] for r in redo] == ["done"]
    with out.open() as fh:
        recs = list(csv.DictReader(fh))
    assert [r["status"] for r in recs] == ["failed", "failed", "done", "done"]


# -- crash safety, with real kills ------------------------------------------------------------


def _sweep_script(out: Path, seeds: tuple[int, ...]) -> str:
    return textwrap.dedent(f"""
        from jamrheo import sweep
        pts = sweep.grid([0.50, 0.56], [2e-3], mu=[0.5], n=400, seed={list(seeds)})
        sweep.run_sweep(pts, {str(out)!r}, workers=2, checkpoint_every_s=0.0, **{SLOW!r})
    """)


def _workers_of(folder: Path) -> list[int]:
    return [pid for pid, _ in _worker_folders(folder)]


def _worker_folders(folder: Path) -> list[tuple[int, Path]]:
    """(pid, point folder) of the live workers of the sweep whose work folder is ``folder``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"jamrheo.sweep.worker" in cmd:
            mine = [c for c in cmd if str(folder).encode() in c]
            if mine:
                out.append((int(d.name), Path(mine[0].decode())))
    return out


def _reference(tmp_path: Path, seeds: tuple[int, ...]) -> dict:
    return _by_point(
        sweep.run_sweep(
            sweep.grid([0.50, 0.56], [2e-3], mu=[0.5], n=400, seed=list(seeds)),
            tmp_path / "ref.sqlite",
            workers=2,
            **SLOW,
        )
    )


def test_sigkill_of_the_sweep_at_random_moments_loses_nothing(tmp_path):
    seeds = (3, 4)
    ref = _reference(tmp_path, seeds)
    out = tmp_path / "runs.sqlite"
    work = sweep.work_folder(out)
    rng = random.Random(11)
    kills = 0
    for _ in range(5):
        proc = subprocess.Popen([sys.executable, "-c", _sweep_script(out, seeds)])
        time.sleep(rng.uniform(0.5, 4.0))
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        deadline = time.monotonic() + 10
        while _workers_of(work) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _workers_of(work) == []  # the workers died with the sweep
        if out.exists():  # (a kill during start-up may come before the catalog exists)
            with Catalog(out, create=True) as cat:  # never corrupt, never a duplicate
                assert len(cat) in (0, 4) and len({r["key"] for r in cat}) == len(cat)
    assert kills >= 2
    subprocess.run([sys.executable, "-c", _sweep_script(out, seeds)], check=True, timeout=300)
    with Catalog(out) as cat:
        assert cat.counts()["done"] == 4
        assert _by_point(cat.rows()) == ref  # killed and resumed: the same bits
        assert max(r["attempts"] for r in cat.rows()) >= 2
    assert not work.exists()


def test_sigkill_of_workers_mid_point_resumes_them_bitwise(tmp_path):
    seeds = (5,)
    ref = _reference(tmp_path, seeds)
    out = tmp_path / "runs.sqlite"
    work = sweep.work_folder(out)
    proc = subprocess.Popen([sys.executable, "-c", _sweep_script(out, seeds)])
    rng = random.Random(5)
    killed = 0
    try:
        while proc.poll() is None and killed < 2:
            time.sleep(0.1)
            # a worker in flight: it has checkpointed and not yet finished
            live = [
                (pid, f)
                for pid, f in _worker_folders(work)
                if (f / "run.ckpt").exists() and not (f / "result.json").exists()
            ]
            if live:
                time.sleep(rng.uniform(0.0, 0.2))
                try:
                    os.kill(rng.choice(live)[0], signal.SIGKILL)
                    killed += 1
                except ProcessLookupError:
                    continue
                time.sleep(1.0)  # let the pool start it again
        proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and killed >= 1
    with Catalog(out) as cat:
        rows = cat.rows()
        assert cat.counts()["done"] == 2 and _by_point(rows) == ref
        assert max(r["attempts"] for r in rows) >= 2


def test_second_catalog_in_a_process_keeps_the_wal_alive(tmp_path):
    """Two catalogs open in one process (a sweep's sink and its reader), then another process's
    reader closes: the WAL must survive and the first process's later writes must be seen.
    (Opening the database file with a descriptor of our own and closing it dropped this process's
    locks, so the other reader took itself for the last user and deleted the live WAL.)"""
    import subprocess
    import sys

    db = tmp_path / "runs.sqlite"
    pts = _points()
    with Catalog(db, create=True) as cat:
        cat.add(pts[:1])
    reader = Catalog(db)
    sink = Catalog(db, create=True)
    try:
        probe = f"import sqlite3; c = sqlite3.connect({str(db)!r}); c.execute('SELECT COUNT(*) FROM points'); c.close()"
        subprocess.run([sys.executable, "-c", probe], check=True)
        assert db.with_name(db.name + "-wal").exists()
        sink.add(pts[1:2])
        count = "import sqlite3; print(sqlite3.connect({!r}).execute('SELECT COUNT(*) FROM points').fetchone()[0])"
        out = subprocess.run([sys.executable, "-c", count.format(str(db))], capture_output=True, text=True, check=True)
        assert out.stdout.strip() == "2"
        assert len(reader.rows(None)) == 2
    finally:
        sink.close()
        reader.close()
