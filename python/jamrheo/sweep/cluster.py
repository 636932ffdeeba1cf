"""Points run on a Dask ``distributed`` cluster (``pip install "jamrheo[dask]"``).

The client (the sweep process) is the only writer of the catalog; tasks
run :func:`jamrheo.sweep.worker.run_point` on the cluster's workers and
return the point's record.  Each task keeps its run checkpoint in the point's
folder under the sweep's work folder: on a shared file system a point whose
worker dies resumes where it stopped on the worker the scheduler picks next
(Dask reschedules the tasks of a lost worker); without one it starts again
there.  Either way the numbers are those of the local pool, bit for bit.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .local import prepare_folder
from .points import Point
from .worker import read_result

__all__ = ["run_dask"]


def _task(folder: str) -> dict[str, Any]:
    from jamrheo.sweep.worker import run_point

    return run_point(folder)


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
            fut = client.submit(_task, str(folder.resolve()), key=f"jamrheo-point-{point.key}", pure=False)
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
