"""Sweep plans: a TOML file listing the state points of a sweep.

::

    [config]            # ShearConfig fields for every point (optional)
    n = 2000
    [run]               # run control for every point (optional)
    rel_err = 0.02
    max_strain = 20

    [[grid]]            # a Cartesian product; any number of [[grid]] tables
    phi = [0.55, 0.58, 0.60]
    rate = [1e-2, 1e-3]
    mu = 0.5            # a scalar is an axis of one value
    seed = [1, 2]       # replicates
    max_strain = 10     # run control, config fields and snapshots per table
    snapshots = "frames"
    snapshot_every = 1.0

    [[point]]           # single points
    phi = 0.587
    rate = 3.2e-5
    max_strain = 4

Keys of a table override ``[config]`` and ``[run]``.  A bad key or value is
refused naming the key and its line.
"""

from __future__ import annotations

import itertools
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import invalid_parameter
from .points import CONFIG_FIELDS, CONTROL_FIELDS, Point, Snapshots, as_point

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = ["load_plan", "parse_plan", "PlanError"]

_TOP = {"config", "run", "grid", "point"}
_SNAP = {"snapshots", "snapshot_every"}


class PlanError(ValueError):
    """A plan that cannot be read; ``.key`` and ``.line`` say where."""

    def __init__(self, source: str, key: str | None, line: int | None, reason: str) -> None:
        where = f"{source}" + (f":{line}" if line else "") + (f": `{key}`" if key else "")
        super().__init__(f"invalid plan {where}: {reason}")
        self.key, self.line, self.reason = key, line, reason


def load_plan(path: str | os.PathLike[str]) -> list[Point]:
    """The points of the plan file at ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise PlanError(str(p), None, None, f"cannot read: {err}") from None
    return parse_plan(text, source=str(p))


def _tables(text: str) -> list[tuple[str, int, int]]:
    """(header name, first line, last line) of each table, in order (1-based lines)."""
    heads = [
        (m.group(1).strip(), text.count("\n", 0, m.start()) + 1)
        for m in re.finditer(r"^\s*\[\[?\s*([A-Za-z_.]+)\s*\]\]?", text, re.M)
    ]
    nlines = text.count("\n") + 1
    return [(name, line, heads[i + 1][1] - 1 if i + 1 < len(heads) else nlines) for i, (name, line) in enumerate(heads)]


def parse_plan(text: str, *, source: str = "<plan>") -> list[Point]:
    """The points of a plan given as TOML text."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        m = re.search(r"line (\d+)", str(err))
        raise PlanError(source, None, int(m.group(1)) if m else None, f"not valid TOML: {err}") from None
    tables = _tables(text)

    def line_of(section: str, index: int, key: str | None) -> int | None:
        spans = [t for t in tables if t[0] == section]
        if index >= len(spans):
            return None
        _, lo, hi = spans[index]
        if key is None:
            return lo
        lines = text.splitlines()
        for k in range(lo, min(hi, len(lines)) + 1):
            if re.match(rf"^\s*{re.escape(key)}\s*=", lines[k - 1]):
                return k
        return lo

    def top_line(key: str) -> int | None:
        for k, ln in enumerate(text.splitlines(), 1):
            if re.match(rf"^\s*{re.escape(key)}\s*=", ln):
                return k
        return None

    for key in doc:
        if key not in _TOP:
            raise PlanError(
                source,
                key,
                line_of(key, 0, None) or top_line(key),
                f"unknown section (expected {', '.join(sorted(_TOP))})",
            )
    base_cfg = _section(doc, "config", source, line_of)
    base_run = _section(doc, "run", source, line_of)
    for k in base_cfg:
        if k not in CONFIG_FIELDS:
            raise PlanError(source, k, line_of("config", 0, k), "not a ShearConfig field")
    for k in base_run:
        if k not in CONTROL_FIELDS:
            raise PlanError(
                source, k, line_of("run", 0, k), f"not a run-control setting ({', '.join(sorted(CONTROL_FIELDS))})"
            )
    points: list[Point] = []
    for kind in ("grid", "point"):
        entries = doc.get(kind, [])
        if not isinstance(entries, list):
            raise PlanError(source, kind, line_of(kind, 0, None), f"write [[{kind}]] (an array of tables)")
        for i, entry in enumerate(entries):
            for k in entry:
                if k not in CONFIG_FIELDS | CONTROL_FIELDS | _SNAP:
                    raise PlanError(
                        source,
                        k,
                        line_of(kind, i, k),
                        "not a ShearConfig field, a run-control setting or snapshots/snapshot_every",
                    )
            axes = {k: (v if isinstance(v, list) else [v]) for k, v in entry.items()}
            if kind == "point":
                for k, v in entry.items():
                    if isinstance(v, list):
                        raise PlanError(
                            source, k, line_of(kind, i, k), "a [[point]] takes single values (use [[grid]] for axes)"
                        )
            for k, v in axes.items():
                if not v:
                    raise PlanError(source, k, line_of(kind, i, k), "an empty axis")
                if k not in CONFIG_FIELDS and len(v) != 1:
                    raise PlanError(source, k, line_of(kind, i, k), "run control and snapshots take one value")
            names = list(axes)
            if "rate" in axes:  # cheapest first: high rates before low ones
                axes["rate"] = sorted(axes["rate"], key=lambda r: -abs(r) if isinstance(r, (int, float)) else 0)
            for combo in itertools.product(*(axes[k] for k in names)):
                kw = {**base_cfg, **base_run, **dict(zip(names, combo, strict=True))}
                snap = {k: kw.pop(k) for k in _SNAP if k in kw}
                try:
                    pt = as_point(kw)
                    if snap:
                        if set(snap) != _SNAP:
                            raise invalid_parameter("snapshots", snap, "give both snapshots and snapshot_every")
                        pt = Point(pt.config, pt.control, Snapshots(str(snap["snapshots"]), snap["snapshot_every"]))
                except (ValueError, TypeError) as err:
                    key = getattr(err, "parameter", None)
                    where = (
                        line_of(kind, i, key)
                        if key in entry
                        else (
                            line_of("config", 0, key)
                            if key in base_cfg
                            else line_of("run", 0, key)
                            if key in base_run
                            else line_of(kind, i, None)
                        )
                    )
                    raise PlanError(source, key, where, getattr(err, "reason", str(err))) from None
                points.append(pt)
    if not points:
        raise PlanError(source, None, None, "no points: add a [[grid]] or [[point]] table")
    return points


def _section(doc: Mapping[str, Any], name: str, source: str, line_of: Any) -> dict[str, Any]:
    sec = doc.get(name, {})
    if not isinstance(sec, dict):
        raise PlanError(source, name, line_of(name, 0, None), "must be a table")
    return dict(sec)
