"""Where a sweep's results go: the SQLite catalog, or a CSV file as before.

Both keep the same promises: a point is identified by its key (config and
run control); a finished point is written at once and durably; a point
already done is never run again; a failed point is recorded with its reason
and, unless asked (``retry_failed``), not retried.
"""

from __future__ import annotations

import csv
import math
import os
import socket
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Protocol

from ..catalog import RESULT_COLUMNS, Catalog, result_row
from ..config import invalid_parameter
from .points import Point

__all__ = ["Sink", "CatalogSink", "CsvSink", "CSV_COLUMNS", "open_sink"]

IDENTITY = ("phi", "rate", "mu", "e", "contact", "n", "seed")
CONTROL = ("rel_err", "max_strain", "min_strain", "chunk_strain", "max_wall_s")
#: CSV columns, in order: identity, results, run control, bookkeeping, then columns added later
#: (a file begun before them keeps its own header).
CSV_COLUMNS = (*IDENTITY, *RESULT_COLUMNS, *CONTROL, "status", "cpu_s", "error", "key", "discard_strain")


class Sink(Protocol):
    path: Path

    def add(self, points: Sequence[Point]) -> None: ...
    def todo(self, points: Sequence[Point], retry_failed: bool) -> list[Point]: ...
    def started(self, point: Point) -> None: ...
    def requeued(self, point: Point) -> None: ...
    def finished(self, point: Point, record: dict[str, Any]) -> dict[str, Any]: ...
    def close(self) -> None: ...


def _identity(point: Point) -> dict[str, Any]:
    c = point.config
    return {
        "phi": c.phi,
        "rate": c.rate,
        "mu": c.mu,
        "e": math.nan if c.e is None else c.e,
        "contact": c.contact,
        "n": c.n,
        "seed": c.seed,
    }


def flat_row(point: Point, record: dict[str, Any]) -> dict[str, Any]:
    """One flat row (identity, results, control, status) of a finished or failed point."""
    row: dict[str, Any] = {**_identity(point), **point.control.to_dict(), "key": point.key}
    if record.get("ok"):
        res = record["result"]
        row.update(result_row(res))
        row.update(status="done", cpu_s=res.get("cpu_s"), error="")
    else:
        row.update({c: math.nan for c in RESULT_COLUMNS})
        row.update(
            converged=0,
            warnings="",
            status="failed",
            cpu_s=record.get("cpu_s"),
            error=record.get("error", "unknown error"),
        )
    return row


class CatalogSink:
    """Results into a :class:`~jamrheo.catalog.Catalog`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.cat = Catalog(path, create=True)

    def add(self, points: Sequence[Point]) -> None:
        self.cat.add(points)

    def todo(self, points: Sequence[Point], retry_failed: bool) -> list[Point]:
        st = self.cat.statuses(p.key for p in points)
        run = {"queued", "running", *(("failed",) if retry_failed else ())}
        return [p for p in points if st.get(p.key) in run]

    def started(self, point: Point) -> None:
        self.cat.mark_running(point.key, host=socket.gethostname())

    def requeued(self, point: Point) -> None:
        self.cat.requeue(point.key)

    def finished(self, point: Point, record: dict[str, Any]) -> dict[str, Any]:
        host = record.get("host")  # where the worker ran (the driver marked it running)
        if record.get("ok"):
            self.cat.finish(point.key, record["result"], host=host)
        else:
            self.cat.fail(point.key, record.get("error", "unknown error"), cpu_s=record.get("cpu_s"), host=host)
        return flat_row(point, record)

    def close(self) -> None:
        self.cat.close()


class CsvSink:
    """Results appended to a CSV file, one durable row per finished or failed point."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._status: dict[str, str] = {}
        header: tuple[str, ...] = CSV_COLUMNS
        if path.exists() and path.stat().st_size > 0:
            self._repair_torn_tail()
        if path.exists() and path.stat().st_size > 0:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames is None or "key" not in reader.fieldnames:
                    raise invalid_parameter(
                        "out",
                        str(path),
                        "this CSV has no point keys (written by an older "
                        "jamrheo or another program); write to a new file",
                    )
                header = tuple(reader.fieldnames)
                for row in reader:
                    # a later row of the same key (a retried failure) supersedes an earlier one
                    if self._status.get(row["key"]) != "done":
                        self._status[row["key"]] = row.get("status") or "failed"
        new = not path.exists() or path.stat().st_size == 0
        self._fh = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._fh, fieldnames=CSV_COLUMNS if new else header, extrasaction="ignore")
        if new:
            self._writer.writeheader()
            self._sync()

    def _repair_torn_tail(self) -> None:
        """Cut a last line left unfinished by a kill mid-write (that point runs again)."""
        with self.path.open("rb+") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - 1))
            if fh.read(1) == b"\n":
                return
            fh.seek(0)
            data = fh.read()
            cut = data.rfind(b"\n") + 1
            fh.truncate(cut)
            fh.flush()
            os.fsync(fh.fileno())

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def add(self, points: Sequence[Point]) -> None:
        pass  # a CSV holds finished points only

    def todo(self, points: Sequence[Point], retry_failed: bool) -> list[Point]:
        skip = {"done", *(() if retry_failed else ("failed",))}
        return [p for p in points if self._status.get(p.key) not in skip]

    def started(self, point: Point) -> None:
        pass

    def requeued(self, point: Point) -> None:
        pass

    def finished(self, point: Point, record: dict[str, Any]) -> dict[str, Any]:
        row = flat_row(point, record)
        self._writer.writerow(row)
        self._sync()
        self._status[point.key] = row["status"]
        return row

    def close(self) -> None:
        self._fh.close()


def open_sink(out: str | os.PathLike[str]) -> CatalogSink | CsvSink:
    """The sink a path's suffix selects: ``.sqlite``/``.db`` a catalog, ``.csv`` a CSV file."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in (".sqlite", ".db", ".csv"):
        raise invalid_parameter("out", str(out), "must end in .sqlite or .db (a catalog) or .csv")
    if not path.parent.is_dir():
        raise invalid_parameter("out", str(out), f"folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise invalid_parameter("out", str(out), "not writable")
    return CatalogSink(path) if suffix in (".sqlite", ".db") else CsvSink(path)


def unique(points: Iterable[Point]) -> list[Point]:
    """The points without repeats (same key), in their first order."""
    seen: set[str] = set()
    out = []
    for p in points:
        if p.key not in seen:
            seen.add(p.key)
            out.append(p)
    return out
