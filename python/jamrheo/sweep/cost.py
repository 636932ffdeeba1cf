"""What a point costs: particle-steps ~ N x strain / (rate x dt), at a measured speed.

The strain a point needs is unknown before it runs (the stopping rule decides),
so the model takes the median fraction of its strain cap that finished points
used, and the median speed they ran at; with nothing measured yet, priors.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .points import Point

__all__ = ["CostModel"]

#: Priors until a catalog has measurements: particle-steps per core-second on
#: one thread, and the fraction of the strain cap a run uses.
PRIOR_SPEED = 1.0e7
PRIOR_STRAIN_FRACTION = 0.5


@dataclass(frozen=True)
class CostModel:
    speed: float = PRIOR_SPEED
    strain_fraction: float = PRIOR_STRAIN_FRACTION
    measured: int = 0

    @classmethod
    def from_rows(cls, rows: Iterable[Mapping[str, Any]]) -> CostModel:
        """Fit the two numbers to done points (rows with strain, max_strain, particle_steps_per_s)."""
        speeds, fracs = [], []
        for r in rows:
            s, cap, v = r.get("strain"), r.get("max_strain"), r.get("particle_steps_per_s")
            if _finite(v) and v > 0:
                speeds.append(float(v))
            if _finite(s) and _finite(cap) and cap > 0:
                fracs.append(min(1.0, float(s) / float(cap)))
        if not speeds:
            return cls()
        return cls(
            speed=_median(speeds),
            strain_fraction=_median(fracs) if fracs else PRIOR_STRAIN_FRACTION,
            measured=len(speeds),
        )

    def strain(self, point: Point) -> float:
        c = point.control
        return min(c.max_strain, max(min(c.min_strain, c.max_strain), self.strain_fraction * c.max_strain))

    def particle_steps(self, point: Point) -> float:
        cfg = point.config
        return cfg.n * self.strain(point) * cfg.steps_per_strain()

    def core_s(self, point: Point) -> float:
        """Predicted core-seconds of ``point``."""
        return self.particle_steps(point) / self.speed


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    k = len(xs) // 2
    return xs[k] if len(xs) % 2 else 0.5 * (xs[k - 1] + xs[k])
