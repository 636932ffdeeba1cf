"""A sweep's unit of work: one state point with its run control, and its identity."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .._json import json_safe
from ..config import LEGACY_DISCARD_STRAIN, RunControl, ShearConfig, invalid_parameter

__all__ = ["Point", "Snapshots", "grid", "as_point", "CONFIG_FIELDS", "CONTROL_FIELDS"]

CONFIG_FIELDS = frozenset(f.name for f in dataclasses.fields(ShearConfig) if f.init)
CONTROL_FIELDS = frozenset(f.name for f in dataclasses.fields(RunControl))
#: Wall seconds between two run checkpoints of a point in flight (it lives here, not in
#: ``worker``, so that importing the package does not import the module ``python -m`` runs).
DEFAULT_CHECKPOINT_EVERY_S = 180.0
#: Configuration fields that never change a run's answer (not part of its identity).
_NOT_IDENTITY = frozenset({"threads"})


@dataclass(frozen=True)
class Snapshots:
    """Write an extended-XYZ frame every ``every`` units of strain into ``folder``."""

    folder: str
    every: float

    def __post_init__(self) -> None:
        if not isinstance(self.folder, str) or not self.folder:
            raise invalid_parameter("snapshots", self.folder, "must be a folder path")
        e = self.every
        if isinstance(e, bool) or not isinstance(e, numbers.Real) or not 0 < e < float("inf"):
            raise invalid_parameter("snapshot_every", e, "must be a positive finite strain")


@dataclass(frozen=True)
class Point:
    """One state point of a sweep: what is simulated and how long it runs."""

    config: ShearConfig
    control: RunControl = RunControl()
    snapshots: Snapshots | None = None

    def __post_init__(self) -> None:
        if self.config.rate == 0:  # as shear() refuses it, before the sweep starts
            raise invalid_parameter("rate", self.config.rate, "a shear run needs a non-zero shear rate")

    @property
    def key(self) -> str:
        """Identity of the point: a hash of every field that can change its answer.

        Two points with the same key are the same measurement; a sweep runs
        each key once.  ``threads`` is left out (it never changes the bits);
        the run control is in (another strain cap is another measurement).
        """
        cfg = {k: v for k, v in self.config.to_dict().items() if k not in _NOT_IDENTITY}
        ctl = self.control.to_dict()
        if ctl["discard_strain"] == LEGACY_DISCARD_STRAIN:  # keys made before the field stay valid
            del ctl["discard_strain"]
        text = json.dumps(json_safe({"config": cfg, "control": ctl}), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def label(self) -> str:
        c = self.config
        return (
            f"phi={c.phi:g} rate={c.rate:g} mu={c.mu:g} e={c.e if c.e is not None else 'gamma_n'} "
            f"{c.contact} n={c.n} seed={c.seed}"
        )

    def spec(self) -> dict[str, Any]:
        """JSON-ready description (what a worker needs to run the point)."""
        out: dict[str, Any] = {"key": self.key, "config": self.config.to_dict(), "control": self.control.to_dict()}
        if self.snapshots is not None:
            out["snapshots"] = dataclasses.asdict(self.snapshots)
        return out

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any]) -> Point:
        snaps = spec.get("snapshots")
        return cls(
            ShearConfig.from_dict(spec["config"]),
            RunControl.from_dict(spec["control"]),
            Snapshots(**snaps) if snaps else None,
        )


def as_point(p: Point | Mapping[str, Any], control: RunControl | None = None) -> Point:
    """A Point from a Point or from one flat mapping of config and run-control keys."""
    if isinstance(p, Point):
        return p
    unknown = set(p) - CONFIG_FIELDS - CONTROL_FIELDS
    if unknown:
        name = sorted(unknown)[0]
        raise invalid_parameter(name, p[name], "not a ShearConfig field nor a run-control setting")
    base = control.to_dict() if control is not None else {}
    ctl = RunControl(**{**base, **{k: v for k, v in p.items() if k in CONTROL_FIELDS}})
    return Point(ShearConfig(**{k: v for k, v in p.items() if k in CONFIG_FIELDS}), ctl)


def _seq(name: str, v: Any) -> list[Any]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
        return [v]
    out = list(v)
    if not out:
        raise invalid_parameter(name, "[]", "every axis needs at least one value")
    return out


def grid(
    phi: Iterable[float] | float,
    rate: Iterable[float] | float,
    *,
    mu: Iterable[float] | float = (0.5,),
    e: Iterable[float] | float = (0.7,),
    contact: Iterable[str] | str = ("hooke",),
    n: Iterable[int] | int = (2000,),
    seed: Iterable[int] | int = (1,),
    control: RunControl | None = None,
    **common: Any,
) -> list[Point]:
    """Cartesian product of the axes as a list of points (validated).

    ``common`` holds any other :class:`ShearConfig` field (``polydispersity``,
    ``dt_over_tc``, ...) or run-control setting (``rel_err``, ``max_strain``,
    ...), applied to every point.  ``seed`` may list several seeds: replicates.
    Points come cheapest first within each (contact, mu, e): high rates
    before low ones, since a unit of strain costs 1/rate steps.
    """
    axes = {
        name: _seq(name, v)
        for name, v in (
            ("contact", contact),
            ("mu", mu),
            ("e", e),
            ("n", n),
            ("seed", seed),
            ("rate", rate),
            ("phi", phi),
        )
    }
    axes["rate"] = sorted(axes["rate"], key=lambda r: -abs(r))
    pts = []
    for combo in itertools.product(*axes.values()):
        kw = dict(zip(axes, combo, strict=True))
        pts.append(as_point({**common, **kw}, control))
    return pts
