"""Points run on a Dask ``distributed`` cluster (``pip install "jamrheo[dask]"``).

The client (the sweep process) is the only writer of the catalog; tasks
run :func:`jamrheo.sweep.worker.run_point` on the cluster's workers and
return the point's record.  Each task keeps its run checkpoint in the point's
folder under the sweep's work folder: on a shared file system a point whose
worker dies resumes where it stopped on the worker the scheduler picks next
(Dask reschedules the tasks of a lost worker); without one a worker runs the
point in a folder of its own (the task carries the point) and it starts again
on the next worker.  Either way the numbers are those of the local pool, bit for bit.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..runstate import atomic_write
from .local import prepare_folder
from .points import Point
from .worker import POINT, read_result, run_point

__all__ = ["run_dask"]

#: Marks a point folder a worker made for itself (no shared file system).
_LOCAL = "worker-local"


def _task(folder: str, spec: dict[str, Any]) -> dict[str, Any]:
    """Run the point on a worker; a worker that cannot see the sweep's folder runs it in one of its own."""
    here = Path(folder)
    if not (here / POINT).exists():  # no shared file system
        try:
            here.mkdir(parents=True, exist_ok=True)
        except OSError:
            here = Path(tempfile.gettempdir()) / "jamrheo-sweep" / here.name
            here.mkdir(parents=True, exist_ok=True)
        if not (here / POINT).exists():  # else: an earlier attempt on this machine, which resumes
            atomic_write(here / POINT, json.dumps(spec).encode())
            (here / _LOCAL).touch()
    rec = run_point(here)
    if (here / _LOCAL).exists():  # this worker's own copy: nobody else will clear it
        shutil.rmtree(here, ignore_errors=True)
    return rec


def run_dask(
    todo: Sequence[Point],
    workdir: Path,
    scheduler: str,
    checkpoint_every_s: float,
    *,
    started: Callable[[Point], None],
    requeued: Callable[[Point], None],
    finished: Callable[[Point, dict[str, Any]], None],
) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise ImportError('--scheduler needs Dask\'s distributed package: pip install "jamrheo[dask]"') from err
    client = Client(scheduler, timeout="30s")
    try:
        futures = {}
        for point in todo:
            folder = prepare_folder(workdir, point, checkpoint_every_s)
            done = read_result(folder)
            if done is not None:
                finished(point, done)
                shutil.rmtree(folder, ignore_errors=True)
                continue
            started(point)
            spec = json.loads((folder / POINT).read_text(encoding="utf-8"))
            fut = client.submit(_task, str(folder.resolve()), spec, key=f"jamrheo-point-{point.key}", pure=False)
            futures[fut] = (point, folder)
        for fut in as_completed(futures):
            point, folder = futures.pop(fut)
            try:
                rec = fut.result()
            except Exception as err:  # noqa: BLE001 -- e.g. KilledWorker: record it, go on
                rec = {"key": point.key, "ok": False, "error": f"dask: {type(err).__name__}: {err}"}
            finished(point, rec)
            shutil.rmtree(folder, ignore_errors=True)
    except BaseException:
        for fut, (point, _) in futures.items():
            fut.cancel()
            try:
                requeued(point)
            except Exception:  # noqa: BLE001
                pass
        raise
    finally:
        client.close()
