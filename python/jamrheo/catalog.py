"""The sweep catalog: one SQLite file holding every state point of a sweep and its result.

SQLite (standard library, WAL journal) makes each change a transaction: a
point is queued, marked running, then done or failed, and a kill at any
moment leaves the file as it was before or after the change, never between.
One row per state point carries every configuration field, the run control,
the status, the result columns of the CSV export, provenance (engine and
package version, host, start and end times, core-seconds) and the error of
a failed point; the sampled series (strain, p, tau, Z) sit in their own
table as raw little-endian float64, so a point can be re-blocked later.

The file is identified by SQLite's ``application_id`` and versioned by its
``user_version``; a file that is not SQLite, is another program's, is damaged
or was written by a newer schema is refused with :class:`CatalogError`.
Loading never executes code (no pickle).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
import socket
import sqlite3
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ._core import JamrheoError
from ._json import json_safe
from .config import RunControl, ShearConfig

__all__ = ["Catalog", "CatalogError", "SCHEMA_VERSION", "STATUSES", "RESULT_COLUMNS", "is_catalog_path"]

#: SQLite application_id of a jamrheo catalog ("JRHC").
APPLICATION_ID = 0x4A524843
SCHEMA_VERSION = 1
STATUSES = ("queued", "running", "done", "failed")

#: Configuration fields, as columns. The engine's overlap limit is called
#: ``max_overlap_limit`` here, since ``max_overlap`` is the measured maximum.
CONFIG_COLUMNS = {
    f.name: ("max_overlap_limit" if f.name == "max_overlap" else f.name)
    for f in dataclasses.fields(ShearConfig)
    if f.init
}
CONTROL_COLUMNS = tuple(f.name for f in dataclasses.fields(RunControl))
#: Result columns (the CSV export's, after the identity columns).
RESULT_COLUMNS = (
    "p",
    "p_err",
    "tau",
    "tau_err",
    "eta",
    "eta_err",
    "z",
    "z_err",
    "p_std",
    "sigma_p_over_p",
    "inertial_number",
    "mean_overlap",
    "max_overlap",
    "ke_fluct",
    "strain",
    "transient_strain",
    "steps",
    "wall_s",
    "particle_steps_per_s",
    "converged",
    "banding_index",
    "clustering_index",
    "q6",
    "warnings",
)
PROVENANCE_COLUMNS = (
    "cpu_s",
    "error",
    "engine_version",
    "package_version",
    "host",
    "started_at",
    "ended_at",
    "attempts",
)
SERIES_KEYS = ("strain", "p", "tau", "z")

_TEXT = {"contact", "warnings", "error", "engine_version", "package_version", "host", "started_at", "ended_at"}
_INT = {"n", "seed", "threads", "sample_interval", "steps", "converged", "attempts", "clamp_normal_force"}


def _decl(col: str) -> str:
    return "TEXT" if col in _TEXT else "INTEGER" if col in _INT else "REAL"


class CatalogError(JamrheoError):
    """A catalog file that cannot be used: not SQLite, foreign, damaged or of a newer schema."""


class PointLike(Protocol):
    @property
    def key(self) -> str: ...
    @property
    def config(self) -> ShearConfig: ...
    @property
    def control(self) -> RunControl: ...


def is_catalog_path(path: str | os.PathLike[str]) -> bool:
    """Whether a path names a catalog by its suffix (``.sqlite`` or ``.db``)."""
    return Path(path).suffix.lower() in (".sqlite", ".db")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _schema_sql() -> list[str]:
    cols = [
        "id INTEGER PRIMARY KEY",
        "key TEXT NOT NULL UNIQUE",
        "status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed'))",
        "config TEXT NOT NULL",
        "control TEXT NOT NULL",
        "queued_at TEXT NOT NULL",
    ]
    cols += [f"{c} {_decl(c)}" for c in CONFIG_COLUMNS.values()]
    cols += [f"{c} {_decl(c)}" for c in CONTROL_COLUMNS]
    cols += [f"{c} {_decl(c)}" for c in RESULT_COLUMNS + PROVENANCE_COLUMNS]
    cols += ["summary TEXT"]
    return [
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)",
        f"CREATE TABLE points ({', '.join(cols)})",
        "CREATE INDEX points_status ON points (status)",
        "CREATE TABLE series (point_id INTEGER PRIMARY KEY REFERENCES points (id) ON DELETE CASCADE, "
        "n INTEGER NOT NULL, " + ", ".join(f"{k} BLOB NOT NULL" for k in SERIES_KEYS) + ")",
    ]


def _num(v: Any) -> Any:
    """A value as SQLite stores it (non-finite floats as NULL)."""
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


class Catalog:
    """A sweep catalog file (see the module doc).

    ``Catalog(path)`` opens an existing catalog; ``create=True`` makes a new
    one if the file does not exist (its folder must).  Use as a context
    manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], *, create: bool = False) -> None:
        self.path = Path(path)
        exists = self.path.exists() and self.path.stat().st_size > 0
        if not exists and not create:
            raise CatalogError(f"{self.path}: no such catalog")
        if not exists and not self.path.parent.is_dir():
            raise CatalogError(f"{self.path}: folder {self.path.parent} does not exist")
        if exists and not os.access(self.path, os.R_OK):
            raise CatalogError(f"{self.path}: cannot read: permission denied")
        try:
            self._db = sqlite3.connect(self.path, isolation_level=None, timeout=60.0)
            self._db.row_factory = sqlite3.Row
            self._db.execute("PRAGMA busy_timeout = 60000")
            # The file's kind is asked of SQLite, never read through a file of our own: closing
            # any descriptor of the database drops every POSIX lock this process holds on it, so
            # another process would then take itself for the last user and delete the live WAL
            # (seen: a second Catalog in the sweep process, then any reader's close).
            if exists:
                try:
                    self._db.execute("PRAGMA schema_version").fetchone()
                except sqlite3.DatabaseError as err:
                    if "not a database" in str(err):
                        raise CatalogError(f"{self.path}: not a jamrheo catalog (not an SQLite file)") from None
                    raise
            if exists and self._is_blank():
                exists = False  # killed while it was being created: nothing was in it yet
            if exists:
                self._check()
            else:
                self._create()
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = FULL")
            self._db.execute("PRAGMA foreign_keys = ON")
        except sqlite3.DatabaseError as err:
            raise CatalogError(f"{self.path}: not a usable catalog: {err}") from None

    # ----- opening ----------------------------------------------------------

    def _is_blank(self) -> bool:
        """An SQLite file with no schema and no identity (a creation cut short by a kill)."""
        db = self._db
        app = db.execute("PRAGMA application_id").fetchone()[0]  # reading rolls back a hot journal
        version = db.execute("PRAGMA user_version").fetchone()[0]
        tables = db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]
        return app == 0 and version == 0 and tables == 0

    def _check(self) -> None:
        app = self._db.execute("PRAGMA application_id").fetchone()[0]
        if app != APPLICATION_ID:
            raise CatalogError(f"{self.path}: not a jamrheo catalog (SQLite application_id {app:#x})")
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise CatalogError(
                f"{self.path}: catalog schema {version} is newer than this jamrheo reads "
                f"({SCHEMA_VERSION}); upgrade jamrheo"
            )
        if version != SCHEMA_VERSION:
            raise CatalogError(f"{self.path}: unknown catalog schema {version}")
        ok = self._db.execute("PRAGMA quick_check").fetchone()[0]
        if ok != "ok":
            raise CatalogError(f"{self.path}: damaged ({ok})")
        self._add_new_columns()

    def _add_new_columns(self) -> None:
        """Columns added to the schema after a catalog was made (``discard_strain``): added, empty.

        An empty control column reads as the field's legacy value, which the row's
        ``control`` JSON (written without the field) means too."""
        have = self._column_names()
        for c in CONTROL_COLUMNS:
            if c not in have:
                try:
                    self._db.execute(f"ALTER TABLE points ADD COLUMN {c} {_decl(c)}")
                except sqlite3.OperationalError as err:
                    # another process added it first; or a read-only file, read as it is
                    if "duplicate column" not in str(err) and "readonly" not in str(err):
                        raise

    def _create(self) -> None:
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            for sql in _schema_sql():
                db.execute(sql)
            from . import __version__

            db.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [
                    ("created_at", _now()),
                    ("created_by", f"jamrheo {__version__}"),
                    ("schema_version", str(SCHEMA_VERSION)),
                ],
            )
            db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _tx(self) -> _Tx:
        return _Tx(self._db)

    # ----- writing ------------------------------------------------------------

    def add(self, points: Iterable[PointLike]) -> int:
        """Queue the points not yet in the catalog (by key); returns how many were new."""
        cols = ["key", "status", "config", "control", "queued_at", *CONFIG_COLUMNS.values(), *CONTROL_COLUMNS]
        sql = f"INSERT OR IGNORE INTO points ({', '.join(cols)}) VALUES ({', '.join('?' for _ in cols)})"
        now = _now()
        rows = []
        for pt in points:
            cfg, ctl = pt.config.to_dict(), pt.control.to_dict()
            rows.append(
                [
                    pt.key,
                    "queued",
                    json.dumps(json_safe(cfg)),
                    json.dumps(json_safe(ctl)),
                    now,
                    *(_num(cfg[f]) for f in CONFIG_COLUMNS),
                    *(_num(ctl[f]) for f in CONTROL_COLUMNS),
                ]
            )
        with self._tx():
            before = self._db.total_changes
            self._db.executemany(sql, rows)
            return self._db.total_changes - before

    def mark_running(self, key: str, *, host: str | None = None) -> None:
        with self._tx():
            self._db.execute(
                "UPDATE points SET status = 'running', host = ?, started_at = COALESCE(started_at, ?), "
                "attempts = COALESCE(attempts, 0) + 1 WHERE key = ?",
                (host or socket.gethostname(), _now(), key),
            )

    def requeue(self, key: str) -> None:
        with self._tx():
            self._db.execute("UPDATE points SET status = 'queued' WHERE key = ? AND status = 'running'", (key,))

    def finish(self, key: str, result: Mapping[str, Any], *, host: str | None = None) -> None:
        """Record a finished point: ``result`` is :meth:`jamrheo.ShearResult.to_dict` output;
        ``host``, the machine that ran it, if known (else the one that marked it running stays)."""
        from . import __version__

        row = result_row(result)
        series = result.get("series") or {}
        sets = ", ".join(f"{c} = ?" for c in RESULT_COLUMNS)
        vals = [_num(row[c]) for c in RESULT_COLUMNS]
        summary = {k: v for k, v in result.items() if k != "series"}
        with self._tx():
            cur = self._db.execute(
                f"UPDATE points SET status = 'done', {sets}, cpu_s = ?, error = NULL, engine_version = ?, "
                "package_version = ?, ended_at = ?, summary = ?, host = COALESCE(?, host) WHERE key = ?",
                [
                    *vals,
                    _num(result.get("cpu_s")),
                    result.get("engine_version"),
                    __version__,
                    _now(),
                    json.dumps(json_safe(summary), allow_nan=False),
                    host,
                    key,
                ],
            )
            if cur.rowcount != 1:
                raise CatalogError(f"{self.path}: no point with key {key}")
            pid = self._db.execute("SELECT id FROM points WHERE key = ?", (key,)).fetchone()[0]
            arrays = [
                np.asarray([math.nan if x is None else x for x in series.get(k, [])], dtype="<f8") for k in SERIES_KEYS
            ]
            n = arrays[0].size
            if any(a.size != n for a in arrays):
                raise CatalogError(f"series of point {key} have unequal lengths")
            self._db.execute(
                "INSERT OR REPLACE INTO series VALUES (?, ?, ?, ?, ?, ?)", [pid, n, *(a.tobytes() for a in arrays)]
            )

    def fail(self, key: str, reason: str, *, cpu_s: float | None = None, host: str | None = None) -> None:
        from . import __version__

        with self._tx():
            self._db.execute(
                "UPDATE points SET status = 'failed', error = ?, cpu_s = ?, ended_at = ?, "
                "package_version = ?, host = COALESCE(?, host) WHERE key = ?",
                (reason, _num(cpu_s), _now(), __version__, host, key),
            )

    # ----- reading -------------------------------------------------------------

    def statuses(self, keys: Iterable[str] | None = None) -> dict[str, str]:
        """key -> status, for the given keys (or all)."""
        rows = self._db.execute("SELECT key, status FROM points").fetchall()
        out = {r["key"]: r["status"] for r in rows}
        if keys is not None:
            want = set(keys)
            out = {k: s for k, s in out.items() if k in want}
        return out

    def counts(self) -> dict[str, int]:
        got = dict(self._db.execute("SELECT status, COUNT(*) FROM points GROUP BY status").fetchall())
        return {s: int(got.get(s, 0)) for s in STATUSES}

    def rows(self, status: str | None = "done") -> list[dict[str, Any]]:
        """Points as dicts of their columns (``status=None``: all)."""
        if status is None:
            cur = self._db.execute("SELECT * FROM points ORDER BY id")
        else:
            if status not in STATUSES:
                raise ValueError(f"invalid parameter `status` = {status!r}: one of {STATUSES}")
            cur = self._db.execute("SELECT * FROM points WHERE status = ? ORDER BY id", (status,))
        return [dict(r) for r in cur.fetchall()]

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows(None))

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM points").fetchone()[0])

    def columns(self, status: str | None = "done") -> dict[str, np.ndarray]:
        """The points' columns as numpy arrays (NULL -> NaN in numeric columns)."""
        rows = self.rows(status)
        names = [
            k for k in (rows[0].keys() if rows else self._column_names()) if k not in ("config", "control", "summary")
        ]
        out: dict[str, np.ndarray] = {}
        for k in names:
            vals = [r[k] for r in rows]
            if _decl(k) == "TEXT" or k in ("key", "status", "queued_at"):
                out[k] = np.asarray(["" if v is None else v for v in vals], dtype=object)
            else:
                out[k] = np.asarray([math.nan if v is None else v for v in vals], dtype=float)
        return out

    def _column_names(self) -> list[str]:
        return [r[1] for r in self._db.execute("PRAGMA table_info(points)").fetchall()]

    def to_pandas(self, status: str | None = "done") -> Any:
        """The points as a pandas DataFrame (pandas must be installed)."""
        try:
            import pandas as pd
        except ImportError as err:
            raise ImportError("Catalog.to_pandas needs pandas (pip install pandas)") from err
        return pd.DataFrame(self.columns(status))

    def series(self, key: str) -> dict[str, np.ndarray]:
        """The sampled series (strain, p, tau, z) of a done point."""
        row = self._db.execute(
            "SELECT s.* FROM series s JOIN points p ON p.id = s.point_id WHERE p.key = ?", (key,)
        ).fetchone()
        if row is None:
            raise KeyError(f"no series for point {key}")
        return {k: np.frombuffer(row[k], dtype="<f8").copy() for k in SERIES_KEYS}

    def config_of(self, key: str) -> tuple[ShearConfig, RunControl]:
        row = self._db.execute("SELECT config, control FROM points WHERE key = ?", (key,)).fetchone()
        if row is None:
            raise KeyError(f"no point with key {key}")
        cfg = json.loads(row["config"])
        return (ShearConfig.from_dict({k: v for k, v in cfg.items()}), RunControl.from_dict(json.loads(row["control"])))


class _Tx:
    """BEGIN IMMEDIATE ... COMMIT, rolled back on any exception."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *_: object) -> None:
        self.db.execute("ROLLBACK" if exc_type is not None else "COMMIT")


def result_row(res: Mapping[str, Any]) -> dict[str, Any]:
    """The result columns of one point from :meth:`ShearResult.to_dict` output."""

    def f(k: str) -> float:
        v = res.get(k)
        return math.nan if v is None else v

    return {
        "p": f("p"),
        "p_err": f("p_err"),
        "tau": f("tau"),
        "tau_err": f("tau_err"),
        "eta": f("eta"),
        "eta_err": f("eta_err"),
        "z": f("z"),
        "z_err": f("z_err"),
        "p_std": f("sigma_p_over_p") * f("p"),
        "sigma_p_over_p": f("sigma_p_over_p"),
        "inertial_number": f("inertial_number"),
        "mean_overlap": f("mean_overlap"),
        "max_overlap": f("max_overlap_seen") if "max_overlap_seen" in res else f("max_overlap"),
        "ke_fluct": f("ke_fluct"),
        "strain": f("strain"),
        "transient_strain": f("transient_strain"),
        "steps": res.get("steps"),
        "wall_s": f("wall_s"),
        "particle_steps_per_s": f("particle_steps_per_s"),
        "converged": int(bool(res.get("converged"))),
        "banding_index": f("banding_index"),
        "clustering_index": f("clustering_index"),
        "q6": f("q6"),
        "warnings": " | ".join(res.get("warnings") or ()),
    }
