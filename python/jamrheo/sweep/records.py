"""Records: one gzip JSON file a done point (its configuration, run control, result, series and
provenance), the durable copy of a sweep that a repository keeps.

A catalog is a working file (SQLite, binary, not for version control); its records are small,
written once, and rebuild it anywhere: :func:`import_records` puts every recorded point into a
catalog as done, so a sweep started on a fresh checkout runs only what is missing. The
reproduction campaign keeps its points this way (``bench/results/reproduction/points``), and
``jamrheo tradeoff run --records DIR`` does the same for a tradeoff study.

A point still running when a session ends would start over in the next one. Its run checkpoint
can be kept too (:func:`save_inflight`, beside the records) and put back into the sweep's work
folder before the sweep starts again (:func:`restore_inflight`), so a long point loses at most
the time since its last save.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import shutil
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._json import json_safe
from ..catalog import Catalog
from ..config import ShearConfig
from .points import Point
from .worker import CHECKPOINT, POINT

__all__ = [
    "write_record",
    "import_records",
    "iter_records",
    "read_records",
    "save_inflight",
    "restore_inflight",
    "superseded",
    "identity",
]

#: A point's files in a sweep's work folder that a saved in-flight point keeps.
_INFLIGHT = (POINT, CHECKPOINT)
#: What makes two runs the same measurement but for their run control.
_IDENTITY_FIELDS = tuple(f.name for f in dataclasses.fields(ShearConfig) if f.init and f.name != "threads")


def _plain(v: Any) -> Any:
    """A value as a hashable plain Python scalar (numpy scalars and floats compare by value; NaN
    is None)."""
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, float) and v != v:  # NaN equals nothing, not even itself
        return None
    return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


def write_record(folder: Path, key: str, cat: Catalog) -> Path:
    """Write the record of the done point ``key`` (its result and series) into ``folder``."""
    row = next(r for r in cat.rows() if r["key"] == key)
    rec = {
        "key": key,
        "config": json.loads(row["config"]),
        "control": json.loads(row["control"]),
        "result": json.loads(row["summary"]),
        "series": {k: v.tolist() for k, v in cat.series(key).items()},
        "provenance": {
            k: row[k]
            for k in ("engine_version", "package_version", "host", "started_at", "ended_at", "cpu_s", "attempts")
        },
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{key}.json.gz"
    tmp = path.with_suffix(".tmp")
    with gzip.open(tmp, "wt", encoding="utf-8") as fh:
        json.dump(json_safe(rec), fh, allow_nan=False)
    tmp.replace(path)
    return path


def import_records(folder: Path, cat: Catalog) -> int:
    """Record in ``cat`` every point of ``folder`` it does not have as done; returns how many."""
    have = cat.statuses()
    n = 0
    for rec in iter_records(folder):
        if have.get(rec["key"]) == "done":
            continue
        pt = Point.from_spec(rec)
        if pt.key != rec["key"]:
            raise ValueError(f"{folder}: record {rec['key']}: key does not match its config and control")
        cat.add([pt])
        cat.finish(pt.key, {**rec["result"], "series": rec["series"]})
        n += 1
    return n


def iter_records(folder: str | Path) -> Iterator[dict]:
    """Every record of ``folder`` as stored (``key``, ``config``, ``control``, ``result``,
    ``series``), in file-name order."""
    for path in sorted(Path(folder).glob("*.json.gz")):
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            yield json.load(fh)


def superseded(idents: Sequence[Sequence[Any]], floors: Sequence[float | None]) -> list[bool]:
    """Which runs a later measurement replaces: those with no start-up floor (``discard_strain``
    0, None or NaN: the MSER cut alone) whose identity (state point and seed: a run's values of
    the same fields, in the same order) also has a run with one.  The same trajectory measured
    over a later window; docs/tradeoff.md, "The start-up tail"."""
    keys = [tuple(_plain(v) for v in ident) for ident in idents]
    flo = [0.0 if not f or f != f else float(f) for f in floors]
    floored = {k for k, f in zip(keys, flo, strict=True) if f > 0}
    return [f == 0 and k in floored for k, f in zip(keys, flo, strict=True)]


def identity(row: Mapping[str, Any]) -> tuple:
    """A run's state point and seed from a flat row (the ShearConfig fields but ``threads``)."""
    return tuple(row.get(f) for f in _IDENTITY_FIELDS)


def read_records(folder: str | Path) -> list[dict]:
    """Every record of ``folder`` with a result, as one flat row (control, result, config keys;
    config last, so its fields win): what analysis of saved runs reads without a catalog."""
    return [{**rec["control"], **rec["result"], **rec["config"]} for rec in iter_records(folder) if rec.get("result")]


def save_inflight(workdir: Path, inflight: Path, records: Path) -> list[str]:
    """Copy the checkpoint of every point running in ``workdir`` into ``inflight/<key>/``, drop
    saved points that have a record in ``records`` now, and return the keys saved.  A saved
    point whose work folder has no checkpoint yet is kept as it is."""
    saved = []
    for folder in sorted(p for p in Path(workdir).glob("*") if p.is_dir()):
        if not all((folder / f).exists() for f in _INFLIGHT):
            continue
        dst = inflight / folder.name
        dst.mkdir(parents=True, exist_ok=True)
        for f in _INFLIGHT:
            tmp = dst / f".{f}.tmp"
            shutil.copyfile(folder / f, tmp)  # the worker replaces its files whole: a copy is one version
            tmp.replace(dst / f)
        saved.append(folder.name)
    if inflight.exists():
        for dst in sorted(p for p in inflight.glob("*") if p.is_dir()):
            if (records / f"{dst.name}.json.gz").exists():
                shutil.rmtree(dst)
    return saved


def restore_inflight(inflight: Path, workdir: Path, records: Path) -> list[str]:
    """Put each saved in-flight point without a record back into ``workdir`` (where its worker
    resumes from the checkpoint), unless the work folder already holds a checkpoint of its own;
    returns the keys restored.  A saved folder whose point does not match its key is refused."""
    restored = []
    if not inflight.exists():
        return restored
    for src in sorted(p for p in inflight.glob("*") if p.is_dir()):
        key = src.name
        if (records / f"{key}.json.gz").exists() or not all((src / f).exists() for f in _INFLIGHT):
            continue
        spec = json.loads((src / POINT).read_text(encoding="utf-8"))
        if Point.from_spec(spec).key != key:
            raise ValueError(f"{src}: its {POINT} does not describe the point {key}")
        dst = Path(workdir) / key  # the pool's point_folder
        if (dst / CHECKPOINT).exists():
            continue
        dst.mkdir(parents=True, exist_ok=True)
        for f in _INFLIGHT:
            shutil.copyfile(src / f, dst / f)
        restored.append(key)
    return restored
