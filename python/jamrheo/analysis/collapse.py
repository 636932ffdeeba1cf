"""Scaling collapses: pressure (Eq. 4, Figs. 5-6) and stress ratio (Fig. 8b).

Pressure collapse.  ``p* = p / |phi - phi_c|^a`` against ``gamma* = rate / |phi - phi_c|^b``
(rows exactly at phi_c are left out), one branch above and one below phi_c.

Collapse quality (a local-interpolation measure in the spirit of Bhattacharjee & Seno and
Houdayer & Hartmann).  In log space, ``x = ln gamma*``, ``y = ln p*``.  For every point i on
isochore j and every *other* isochore k of the same branch whose x-range contains x_i, the
residual ``d = y_i - Y_k(x_i)`` is taken against the straight-line interpolation of k between
its two bracketing points.  With relative errors ``s = p_err/p`` the residual is weighted by
``1 / (s_i^2 + Y-error^2)`` (the interpolated error of k), otherwise by 1.  The quality

    S = mean of weighted d^2 over all (point, other isochore) pairs

is computed per branch; ``collapse_quality`` pools both.  S = 0 for a perfect collapse.
Parameter pairs for which fewer than ``MIN_OVERLAP`` of the points overlap another isochore
get ``S = inf`` (otherwise pulling the curves apart would look like a good collapse).

Exponent uncertainties.  ``Q = N S / scale`` is treated as a chi2 in (a, b), where N is the
number of points that overlap and ``scale = S_min`` without errors (the scatter estimates the
noise) or ``max(1, S_min)`` with errors; ``cov = 2 H^-1`` from a quadratic fitted to Q on a
small grid around the minimum.  Counting each point once (not each pair) is an
approximation, stated as such.

Reported exponents (``collapse_exponents``).  a, b at a given phi_c with the curvature
errors above, plus their sensitivity to phi_c (the paper: "the values are sensitive to the
choice of phi_c"): the collapse is refitted at ``phi_c -+ phi_c_err`` and the larger change
of each exponent is ``a_phic_err``, ``b_phic_err``.  The paper's fixed values (2/3, 4/3
Hookean; 1, 4/3 Hertzian) are carried alongside.

Stress-ratio collapse (Fig. 8b).  ``eta* = eta - eta_s + eta_soft(gamma)`` against I, which
by Eq. 13 equals ``eta_hard(I) - eta_s = alpha_1 / ((I0/I)^beta_1 + 1)`` for model data.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from . import model
from .model import ModelParams
from .table import StateTable

__all__ = [
    "MIN_OVERLAP",
    "CollapseError",
    "Scaled",
    "scaled",
    "collapse_quality",
    "CollapseFit",
    "fit_collapse",
    "CollapseExponents",
    "collapse_exponents",
    "eta_star",
    "eta_star_model",
    "eta_collapse_rms",
]

Array = NDArray[np.float64]
Branch = Literal["both", "above", "below"]

MIN_OVERLAP = 0.3


class CollapseError(ValueError):
    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


@dataclass(frozen=True)
class Scaled:
    p_star: Array
    gamma_star: Array
    above: NDArray[np.bool_]
    rows: NDArray[np.intp]
    """Indices of the input rows kept (rows at phi == phi_c are dropped)."""


def scaled(table: StateTable, phi_c: float, a: float, b: float) -> Scaled:
    """Eq. 4 scaled variables for every row not exactly at phi_c."""
    dphi = np.abs(table.phi - phi_c)
    rows = np.flatnonzero(dphi > 0)
    d = dphi[rows]
    return Scaled(
        p_star=table.p[rows] / d**a, gamma_star=table.rate[rows] / d**b, above=table.phi[rows] > phi_c, rows=rows
    )


class _Prepared:
    """Per-branch isochore arrays in log space, reused across (a, b)."""

    def __init__(self, table: StateTable, phi_c: float, branch: Branch) -> None:
        self.groups: dict[bool, list[tuple[float, Array, Array, Array]]] = {True: [], False: []}
        has_err = table.has("p_err")
        for _mu, phi, idx in table.isochores():
            if phi == phi_c:
                continue
            up = phi > phi_c
            if (branch == "above" and not up) or (branch == "below" and up):
                continue
            ld = float(np.log(abs(phi - phi_c)))
            s = table.p_err[idx] / table.p[idx] if has_err else np.zeros(idx.size)
            self.groups[up].append((ld, np.log(table.rate[idx]), np.log(table.p[idx]), s))
        self.has_err = has_err
        self.n_points = sum(g[1].size for br in self.groups.values() for g in br)

    def residuals(self, a: float, b: float) -> tuple[float, int, int]:
        """(sum of weighted d^2, number of pairs, number of points with any overlap)."""
        total, npairs, nover = 0.0, 0, 0
        for curves in self.groups.values():
            xs = [lr - b * ld for ld, lr, _lp, _s in curves]
            ys = [lp - a * ld for ld, _lr, lp, _s in curves]
            ss = [s for *_r, s in curves]
            for j in range(len(curves)):
                covered = np.zeros(xs[j].size, dtype=bool)
                for k in range(len(curves)):
                    if k == j or xs[k].size < 2:
                        continue
                    inside = (xs[j] >= xs[k][0]) & (xs[j] <= xs[k][-1])
                    if not np.any(inside):
                        continue
                    xi = xs[j][inside]
                    d = ys[j][inside] - np.interp(xi, xs[k], ys[k])
                    if self.has_err:
                        w = ss[j][inside] ** 2 + np.interp(xi, xs[k], ss[k]) ** 2
                        total += float(np.sum(d * d / w))
                    else:
                        total += float(np.sum(d * d))
                    npairs += int(d.size)
                    covered |= inside
                nover += int(np.sum(covered))
        return total, npairs, nover

    def quality(self, a: float, b: float) -> tuple[float, int]:
        total, npairs, nover = self.residuals(a, b)
        if npairs == 0 or nover < MIN_OVERLAP * self.n_points:
            return float("inf"), nover
        return total / npairs, nover


def collapse_quality(table: StateTable, phi_c: float, a: float, b: float, *, branch: Branch = "both") -> float:
    """The quality S of the module docstring (0 = perfect collapse, inf = too little overlap)."""
    return _Prepared(table.for_mu(None), phi_c, branch).quality(a, b)[0]


@dataclass(frozen=True)
class CollapseFit:
    phi_c: float
    a: float
    b: float
    a_err: float
    b_err: float
    quality: float
    n_overlap: int
    branch: str

    @property
    def m_star(self) -> float:
        """``a / b``, the intermediate exponent implied by the collapse."""
        return self.a / self.b

    def to_dict(self) -> dict[str, float | str]:
        return {
            "phi_c": self.phi_c,
            "a": self.a,
            "a_err": self.a_err,
            "b": self.b,
            "b_err": self.b_err,
            "quality": self.quality,
            "n_overlap": self.n_overlap,
            "branch": self.branch,
        }


def fit_collapse(
    table: StateTable,
    phi_c: float,
    *,
    branch: Branch = "both",
    a_range: tuple[float, float] = (0.2, 1.6),
    b_range: tuple[float, float] = (0.5, 2.5),
    n_grid: int = 15,
) -> CollapseFit:
    """Exponents a, b minimising the collapse quality S at the given phi_c (see module docstring)."""
    t = table.for_mu(None)
    prep = _Prepared(t, phi_c, branch)
    n_curves = sum(len(v) for v in prep.groups.values())
    if n_curves < 2 or max(len(v) for v in prep.groups.values()) < 2:
        raise CollapseError("phi", f"need >= 2 isochores on one side of phi_c = {phi_c} ({branch}) to collapse")
    A = np.linspace(*a_range, n_grid)
    B = np.linspace(*b_range, n_grid)
    grid = np.array([[prep.quality(a, b)[0] for b in B] for a in A])
    if not np.any(np.isfinite(grid)):
        raise CollapseError("phi", "isochores never overlap in scaled variables: no collapse to measure")
    i, j = np.unravel_index(np.argmin(grid), grid.shape)
    a, b = _minimise(prep, float(A[i]), float(B[j]))
    s_min, nover = prep.quality(a, b)
    scale = max(1.0, s_min) if prep.has_err else s_min
    a_err, b_err = _errors(prep, a, b, s_min, nover, scale)
    return CollapseFit(
        phi_c=float(phi_c),
        a=a,
        b=b,
        a_err=a_err,
        b_err=b_err,
        quality=float(s_min),
        n_overlap=int(nover),
        branch=branch,
    )


@dataclass(frozen=True)
class CollapseExponents:
    """a, b found by the collapse at ``phi_c`` (see module docstring), next to the paper's fixed values."""

    fit: CollapseFit
    phi_c_err: float
    a_phic_err: float
    b_phic_err: float
    a_paper: float
    b_paper: float
    contact: str

    @property
    def a(self) -> float:
        return self.fit.a

    @property
    def b(self) -> float:
        return self.fit.b

    @property
    def a_err(self) -> float:
        return self.fit.a_err

    @property
    def b_err(self) -> float:
        return self.fit.b_err

    def to_dict(self) -> dict[str, float | str | int]:
        f = self.fit
        return {
            "phi_c": f.phi_c,
            "phi_c_err": self.phi_c_err,
            "a": f.a,
            "a_err": f.a_err,
            "a_phic_err": self.a_phic_err,
            "a_paper": self.a_paper,
            "b": f.b,
            "b_err": f.b_err,
            "b_phic_err": self.b_phic_err,
            "b_paper": self.b_paper,
            "m_star": f.m_star,
            "quality": f.quality,
            "n_overlap": f.n_overlap,
            "branch": f.branch,
            "contact": self.contact,
            "method": "collapse quality (Eq. 4) minimised at the fitted phi_c; a_err, b_err from its "
            "curvature; a_phic_err, b_phic_err from refits at phi_c -+ phi_c_err",
        }


def collapse_exponents(
    table: StateTable,
    phi_c: float,
    phi_c_err: float = 0.0,
    *,
    contact: model.Contact = "hooke",
    branch: Branch = "both",
) -> CollapseExponents:
    """The collapse exponents at ``phi_c`` with curvature errors and their phi_c sensitivity."""
    t = table.for_mu(None)
    f0 = fit_collapse(t, phi_c, branch=branch)
    da, db = 0.0, 0.0
    if phi_c_err > 0 and np.isfinite(phi_c_err):
        for pc in (phi_c - phi_c_err, phi_c + phi_c_err):
            prep = _Prepared(t, pc, branch)
            a1, b1 = _minimise(prep, f0.a, f0.b)  # a small shift of phi_c: start from the exponents found
            if not np.isfinite(prep.quality(a1, b1)[0]):
                da, db = float("nan"), float("nan")
                break
            da, db = max(da, abs(a1 - f0.a)), max(db, abs(b1 - f0.b))
    P = ModelParams.paper(float(np.clip(t.mu[0], 0.0, 1.0)), contact)
    return CollapseExponents(
        fit=f0,
        phi_c_err=float(phi_c_err),
        a_phic_err=float(da),
        b_phic_err=float(db),
        a_paper=float(P.a),
        b_paper=float(P.b),
        contact=contact,
    )


def _minimise(prep: _Prepared, a0: float, b0: float) -> tuple[float, float]:
    """Nelder-Mead on the quality S from (a0, b0)."""

    def f(x: Array) -> float:
        q = prep.quality(float(x[0]), float(x[1]))[0]
        return q if np.isfinite(q) else 1e300

    res = minimize(
        f, np.array([a0, b0]), method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-12, "maxiter": 2000}
    )
    return float(res.x[0]), float(res.x[1])


def _errors(prep: _Prepared, a: float, b: float, s_min: float, nover: int, scale: float) -> tuple[float, float]:
    """1-sigma errors from a quadratic fitted to Q = N S / scale on a grid around the minimum."""
    if scale <= 0.0 or not np.isfinite(scale):
        return 0.0, 0.0
    h = 0.02
    for _ in range(8):
        pts, vals = [], []
        for da in (-2, -1, 0, 1, 2):
            for db in (-2, -1, 0, 1, 2):
                q = prep.quality(a + da * h, b + db * h)[0]
                if np.isfinite(q):
                    pts.append((da * h, db * h))
                    vals.append(nover * (q - s_min) / scale)
        P = np.array(pts)
        V = np.array(vals)
        if P.shape[0] >= 10:
            X = np.column_stack([np.ones(len(P)), P[:, 0], P[:, 1], P[:, 0] ** 2, P[:, 0] * P[:, 1], P[:, 1] ** 2])
            c, *_ = np.linalg.lstsq(X, V, rcond=None)
            H = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
            if np.all(np.linalg.eigvalsh(H) > 0):
                cov = 2.0 * np.linalg.inv(H)
                ea, eb = float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))
                if max(ea, eb) < 5 * h or h < 1e-4:
                    if max(ea, eb) > 0.2 * h or h < 1e-4:
                        return ea, eb
                # re-centre the step on the observed width
                h = max(min(ea, eb), 1e-4)
                continue
        h *= 0.5
    return float("nan"), float("nan")


# -- stress ratio ---------------------------------------------------------------------
def eta_star(table: StateTable, params: ModelParams) -> tuple[Array, Array]:
    """``(I, eta*)`` with ``eta* = eta - eta_s + eta_soft(rate)`` (Fig. 8b)."""
    soft = np.asarray(model.eta_soft(table.rate, params=params))
    return table.inertial_number, table.eta - params.eta_s + soft


def eta_star_model(I: Array, params: ModelParams) -> Array:
    """The master curve ``eta_hard(I) - eta_s = alpha_1 / ((I0/I)^beta_1 + 1)``."""
    return np.asarray(model.eta_hard(I, params=params)) - params.eta_s


def eta_collapse_rms(table: StateTable, params: ModelParams) -> float:
    """RMS deviation of eta* from the master curve (absolute, in units of eta)."""
    I, es = eta_star(table, params)
    return float(np.sqrt(np.mean((es - eta_star_model(I, params)) ** 2)))
