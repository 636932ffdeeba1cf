"""Run one point of a sweep in its own folder, resumably.

The folder holds ``point.json`` (the point, written by the sweep), and the
worker keeps there ``run.ckpt`` (a run checkpoint, rewritten every few
minutes of wall time) and finally ``result.json``.  Both are written
atomically.  Started again on the same folder after a kill, the worker
resumes from ``run.ckpt``, and the result is bit for bit the one an
uninterrupted run gives; a folder that already has ``result.json`` is done.

``python -m jamrheo.sweep.worker FOLDER [PARENT_PID]`` is how the local pool
starts it; with a parent pid the worker dies with its parent (Linux
``PR_SET_PDEATHSIG``, and a check that the parent is still the one it was).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

from .._json import json_safe
from ..runstate import atomic_write
from .points import DEFAULT_CHECKPOINT_EVERY_S

__all__ = ["run_point", "read_result", "DEFAULT_CHECKPOINT_EVERY_S"]

POINT, CHECKPOINT, RESULT = "point.json", "run.ckpt", "result.json"


def read_result(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The worker's final record in ``folder``, or None if it has not finished."""
    path = Path(folder) / RESULT
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return None  # unreadable: treated as unfinished (atomic writes make this a foreign file)


def run_point(folder: str | os.PathLike[str], *, checkpoint_every_s: float | None = None) -> dict[str, Any]:
    """Run (or resume, or just read) the point in ``folder``; returns its final record.

    The record is ``{"key", "ok": True, "result": ShearResult.to_dict()}`` or
    ``{"key", "ok": False, "error": "...", "cpu_s", "wall_s"}`` for a point that
    failed (a blow-up, a bad parameter, any exception).
    """
    from ..run import shear
    from .points import Point

    folder = Path(folder)
    done = read_result(folder)
    if done is not None:
        return done
    spec = json.loads((folder / POINT).read_text(encoding="utf-8"))
    every = (
        spec.get("checkpoint_every_s", DEFAULT_CHECKPOINT_EVERY_S) if checkpoint_every_s is None else checkpoint_every_s
    )
    t0, c0 = time.perf_counter(), time.process_time()
    ckpt = folder / CHECKPOINT
    record: dict[str, Any]
    try:
        point = Point.from_spec(spec)
        kw: dict[str, Any] = {"checkpoint": ckpt, "checkpoint_every_s": every}
        if point.snapshots is not None:
            frames = Path(point.snapshots.folder) / point.key
            frames.mkdir(parents=True, exist_ok=True)
            kw["snapshots"] = frames
            kw["snapshot_every"] = point.snapshots.every
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kept in the result's warnings
            if ckpt.exists():
                try:
                    res = shear(resume=ckpt, **kw)
                except Exception as err:
                    if type(err).__name__ != "CheckpointError":
                        raise
                    ckpt.unlink()  # damaged: start over (same bits, more time)
                    res = shear(point.config, control=point.control, **kw)
            else:
                res = shear(point.config, control=point.control, **kw)
        record = {"key": spec["key"], "ok": True, "result": res.to_dict()}
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as err:
        record = {
            "key": spec.get("key"),
            "ok": False,
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(limit=5),
            "cpu_s": time.process_time() - c0,
            "wall_s": time.perf_counter() - t0,
        }
    # the machine that ran it: on a cluster the driver marks a point running when it submits it
    record["host"] = socket.gethostname()
    atomic_write(folder / RESULT, json.dumps(json_safe(record), allow_nan=False).encode())
    ckpt.unlink(missing_ok=True)
    return record


def _die_with_parent(parent: int) -> None:
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) not in (1, 2):
        print("usage: python -m jamrheo.sweep.worker FOLDER [PARENT_PID]", file=sys.stderr)
        return 2
    if len(argv) == 2:
        _die_with_parent(int(argv[1]))
    # SIGTERM from the pool: leave like Ctrl-C, saving the run checkpoint.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        rec = run_point(argv[0])
    except KeyboardInterrupt:
        return 130
    return 0 if rec.get("key") is not None else 1


if __name__ == "__main__":
    sys.exit(main())
