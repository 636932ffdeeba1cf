"""Sweeps over state points (phi, shear rate, mu, e, contact model, n, seeds).

A sweep is a list of :class:`Point` (a :class:`~jamrheo.ShearConfig` and a
:class:`~jamrheo.RunControl`), from :func:`grid`, a plan file
(:func:`load_plan`) or by hand.  :func:`run_sweep` runs the points not yet
done into a catalog (``.sqlite``/``.db``, :mod:`jamrheo.catalog`) or a CSV
file, on a local pool of worker processes or on a Dask cluster, and is safe
to kill at any moment: rerunning the same call finishes the sweep, and a
point killed in flight resumes from its last run checkpoint with the same
bits.

Modules: ``points`` (Point, grid, identity), ``plan`` (TOML plans),
``sinks`` (catalog and CSV), ``worker`` (one point, resumable), ``local``
(the process pool), ``cluster`` (Dask), ``cost`` (the cost model behind
progress and status).
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..config import RunControl, invalid_parameter
from .points import DEFAULT_CHECKPOINT_EVERY_S, Point, Snapshots, as_point, grid
from .sinks import CSV_COLUMNS, open_sink, unique

__all__ = ["Point", "Snapshots", "grid", "run_sweep", "CSV_COLUMNS", "work_folder", "DEFAULT_CHECKPOINT_EVERY_S"]


def work_folder(out: str | os.PathLike[str]) -> Path:
    """The folder beside ``out`` where points in flight keep their checkpoints."""
    out = Path(out)
    return out.with_name(out.name + ".work")


def run_sweep(
    points: Iterable[Point | Mapping[str, Any]],
    out: str | os.PathLike[str],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    retry_failed: bool = False,
    checkpoint_every_s: float = DEFAULT_CHECKPOINT_EVERY_S,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    on_start: Callable[[list[Point]], None] | None = None,
    control: RunControl | None = None,
    **control_kw: Any,
) -> list[dict[str, Any]]:
    """Run every point of ``points`` not yet done in ``out``; returns the rows recorded by this call.

    ``out`` ending in ``.sqlite`` or ``.db`` is a catalog, ``.csv`` a CSV file;
    its folder must exist.  ``control``/``control_kw`` (``rel_err``,
    ``max_strain``, ``min_strain``, ``chunk_strain``, ``max_wall_s``) set the run
    control of every point (over a Point's own, where given).  Every point is validated before
    anything runs.  ``workers`` local processes run the points, or, with
    ``scheduler`` (``tcp://host:port``), a Dask cluster does.  ``on_start`` gets
    the points about to run, ``on_row`` each recorded row.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise invalid_parameter("workers", workers, "must be a positive integer")
    if not isinstance(checkpoint_every_s, (int, float)) or not checkpoint_every_s >= 0:
        raise invalid_parameter("checkpoint_every_s", checkpoint_every_s, "must be a number >= 0")
    ctl = RunControl(**{**(control.to_dict() if control else {}), **control_kw})
    override = {**(control.to_dict() if control else {}), **control_kw}

    def point_of(p: Point | Mapping[str, Any]) -> Point:
        if isinstance(p, Point):  # the call's run control, where given, wins
            return Point(p.config, RunControl(**{**p.control.to_dict(), **override}), p.snapshots) if override else p
        return as_point(p, ctl)

    pts = unique(point_of(p) for p in points)
    if not pts:
        raise invalid_parameter("points", "[]", "a sweep needs at least one point")
    sink = open_sink(out)
    rows: list[dict[str, Any]] = []
    lock = _lock(sink.path)
    try:
        sink.add(pts)
        todo = sink.todo(pts, retry_failed)
        if on_start is not None:
            on_start(todo)
        workdir = work_folder(sink.path)

        def finished(point: Point, record: dict[str, Any]) -> None:
            row = sink.finished(point, record)
            rows.append(row)
            if on_row is not None:
                on_row(row)

        if todo:
            workdir.mkdir(exist_ok=True)
            if scheduler is not None:
                from .cluster import run_dask

                run_dask(
                    todo,
                    workdir,
                    scheduler,
                    checkpoint_every_s,
                    started=sink.started,
                    requeued=sink.requeued,
                    finished=finished,
                )
            else:
                from .local import run_local

                run_local(
                    todo,
                    workdir,
                    workers,
                    checkpoint_every_s,
                    started=sink.started,
                    requeued=sink.requeued,
                    finished=finished,
                )
            try:
                workdir.rmdir()  # empty once every point is recorded
            except OSError:
                pass
    finally:
        sink.close()
        os.close(lock)
    return rows


def _lock(path: Path) -> int:
    """Hold an exclusive lock beside ``path`` so that two sweeps never write it at once."""
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise invalid_parameter("out", str(path), "another sweep is writing this file now") from None
    return fd
