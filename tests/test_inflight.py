"""A point still running when a session ends: its checkpoint is kept beside the records and put
back before the next session's sweep, which resumes it and gets the same bits."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from jamrheo import sweep
from jamrheo.analysis.table import load
from jamrheo.catalog import Catalog
from jamrheo.sweep.records import import_records, restore_inflight, save_inflight, write_record

#: Long enough (seconds) to be caught in flight, checkpointed every chunk.
SLOW = {"max_strain": 6.0, "min_strain": 6.0, "rel_err": 0.5, "chunk_strain": 0.25}


def _points():
    return sweep.grid([0.50, 0.56], [2e-3], mu=[0.5], n=400, seed=[7])


def _bits(rows):
    return {r["key"]: (r["p"], r["tau"], r["steps"], r["z"]) for r in rows}


def test_a_point_running_at_session_end_resumes_in_a_fresh_checkout(tmp_path: Path) -> None:
    ref = _bits(sweep.run_sweep(_points(), tmp_path / "ref.sqlite", workers=2, **SLOW))
    out, records, inflight = tmp_path / "runs.sqlite", tmp_path / "points", tmp_path / "inflight"
    work = sweep.work_folder(out)
    script = textwrap.dedent(f"""
        from jamrheo import sweep
        pts = sweep.grid([0.50, 0.56], [2e-3], mu=[0.5], n=400, seed=[7])
        sweep.run_sweep(pts, {str(out)!r}, workers=2, checkpoint_every_s=0.0, **{SLOW!r})
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any(work.glob("*/run.ckpt")):
            assert proc.poll() is None, "the sweep ended before any point checkpointed"
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the session ends: the sweep and its workers
        proc.wait()
    saved = save_inflight(work, inflight, records)
    assert saved, "no point was in flight"
    with Catalog(out) as cat:
        for key in (r["key"] for r in cat.rows() if r["status"] == "done"):
            write_record(records, key, cat)
    # The fresh checkout holds only what a repository keeps: records and saved checkpoints.
    out.unlink()
    for side in out.parent.glob(out.name + "-*"):
        side.unlink()
    shutil.rmtree(work)
    with Catalog(out, create=True) as cat:
        import_records(records, cat)
    assert restore_inflight(inflight, work, records) == saved
    assert all((work / k / "run.ckpt").exists() for k in saved)
    rows = sweep.run_sweep(_points(), out, workers=2, **SLOW)
    assert _bits(rows) == ref
    # Same bits either way: the count says the saved points were resumed, not started over.
    with Catalog(out) as cat:
        resumed = {r["key"]: json.loads(r["summary"])["resumed"] for r in cat.rows()}
    assert all(resumed[k] >= 1 for k in saved), resumed
    # The records alone give the analysis the table the catalog gives. Every point is written
    # again, as the campaign does: under load the second point may not have checkpointed (nor
    # finished) before the kill, so it is neither in `saved` nor among the first records.
    with Catalog(out) as cat:
        for key in (r["key"] for r in cat.rows() if r["status"] == "done"):
            write_record(records, key, cat)
    from_records, from_catalog = load(records).sorted().to_dict(), load(out).sorted().to_dict()
    assert from_records.keys() == from_catalog.keys()
    assert all(np.array_equal(from_records[k], from_catalog[k], equal_nan=True) for k in from_catalog)
    # Once recorded, a saved point is dropped at the next save and never restored again.
    assert restore_inflight(inflight, work, records) == []
    save_inflight(work, inflight, records)
    assert not any(inflight.glob("*/run.ckpt"))


def test_a_saved_point_that_does_not_match_its_key_is_refused(tmp_path: Path) -> None:
    pt = _points()[0]
    src = tmp_path / "inflight" / ("0" * 32)
    src.mkdir(parents=True)
    (src / "point.json").write_text(json.dumps(pt.spec()), encoding="utf-8")
    (src / "run.ckpt").write_bytes(b"not used")
    with pytest.raises(ValueError, match="does not describe the point"):
        restore_inflight(tmp_path / "inflight", tmp_path / "work", tmp_path / "points")
