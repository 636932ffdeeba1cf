"""Tables of steady-state simple-shear state points.

A table is a small dataclass of equal-length numpy columns.  Required columns are
``phi, rate, mu, p, tau`` (dimensionless, d = rho_s = k_n = 1: ``rate`` is gamma_hat and
``p``, ``tau`` are in units of k/d).  Optional columns are ``p_err, tau_err`` (standard
errors of the time averages), ``z`` (coordination number), ``p_std`` (temporal standard
deviation of p, Fig. 3b) and ``eta_err`` (the measured standard error of the stress ratio,
from the time series of tau/p: p and tau are strongly correlated in dense flows, so it is
much smaller than the uncorrelated combination :attr:`StateTable.eta_err_uncorrelated`).
A missing optional column is ``None``; inside a present optional column NaN marks a
missing value.

Tables come from CSV files (header line with column names, any order, extra columns
ignored), from a sweep catalog (``.sqlite``/``.db``, its done points), from a folder of
point records (``*.json.gz``, what a campaign commits), from a list of dicts, or from a
list of objects with those attributes.

A table describes one *scene*: one contact law, restitution, system size, size
distribution and tangential law (:data:`SCENE`), varying only phi, rate and mu.  A catalog
or CSV that holds several scenes (a reproduction campaign holds Hookean and Hertzian
points, e = 0.5/0.7/0.9, N = 1000/2000/4000) is refused unless a selection
(``where={"contact": "hertz", "e": 0.7}``) leaves one: fitting them together would
mix different materials as if they were one.  Failed points of a sweep (a
``status`` of ``failed``, or empty results in a sweep's CSV) are skipped with a
:class:`SkippedPointsWarning` that says how many.  So are, unless
``keep_inhomogeneous=True``, points whose flow was not homogeneous simple shear (a banding,
clustering or Q6 index the sweep recorded above the threshold of :mod:`jamrheo.homogeneity`):
a band or a crystal is another state, with its own stresses, and the rheology of a uniform
flow says nothing about it (monodisperse frictionless spheres order above phi_c at
gamma_hat <= 3.2e-4, where the pressure drops up to 40-fold).  The run's own verdict, where a
``warnings`` column keeps it, decides; without one, the indices against their limits do.
"""

from __future__ import annotations

import csv
import dataclasses
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "REQUIRED",
    "OPTIONAL",
    "SCENE",
    "TableError",
    "StateTable",
    "select_scene",
    "load_csv",
    "load_records",
    "save_csv",
    "from_records",
    "as_table",
    "HOMOGENEITY_LIMITS",
    "inhomogeneous_rows",
]

REQUIRED = ("phi", "rate", "mu", "p", "tau")
#: Run parameters that change the material or the system; a table holds one value of each.
SCENE = ("contact", "e", "n", "polydispersity", "kt_over_kn", "gamma_t", "dt_over_tc")
OPTIONAL = ("p_err", "tau_err", "z", "p_std", "eta_err")


class TableError(ValueError):
    """Invalid state-point data; ``column`` names the offending column (or None)."""

    def __init__(self, column: str | None, message: str) -> None:
        super().__init__(f"{column}: {message}" if column else message)
        self.column = column


Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class StateTable:
    phi: Array
    rate: Array
    mu: Array
    p: Array
    tau: Array
    p_err: Array | None = None
    tau_err: Array | None = None
    z: Array | None = None
    p_std: Array | None = None
    eta_err: Array | None = None

    def __post_init__(self) -> None:
        n = None
        for name in REQUIRED + OPTIONAL:
            v = getattr(self, name)
            if v is None:
                if name in REQUIRED:
                    raise TableError(name, "required column is missing")
                continue
            try:
                arr = np.array(v, dtype=float).reshape(-1)
            except (TypeError, ValueError) as exc:
                raise TableError(name, f"not numeric ({exc})") from None
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise TableError(name, f"has {arr.size} values, expected {n} like column phi")
        for name in REQUIRED:
            if not np.all(np.isfinite(getattr(self, name))):
                raise TableError(name, f"non-finite value in row {_first_bad(~np.isfinite(getattr(self, name)))}")
        _positive(self, "phi", strict=True)
        if np.any(self.phi >= 1.0):
            raise TableError("phi", f"volume fraction >= 1 in row {_first_bad(self.phi >= 1.0)}")
        _positive(self, "rate", strict=True)
        _positive(self, "mu", strict=False)
        _positive(self, "p", strict=True)
        for name in OPTIONAL:
            v = getattr(self, name)
            if v is not None:
                ok = np.isnan(v) | (np.isfinite(v) & (v >= 0.0))
                if not np.all(ok):
                    raise TableError(name, f"must be >= 0 or NaN, row {_first_bad(~ok)}")

    # -- basic container protocol -------------------------------------------------------
    def __len__(self) -> int:
        return int(self.phi.size)

    @property
    def columns(self) -> tuple[str, ...]:
        return REQUIRED + tuple(c for c in OPTIONAL if getattr(self, c) is not None)

    def column(self, name: str) -> Array:
        if name not in REQUIRED + OPTIONAL:
            raise TableError(name, "unknown column")
        v = getattr(self, name)
        if v is None:
            raise TableError(name, "column not present in this table")
        return v

    def has(self, name: str) -> bool:
        """True if optional column ``name`` is present and has no NaN."""
        v = getattr(self, name, None)
        return v is not None and bool(np.all(np.isfinite(v)))

    # -- derived quantities -------------------------------------------------------------
    @property
    def eta(self) -> Array:
        """Stress ratio ``tau / p``."""
        return self.tau / self.p

    @property
    def inertial_number(self) -> Array:
        """``I = rate / sqrt(p)``."""
        return self.rate / np.sqrt(self.p)

    @property
    def eta_err_uncorrelated(self) -> Array | None:
        """Standard error of eta from p_err and tau_err as if uncorrelated (an upper bound in dense flows), or None."""
        if self.p_err is None or self.tau_err is None:
            return None
        return np.abs(self.eta) * np.hypot(
            self.p_err / self.p, self.tau_err / np.abs(np.where(self.tau == 0, np.nan, self.tau))
        )

    # -- selection ----------------------------------------------------------------------
    def select(self, mask: ArrayLike) -> StateTable:
        """Rows where boolean ``mask`` is True (or the given integer indices)."""
        idx = np.asarray(mask)
        kw = {name: (None if getattr(self, name) is None else getattr(self, name)[idx]) for name in REQUIRED + OPTIONAL}
        return StateTable(**kw)

    def sorted(self) -> StateTable:
        """Rows ordered by (mu, phi, rate)."""
        return self.select(np.lexsort((self.rate, self.phi, self.mu)))

    def mus(self) -> Array:
        return np.unique(self.mu)

    def for_mu(self, mu: float | None = None, *, atol: float = 1e-9) -> StateTable:
        """Rows at friction ``mu``; with ``mu=None`` the table must hold a single mu."""
        mus = self.mus()
        if mu is None:
            if mus.size != 1:
                raise TableError("mu", f"table holds several friction coefficients {mus.tolist()}; choose one")
            return self
        sel = np.abs(self.mu - mu) <= atol
        if not np.any(sel):
            raise TableError("mu", f"no rows with mu = {mu}; table has {mus.tolist()}")
        return self.select(sel)

    def isochores(self, *, decimals: int = 10) -> list[tuple[float, float, NDArray[np.intp]]]:
        """``[(mu, phi, row indices sorted by rate), ...]`` grouping rows of equal (mu, phi)."""
        key_mu = np.round(self.mu, decimals)
        key_phi = np.round(self.phi, decimals)
        out = []
        for m, f in sorted(set(zip(key_mu.tolist(), key_phi.tolist(), strict=True))):
            idx = np.flatnonzero((key_mu == m) & (key_phi == f))
            idx = idx[np.argsort(self.rate[idx], kind="stable")]
            out.append((float(self.mu[idx[0]]), float(self.phi[idx[0]]), idx))
        return out

    def to_records(self) -> list[dict[str, float]]:
        cols = self.columns
        return [{c: float(getattr(self, c)[i]) for c in cols} for i in range(len(self))]

    def to_dict(self) -> dict[str, Array]:
        return {c: getattr(self, c) for c in self.columns}

    def replace(self, **changes: Any) -> StateTable:
        return dataclasses.replace(self, **changes)


def _first_bad(mask: NDArray[np.bool_]) -> int:
    return int(np.flatnonzero(mask)[0])


def _positive(t: StateTable, name: str, *, strict: bool) -> None:
    v = getattr(t, name)
    bad = v <= 0.0 if strict else v < 0.0
    if np.any(bad):
        op = ">" if strict else ">="
        raise TableError(name, f"must be {op} 0, got {v[bad][0]} in row {_first_bad(bad)}")


def from_records(records: Iterable[Mapping[str, Any] | Any]) -> StateTable:
    """Build a table from dicts or from objects with attributes ``phi, rate, mu, p, tau`` (+ optional)."""
    recs = list(records)
    if not recs:
        raise TableError(None, "no state points")
    cols: dict[str, list[float]] = {}
    for name in REQUIRED + OPTIONAL:
        vals = []
        present = False
        for i, r in enumerate(recs):
            if isinstance(r, Mapping):
                has, v = name in r, r.get(name)
            else:
                has, v = hasattr(r, name), getattr(r, name, None)
            if not has or v is None:
                if name in REQUIRED:
                    raise TableError(name, f"required column is missing (record {i})")
                vals.append(np.nan)
                continue
            present = True
            try:
                vals.append(float(v))
            except (TypeError, ValueError):
                raise TableError(name, f"non-numeric value {v!r} in record {i}") from None
        if present:
            cols[name] = vals
    return StateTable(**{k: np.asarray(v) for k, v in cols.items()})


class SkippedPointsWarning(UserWarning):
    """Some rows of a sweep's output were failed points and were left out."""


def as_table(
    data: StateTable | Iterable[Mapping[str, Any] | Any] | str | Path, *, where: Mapping[str, Any] | None = None
) -> StateTable:
    """Accept a table, a CSV or catalog path (with a scene selection ``where``), or records."""
    if isinstance(data, StateTable):
        return data
    if isinstance(data, (str, Path)):
        return load(data, where=where)
    return from_records(data)


def _limits() -> dict[str, float]:
    from ..homogeneity import BANDING_WARN, CLUSTERING_WARN, Q6_WARN

    return {"banding_index": BANDING_WARN, "clustering_index": CLUSTERING_WARN, "q6": Q6_WARN}


#: The homogeneity indices a sweep records, and the value above which each marks a flow that is
#: not homogeneous simple shear (the thresholds of the run's own warnings).
HOMOGENEITY_LIMITS: Mapping[str, float] = _limits()


def inhomogeneous_rows(cols: Mapping[str, ArrayLike]) -> NDArray[np.bool_]:
    """Rows whose flow was not homogeneous shear: by the run's own verdict where a ``warnings``
    column holds it (a band must also persist, which the stored index alone does not say), else
    by a recorded banding, clustering or Q6 index above its limit (NaN or absent: kept)."""
    from ..homogeneity import is_inhomogeneous

    n = len(np.asarray(cols["phi"]))
    if "warnings" in cols:
        return np.array([is_inhomogeneous(str(w)) for w in np.asarray(cols["warnings"], dtype=object)], dtype=bool)
    bad = np.zeros(n, dtype=bool)
    for name, limit in HOMOGENEITY_LIMITS.items():
        if name in cols:
            with np.errstate(invalid="ignore"):
                bad |= np.asarray(cols[name], dtype=float) > limit
    return bad


def _drop_inhomogeneous(cols: dict[str, Any], source: str, keep: bool) -> dict[str, Any]:
    """``cols`` without the inhomogeneous rows (see the module's docstring), said in a warning;
    a selection with nothing left is an error."""
    bad = inhomogeneous_rows(cols)
    if keep or not np.any(bad):
        return cols
    which = ", ".join(
        f"phi={float(np.asarray(cols['phi'])[i]):g} rate={float(np.asarray(cols['rate'])[i]):g} "
        f"mu={float(np.asarray(cols['mu'])[i]):g}"
        for i in np.flatnonzero(bad)
    )
    warnings.warn(
        f"{source}: left out {int(bad.sum())} point(s) whose flow was not homogeneous "
        f"(banding, clustering or crystallisation: the run's verdict, or an index past "
        f"{dict(HOMOGENEITY_LIMITS)}): {which}",
        SkippedPointsWarning,
        stacklevel=4,
    )
    if np.all(bad):
        raise TableError(None, f"{source}: every selected point had an inhomogeneous flow")
    return {k: np.asarray(v)[~bad] for k, v in cols.items()}


def drop_superseded(cols: dict[str, Any], source: str) -> dict[str, Any]:
    """``cols`` without the runs measured again with a start-up floor.

    A point run with ``discard_strain`` > 0 (the rule since that field exists) supersedes a run of
    the same state point and seed made with the MSER cut alone (``discard_strain`` 0 or absent),
    whose mean can keep a few per cent of the start-up tail (docs/tradeoff.md, "The start-up
    tail").  Said in a warning."""
    if "discard_strain" not in cols:
        return cols
    from ..catalog import CONFIG_COLUMNS
    from ..sweep.records import superseded

    names = [c for c in CONFIG_COLUMNS.values() if c in cols and c != "threads"]
    idents = list(zip(*(np.asarray(cols[c]).tolist() for c in names), strict=True))
    drop = np.array(superseded(idents, np.asarray(cols["discard_strain"], dtype=float).tolist()), dtype=bool)
    if not np.any(drop):
        return cols
    warnings.warn(
        f"{source}: {int(drop.sum())} point(s) measured again with a start-up floor; "
        "their records cut by MSER alone are left out",
        SkippedPointsWarning,
        stacklevel=4,
    )
    return {k: np.asarray(v)[~drop] for k, v in cols.items()}


def load(path: str | Path, *, where: Mapping[str, Any] | None = None, keep_inhomogeneous: bool = False) -> StateTable:
    """A table from a CSV file, a sweep catalog (by its suffix ``.sqlite``/``.db``) or a
    folder of point records.

    ``where`` keeps the rows whose scene columns (:data:`SCENE`) have the given values; what
    is left must be one scene.  Points whose flow was not homogeneous are left out (with a
    warning) unless ``keep_inhomogeneous``.
    """
    if Path(path).is_dir():
        return load_records(path, where=where, keep_inhomogeneous=keep_inhomogeneous)
    if Path(path).suffix.lower() in (".sqlite", ".db"):
        return load_catalog(path, where=where, keep_inhomogeneous=keep_inhomogeneous)
    return load_csv(path, where=where, keep_inhomogeneous=keep_inhomogeneous)


def load_records(
    folder: str | Path, *, where: Mapping[str, Any] | None = None, keep_inhomogeneous: bool = False
) -> StateTable:
    """The points of a folder of records (``*.json.gz``, :mod:`jamrheo.sweep.records`).

    They go through a temporary catalog, so a folder gives exactly the table its catalog
    would (the same columns, scene checks and homogeneity verdicts).
    """
    import tempfile

    from ..catalog import Catalog
    from ..sweep.records import import_records

    folder = Path(folder)
    if not any(folder.glob("*.json.gz")):
        raise TableError(None, f"{folder} is a folder without point records (*.json.gz)")
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "records.sqlite"
        try:
            with Catalog(db, create=True) as cat:
                import_records(folder, cat)
        except (OSError, ValueError, KeyError) as exc:
            raise TableError(None, f"cannot read the records in {folder}: {exc}") from None
        return load_catalog(db, where=where, keep_inhomogeneous=keep_inhomogeneous, source=str(folder))


def scenes(cols: Mapping[str, NDArray[Any]]) -> dict[str, dict[Any, int]]:
    """For each scene column present, its values and how many rows have each."""
    out: dict[str, dict[Any, int]] = {}
    for name in SCENE:
        if name in cols:
            vals, counts = np.unique(np.asarray(cols[name]), return_counts=True)
            out[name] = {_plain(v): int(c) for v, c in zip(vals, counts, strict=True)}
    return out


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating, float)):
        return float(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    return str(v)


def select_scene(
    cols: dict[str, NDArray[Any]], where: Mapping[str, Any] | None, source: str
) -> dict[str, NDArray[Any]]:
    """Rows of one scene: apply ``where``, then refuse what still mixes scenes.

    ``cols`` are equal-length columns (at least ``phi``); ``where`` maps scene columns
    (:data:`SCENE`) to the value wanted; ``source`` names the data in error messages.  Returns
    the selected rows of every column.  Raises :class:`TableError` for a selection on a
    column that is not a scene column or is absent, when no row matches, and when the rows
    left still hold more than one value of a scene column.
    """
    n = len(cols["phi"])
    keep = np.ones(n, dtype=bool)
    for name, want in (where or {}).items():
        if name not in SCENE:
            raise TableError(name, f"cannot select on it (scene columns: {', '.join(SCENE)})")
        if name not in cols:
            raise TableError(name, f"{source} has no column {name!r} to select on")
        col = np.asarray(cols[name])
        if col.dtype == object:
            keep &= col == str(want)
        else:
            try:
                keep &= np.isclose(col.astype(float), float(want), rtol=1e-12, atol=0.0)
            except (TypeError, ValueError):
                raise TableError(name, f"selection value {want!r} is not a number") from None
    if not np.any(keep):
        raise TableError(next(iter(where or {"phi": 0})), f"no rows of {source} match {dict(where or {})}")
    cols = {k: np.asarray(v)[keep] for k, v in cols.items()}
    for name, values in scenes(cols).items():
        if len(values) > 1:
            listed = ", ".join(f"{v} ({c} rows)" for v, c in values.items())
            raise TableError(
                name,
                f"{source} mixes several scenes, {name} = {listed}; select one "
                f"(where={{'{name}': ...}}, or --where {name}=VALUE on the command line)",
            )
    return cols


def load_catalog(
    path: str | Path,
    *,
    where: Mapping[str, Any] | None = None,
    keep_inhomogeneous: bool = False,
    source: str | None = None,
) -> StateTable:
    """The done points of a sweep catalog as a table (one scene; see :func:`load`).

    ``source`` is the name messages give the data (default: ``path``).
    """
    from ..catalog import Catalog, CatalogError

    source = str(path) if source is None else source
    try:
        with Catalog(path) as cat:
            cols = cat.columns("done")
            failed = cat.counts()["failed"]
    except CatalogError as exc:
        raise TableError(None, str(exc)) from None
    if failed:
        warnings.warn(f"{source}: skipped {failed} failed point(s)", SkippedPointsWarning, stacklevel=3)
    if cols["phi"].size == 0:
        raise TableError(None, f"{source} has no done points")
    cols = select_scene(drop_superseded(cols, source), where, source)
    cols = _drop_inhomogeneous(cols, source, keep_inhomogeneous)
    return StateTable(**{k: cols[k] for k in REQUIRED + OPTIONAL if k in cols})


def load_csv(
    path: str | Path, *, where: Mapping[str, Any] | None = None, keep_inhomogeneous: bool = False
) -> StateTable:
    """Read a comma-separated table with a header line naming the columns."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise TableError(None, f"cannot read {path}: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise TableError(None, f"{path} is not a text table ({exc})") from None
    if not rows:
        raise TableError(None, f"{path} is empty (expected a header line with {', '.join(REQUIRED)})")
    header = [h.strip() for h in rows[0]]
    for name in REQUIRED:
        if name not in header:
            raise TableError(name, f"required column is missing from {path} (header: {', '.join(header)})")
    data = rows[1:]
    if not data:
        raise TableError(None, f"{path} has a header but no data rows")
    if "status" in header or "warnings" in header:  # a sweep's output: leave its failed points out
        data, skipped = _drop_failed(header, data)
        if skipped:
            warnings.warn(f"{path}: skipped {skipped} failed point(s)", SkippedPointsWarning, stacklevel=3)
        if not data:
            raise TableError(None, f"{path} holds no done points")
    cols: dict[str, NDArray[np.float64]] = {}
    for name in REQUIRED + OPTIONAL + tuple(HOMOGENEITY_LIMITS):
        if name not in header:
            continue
        j = header.index(name)
        vals = np.empty(len(data))
        for i, r in enumerate(data):
            s = r[j].strip() if j < len(r) else ""
            if s == "" or s.lower() == "nan":
                if name in REQUIRED:
                    raise TableError(name, f"empty value in data row {i + 1} of {path}")
                vals[i] = np.nan
                continue
            try:
                vals[i] = float(s)
            except ValueError:
                raise TableError(name, f"non-numeric value {s!r} in data row {i + 1} of {path}") from None
        cols[name] = vals
    if "warnings" in header:  # the runs' verdicts, text
        j = header.index("warnings")
        cols["warnings"] = np.asarray([r[j] if j < len(r) else "" for r in data], dtype=object)  # type: ignore[assignment]
    scene = {}
    for name in SCENE:
        if name in header:
            j = header.index(name)
            raw = [r[j].strip() if j < len(r) else "" for r in data]
            try:
                scene[name] = np.asarray([float(v) for v in raw])
            except ValueError:
                scene[name] = np.asarray(raw, dtype=object)
    if scene or where:
        kept = select_scene({**cols, **scene}, where, str(path))
        cols = {k: kept[k] for k in cols}
    cols = _drop_inhomogeneous(cols, str(path), keep_inhomogeneous)
    return StateTable(**{k: v for k, v in cols.items() if k in REQUIRED + OPTIONAL})


def _drop_failed(header: list[str], data: list[list[str]]) -> tuple[list[list[str]], int]:
    st = header.index("status") if "status" in header else None
    req = [header.index(n) for n in REQUIRED]

    def failed(r: list[str]) -> bool:
        if st is not None and st < len(r) and r[st].strip() == "failed":
            return True
        return any(j >= len(r) or r[j].strip().lower() in ("", "nan") for j in req)

    kept = [r for r in data if not failed(r)]
    return kept, len(data) - len(kept)


def save_csv(table: StateTable, path: str | Path) -> Path:
    """Write ``table`` as CSV (present columns only, full float precision)."""
    path = Path(path)
    cols = table.columns
    arr = np.column_stack([getattr(table, c) for c in cols])
    np.savetxt(path, arr, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    return path
