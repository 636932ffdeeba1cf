"""Local pressure exponent ``m = d ln p / d ln gamma_hat`` per isochore and the regime of each row.

Slopes are finite differences in (ln gamma_hat, ln p) along each isochore (rows of equal mu
and phi, sorted by rate): the second-order three-point formula for unequal spacing at
interior points, a two-point one-sided difference at the ends; an isochore with a single
rate gives NaN.  If ``p_err`` is present the slope error is propagated linearly from the
relative errors ``p_err / p`` (independent points), otherwise it is NaN.

Classification thresholds.  With the paper's w = +-1 blends the model's local slope is the
contribution-weighted mean of the asymptotic slopes 0, m* and 2 (see
``jamrheo.analysis.model.local_slope``); two contributions are equal exactly at the midpoints
``m*/2`` and ``(m* + 2)/2``.  So we class

* ``m <  m*/2``              quasi-static  (0.25 for Hookean m* = 1/2),
* ``m*/2 <= m < (m*+2)/2``   intermediate,
* ``m >= (m* + 2)/2``        inertial      (1.25 for Hookean),

which for model data agrees with "which contribution dominates" (``jamrheo.analysis.model.regime``).
Pass ``m_star=0.75`` for Hertzian data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import INERTIAL, INTERMEDIATE, QUASI_STATIC
from .table import StateTable

__all__ = ["UNDETERMINED", "thresholds", "classify_slope", "SlopeResult", "local_slopes", "log_derivative"]

UNDETERMINED = "undetermined"


def thresholds(m_star: float = 0.5) -> tuple[float, float]:
    """``(m*/2, (m*+2)/2)``: the QS/intermediate and intermediate/inertial boundaries."""
    if not 0.0 < m_star < 2.0:
        raise ValueError(f"m_star: must lie in (0, 2), got {m_star}")
    return 0.5 * m_star, 0.5 * (m_star + 2.0)


def classify_slope(m: ArrayLike, m_star: float = 0.5) -> NDArray[np.str_]:
    """Regime name for each slope (NaN -> "undetermined")."""
    lo, hi = thresholds(m_star)
    m_a = np.asarray(m, dtype=float)
    out = np.full(m_a.shape, UNDETERMINED, dtype=object)
    fin = np.isfinite(m_a)
    out[fin & (m_a < lo)] = QUASI_STATIC
    out[fin & (m_a >= lo) & (m_a < hi)] = INTERMEDIATE
    out[fin & (m_a >= hi)] = INERTIAL
    return out.astype(str)


def log_derivative(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``dy/dx`` at every node of increasing ``x`` and the coefficient matrix ``C`` with ``dy/dx = C @ y``.

    Three-point centred (unequal spacing) inside, two-point at the ends.
    """
    n = x.size
    C = np.zeros((n, n))
    if n < 2:
        return np.full(n, np.nan), C
    if np.any(np.diff(x) <= 0):
        raise ValueError("rate: repeated rates on one isochore; average them first")
    h0 = x[1] - x[0]
    C[0, 0], C[0, 1] = -1.0 / h0, 1.0 / h0
    hn = x[-1] - x[-2]
    C[-1, -2], C[-1, -1] = -1.0 / hn, 1.0 / hn
    for i in range(1, n - 1):
        h1, h2 = x[i] - x[i - 1], x[i + 1] - x[i]
        C[i, i - 1] = -h2 / (h1 * (h1 + h2))
        C[i, i] = (h2 - h1) / (h1 * h2)
        C[i, i + 1] = h1 / (h2 * (h1 + h2))
    return C @ y, C


@dataclass(frozen=True)
class SlopeResult:
    """Per-row slope, its error and regime, aligned with the rows of the input table."""

    slope: NDArray[np.float64]
    slope_err: NDArray[np.float64]
    regime: NDArray[np.str_]
    m_star: float

    def counts(self) -> dict[str, int]:
        names, n = np.unique(self.regime, return_counts=True)
        return {str(k): int(v) for k, v in zip(names, n, strict=True)}


def local_slopes(table: StateTable, *, m_star: float = 0.5) -> SlopeResult:
    """Local slope and regime of every row of ``table`` (see module docstring)."""
    slope = np.full(len(table), np.nan)
    err = np.full(len(table), np.nan)
    has_err = table.has("p_err")
    for _mu, _phi, idx in table.isochores():
        x = np.log(table.rate[idx])
        y = np.log(table.p[idx])
        m, C = log_derivative(x, y)
        slope[idx] = m
        if has_err and idx.size >= 2:
            s = table.p_err[idx] / table.p[idx]
            err[idx] = np.sqrt((C**2) @ (s**2))
    return SlopeResult(slope=slope, slope_err=err, regime=classify_slope(slope, m_star), m_star=m_star)
