"""The local pool: each point in its own worker process, at most ``workers`` at a time.

Workers are plain child processes (``python -m jamrheo.sweep.worker``), one
single-threaded point each: for a grid of state points the cheapest
parallelism there is, and it never changes an answer.  They hand results back
through files in the point's folder, so the pool survives any kill:

* a worker killed mid-point leaves its last run checkpoint; the pool starts it
  again (up to :data:`MAX_ATTEMPTS` times) and it resumes bit for bit;
* the sweep killed: its workers die with it (``PR_SET_PDEATHSIG``); a worker
  that finished before the sweep recorded it left ``result.json``, which the
  next sweep records without running anything.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..runstate import atomic_write
from .points import Point
from .worker import POINT, read_result

__all__ = ["run_local", "MAX_ATTEMPTS", "point_folder"]

#: Starts of one point in one sweep before it is recorded as failed.
MAX_ATTEMPTS = 3
_POLL_S = 0.05


def point_folder(workdir: Path, point: Point) -> Path:
    return workdir / point.key


def prepare_folder(workdir: Path, point: Point, checkpoint_every_s: float) -> Path:
    folder = point_folder(workdir, point)
    folder.mkdir(parents=True, exist_ok=True)
    spec = {**point.spec(), "checkpoint_every_s": checkpoint_every_s}
    atomic_write(folder / POINT, json.dumps(spec).encode())
    return folder


def run_local(
    todo: Sequence[Point],
    workdir: Path,
    workers: int,
    checkpoint_every_s: float,
    *,
    started: Callable[[Point], None],
    requeued: Callable[[Point], None],
    finished: Callable[[Point, dict[str, Any]], None],
) -> None:
    """Run ``todo`` on ``workers`` child processes, reporting each point's fate."""
    queue = deque(todo)
    attempts: dict[str, int] = {}
    running: dict[str, tuple[subprocess.Popen[bytes], Point, Path]] = {}
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")

    def launch(point: Point) -> None:
        folder = prepare_folder(workdir, point, checkpoint_every_s)
        done = read_result(folder)
        if done is not None:  # finished before an earlier sweep could record it
            finished(point, done)
            shutil.rmtree(folder, ignore_errors=True)
            return
        attempts[point.key] = attempts.get(point.key, 0) + 1
        started(point)
        log = open(folder / "worker.log", "ab")
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "jamrheo.sweep.worker", str(folder), str(os.getpid())],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                env=env,
            )
        finally:
            log.close()
        running[point.key] = (proc, point, folder)

    try:
        while queue or running:
            while queue and len(running) < workers:
                launch(queue.popleft())
            for key, (proc, point, folder) in list(running.items()):
                rc = proc.poll()
                if rc is None:
                    continue
                del running[key]
                rec = read_result(folder)
                if rec is not None:
                    finished(point, rec)
                    shutil.rmtree(folder, ignore_errors=True)
                elif attempts[key] < MAX_ATTEMPTS:
                    requeued(point)
                    queue.appendleft(point)  # resumes from its run checkpoint
                else:
                    how = f"signal {-rc}" if rc < 0 else f"exit code {rc}"
                    tail = _tail(folder / "worker.log")
                    finished(
                        point, {"key": key, "ok": False, "error": f"worker died ({how}) {attempts[key]} times" + tail}
                    )
                    shutil.rmtree(folder, ignore_errors=True)
            time.sleep(_POLL_S)
    except BaseException:
        # Interrupted: let the workers save their run checkpoints, then leave.
        for proc, _, _ in running.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 60.0
        for proc, point, _ in running.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
            try:
                requeued(point)
            except Exception:  # noqa: BLE001 -- the catalog may be what failed
                pass
        raise


def _tail(log: Path, lines: int = 3) -> str:
    try:
        text = log.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    except OSError:
        return ""
    return (": " + " / ".join(text[-lines:])) if text else ""
