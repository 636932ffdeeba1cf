"""How far a run's stated error undercounts the seed-to-seed scatter of its mean, as a function of
the run's length: a random-effects fit over groups of seeds.

A group is one setting run with k + 1 seeds; its observed ``q = var(means) / mean(stated err^2)``
estimates r^2, the square of the group's true ratio of scatter to stated error, with the sampling
law ``q = r^2 chi2_k / k`` when the means are normal.  Over groups, ``ln r`` is taken normal about
a line in ``x = ln(N strain / ref)`` (a run's particle-strains, a count of its independent
samples):

    ln r = ln r_ref + slope x + spread z,    z ~ N(0, 1)

fitted by maximum likelihood with the normal integrated out on fixed quadrature nodes.  Why the
trend: sequentially stopped runs near phi_c scatter by more than their blocking errors say, and the
shorter (in particle-strains) the more; with the trend fitted, the spread between groups left is
not resolved there (docs/tradeoff.md).  :meth:`HonestyTrend.upper` is the factor that bounds the
groups (a quantile of r), not their mean.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import optimize, stats

__all__ = ["HonestyGroup", "HonestyTrend", "fit_trend", "tail_probability", "variance_ratio", "REF_PARTICLE_STRAINS"]

#: Particle-strains at which the trend's intercept is quoted: N = 2000 over 10 strains.
REF_PARTICLE_STRAINS = 2.0e4
#: Quadrature of the between-group normal (nodes in units of its standard deviation, weights).
_Z = np.linspace(-6.0, 6.0, 241)
_W = stats.norm.pdf(_Z) / stats.norm.pdf(_Z).sum()
#: ln of the spread held for a fit without one (exp of it is 1e-13: no spread).
_NO_SPREAD = -30.0


def variance_ratio(means: Sequence[float], errors: Sequence[float]) -> float:
    """A group's q: the seed variance of its means (ddof 1) over the mean square of their stated errors."""
    v, e = np.asarray(means, dtype=float), np.asarray(errors, dtype=float)
    return float(v.var(ddof=1) / np.mean(e**2))


@dataclass(frozen=True)
class HonestyGroup:
    """One setting run with ``seeds`` seeds: ``q`` = var(means) / mean(stated err^2), and the run's
    median ``n`` and ``strain``."""

    q: float
    seeds: int
    n: float
    strain: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.q) and self.q >= 0):
            raise ValueError(f"HonestyGroup: q must be finite and >= 0, got {self.q!r}")
        if self.seeds < 2:
            raise ValueError(f"HonestyGroup: seeds must be >= 2, got {self.seeds!r}")
        if not (self.n > 0 and self.strain > 0):
            raise ValueError(f"HonestyGroup: n and strain must be positive, got {self.n!r}, {self.strain!r}")


@dataclass(frozen=True)
class HonestyTrend:
    """The fitted law of r; ``slope_err`` from the likelihood's curvature (NaN where not fitted)."""

    r_ref: float
    slope: float
    slope_err: float
    spread: float  # standard deviation of ln r between groups
    nll: float
    groups: int
    ref_particle_strains: float = REF_PARTICLE_STRAINS

    def median(self, n: float, strain: float) -> float:
        """The median true ratio r at a run of ``n`` spheres over ``strain``."""
        return self.r_ref * (n * strain / self.ref_particle_strains) ** self.slope

    def upper(self, n: float, strain: float, quantile: float = 0.9) -> float:
        """The ``quantile`` of the true ratio r between groups at a run of ``n`` spheres over ``strain``."""
        return self.median(n, strain) * math.exp(float(stats.norm.ppf(quantile)) * self.spread)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> HonestyTrend:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def _columns(groups: Sequence[HonestyGroup], trend: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.array([g.q for g in groups], dtype=float)
    k = np.array([g.seeds - 1 for g in groups], dtype=float)
    x = np.log([g.n * g.strain / REF_PARTICLE_STRAINS for g in groups])
    design = np.c_[np.ones(len(groups)), x] if trend else np.ones((len(groups), 1))
    return q, k, design


def _ln_r2(theta: np.ndarray, design: np.ndarray) -> np.ndarray:
    """ln r^2 of each group (row) at every quadrature node: the line plus the spread exp(theta[-1])."""
    return (design @ theta[:-1])[:, None] + math.exp(theta[-1]) * _Z[None, :]


def _nll(theta: np.ndarray, q: np.ndarray, k: np.ndarray, design: np.ndarray) -> float:
    r2 = np.exp(_ln_r2(theta, design))
    kk = k[:, None]
    dens = stats.chi2.pdf(q[:, None] * kk / r2, kk) * kk / r2
    return float(-np.log(np.maximum(dens @ _W, 1e-300)).sum())


def _curvature_err(theta: np.ndarray, q: np.ndarray, k: np.ndarray, design: np.ndarray, i: int) -> float:
    """Standard error of theta[i] from the inverse of the likelihood's Hessian (central differences)."""
    h, m = 1e-3, theta.size
    hess = np.empty((m, m))
    eye = np.eye(m) * h
    for a in range(m):
        for b in range(m):
            hess[a, b] = (
                _nll(theta + eye[a] + eye[b], q, k, design)
                - _nll(theta + eye[a] - eye[b], q, k, design)
                - _nll(theta - eye[a] + eye[b], q, k, design)
                + _nll(theta - eye[a] - eye[b], q, k, design)
            ) / (4 * h * h)
    return math.sqrt(max(float(np.linalg.pinv(hess)[i, i]), 0.0))


def fit_trend(groups: Sequence[HonestyGroup], *, trend: bool = True, spread: bool = True) -> HonestyTrend:
    """Maximum-likelihood fit of ln r to ``groups`` (the slope held at 0 without ``trend``, the spread
    at 0 without ``spread``; twice the difference of ``nll`` between nested fits is the usual test)."""
    if len(groups) < (3 if trend else 2):
        raise ValueError(f"fit_trend: {len(groups)} groups are too few")
    q, k, design = _columns(groups, trend)
    line0 = np.r_[math.log(max(float(q.mean()), 1e-12)), np.zeros(design.shape[1] - 1)]

    def full(t: np.ndarray) -> np.ndarray:  # the free parameters, with the spread held where it is not
        return t if spread else np.r_[t, _NO_SPREAD]

    starts = [np.r_[line0, ls0] for ls0 in (-3.0, -1.0, 0.0)] if spread else [line0]
    fits = [
        optimize.minimize(lambda t: _nll(full(t), q, k, design), s, method="Nelder-Mead", options={"maxiter": 4000})
        for s in starts
    ]
    best = min(fits, key=lambda r: r.fun)
    theta, fun = full(best.x), float(best.fun)
    # the slope's error where the fit has one and a spread to profile with it (a fit without a
    # spread is only a null model for the likelihood-ratio test)
    slope_err = _curvature_err(theta, q, k, design, 1) / 2 if trend and spread else math.nan
    return HonestyTrend(
        r_ref=math.exp(theta[0] / 2),
        slope=float(theta[1] / 2) if trend else 0.0,
        slope_err=slope_err,
        spread=math.exp(theta[-1]) / 2,
        nll=fun,
        groups=len(groups),
    )


def tail_probability(fit: HonestyTrend, group: HonestyGroup) -> float:
    """P(q >= the group's) under ``fit``: uniform over groups the fit describes (a check out of sample)."""
    k = group.seeds - 1
    ln_r = math.log(fit.median(group.n, group.strain)) + fit.spread * _Z
    return float(_W @ stats.chi2.sf(group.q * k / np.exp(2 * ln_r), k))
