"""Fit the model constants to a table of state points at one friction coefficient.

Two independent weighted least-squares problems (``scipy.optimize.least_squares``):

Pressure (Eqs. 7-10).  Residuals ``(ln p_model - ln p_obs) / s_i`` with ``s_i = p_err/p``
(the relative error) when ``p_err`` is given, else ``s_i = 1``.  Free parameters:
``phi_c, ln alpha_QS, ln alpha_Int, ln alpha_Inert``; with ``free_exponents`` also ``a`` and
``b`` (``m* = a/b`` is then tied to them by the collapse condition a = b m*); with
``free_blend`` also ``ln w_qs`` and ``ln(-w_inert)``.  Any parameter can be held with ``fixed``.
The fit is non-convex in phi_c (rows change branch as phi_c moves past them and
``|phi - phi_c|^-(2b-a)`` diverges), so phi_c is first *profiled*: on a grid of trial
values spanning the data the other parameters are fitted with phi_c held, and the lowest
local minima of that chi2 profile start full fits; the best one wins.

Stress ratio (Eqs. 11-13).  Residuals ``(ln eta_model - ln eta_obs) / s_i`` with ``s_i``
the relative error of eta from ``p_err`` and ``tau_err`` (uncorrelated) or 1; the
logarithm is continued linearly below ``eta_model = 1e-3 eta_obs`` so that iterates with
``eta_model <= 0`` stay defined.  ``I = rate / sqrt(p_obs)``.  ``eta_s, alpha_1, alpha_2`` are fitted
linearly (bounded >= 0), ``I0, beta_1, gamma_0, beta_2`` through their logarithms.
Several starts are tried.

Uncertainties.  ``cov = (J^T J)^-1 * scale`` with J the Jacobian of the weighted residuals
at the optimum.  ``scale = chi2_red`` when no errors are given (the scatter estimates s);
``scale = max(1, chi2_red)`` when they are (a misfit or underestimated errors inflate the
uncertainties; they are never shrunk below the stated errors).  For log-parametrised
constants ``err = value * sigma_ln``.  The phi_c error is the larger of the Jacobian one
and the half-width of the profile interval ``chi2(phi_c) - chi2_min <= scale``; if the
profile does not rise by ``scale`` inside the searched window the error is at least the
window half-width.  ``chi2_red = sum(r**2) / (n - k)``.

Refusals (``FitError`` naming the parameter): too few points; no rows on one side of
the fitted phi_c (alpha_QS or alpha_Inert undetermined); a contribution that never
carries ``MIN_SHARE`` of p at any row (data from too few regimes: its prefactor is
undetermined); the stress-ratio transitions not reached by the data; phi_c at the edge of
its search window; a numerically singular Jacobian (the parameter with the largest
weight in the null direction is named).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from . import model
from .model import ModelParams
from .table import StateTable

__all__ = [
    "FitError",
    "MIN_SHARE",
    "PressureFit",
    "StressRatioFit",
    "FitResult",
    "fit_pressure",
    "fit_stress_ratio",
    "fit",
    "pressure_profile",
]

Array = NDArray[np.float64]

MIN_SHARE = 0.1
"""A contribution must carry at least this share ``d ln p / d ln alpha_j`` of p at some row."""

_SINGULAR_RCOND = 1e-8
PRESSURE_KEYS = ("phi_c", "alpha_qs", "alpha_int", "alpha_inert", "a", "b", "w_qs", "w_inert")
STRESS_KEYS = ("eta_s", "I0", "alpha_1", "beta_1", "gamma_0", "alpha_2", "beta_2")


class FitError(ValueError):
    """The data cannot determine ``parameter``; the message says why."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


# -- generic helpers ------------------------------------------------------------------
def _covariance(J: Array, scale: float, names: Sequence[str]) -> Array:
    """``(J^T J)^-1 * scale`` via SVD of the column-normalised J; refuses singular problems."""
    norms = np.linalg.norm(J, axis=0)
    for k, nrm in enumerate(norms):
        if not np.isfinite(nrm) or nrm == 0.0:
            raise FitError(names[k], "the data do not depend on this parameter (zero Jacobian column)")
    Jn = J / norms
    _, s, Vt = np.linalg.svd(Jn, full_matrices=False)
    if s[-1] < _SINGULAR_RCOND * s[0]:
        k = int(np.argmax(np.abs(Vt[-1])))
        partners = [names[j] for j in np.argsort(-np.abs(Vt[-1]))[:3] if abs(Vt[-1][j]) > 0.2 and j != k]
        with_ = f" (degenerate with {', '.join(partners)})" if partners else ""
        raise FitError(names[k], f"singular Jacobian: the data cannot separate this parameter{with_}")
    cov_n = (Vt.T / s**2) @ Vt
    return cov_n / np.outer(norms, norms) * scale


def _scale(chi2_red: float, errors_given: bool) -> float:
    return max(1.0, chi2_red) if errors_given else chi2_red


@dataclass(frozen=True)
class _PartFit:
    """Fitted constants with 1-sigma errors (``errors[k]`` is 0 for held parameters)."""

    values: dict[str, float]
    errors: dict[str, float]
    chi2_red: float
    n: int
    dof: int
    errors_given: bool
    free: tuple[str, ...]


# -- pressure -------------------------------------------------------------------------
@dataclass(frozen=True)
class PressureFit(_PartFit):
    """Pressure constants, plus the chi^2 profile over phi_c."""

    profile_phi_c: Array = field(repr=False)
    profile_chi2: Array = field(repr=False)

    @property
    def m_star(self) -> float:
        """The intermediate exponent used (``a/b`` when the exponents were fitted)."""
        return self.values["m_star"]


class _PModel:
    """ln p for a parameter vector; the layout is given by ``free`` names."""

    def __init__(
        self, table: StateTable, free: Sequence[str], fixed: Mapping[str, float], m_star_tied: bool, m_star: float
    ) -> None:
        self.phi = table.phi
        self.lr = np.log(table.rate)
        self.lp = np.log(table.p)
        self.s = (table.p_err / table.p) if table.has("p_err") else np.ones(len(table))
        if np.any(self.s <= 0):
            raise FitError("p_err", "relative pressure errors must be > 0 for weighting")
        self.free = tuple(free)
        self.fixed = dict(fixed)
        self.m_star_tied = m_star_tied
        self.m_star = m_star

    def unpack(self, x: Array) -> dict[str, float]:
        v = dict(self.fixed)
        for name, xi in zip(self.free, x, strict=True):
            v[name] = xi
        return v

    def natural(self, x: Array) -> dict[str, float]:
        """Parameter vector -> model constants (alphas and w from their logs)."""
        v = self.unpack(x)
        out = {"phi_c": v["phi_c"], "a": v["a"], "b": v["b"]}
        for k in ("alpha_qs", "alpha_int", "alpha_inert"):
            out[k] = float(np.exp(v["ln_" + k]))
        out["w_qs"] = float(np.exp(v["ln_w_qs"]))
        out["w_inert"] = -float(np.exp(v["ln_w_inert"]))
        out["m_star"] = out["a"] / out["b"] if self.m_star_tied else self.m_star
        return out

    def log_parts(self, x: Array) -> tuple[Array, Array, Array, Array, dict[str, float]]:
        c = self.natural(x)
        with np.errstate(divide="ignore"):
            ld = np.log(np.abs(self.phi - c["phi_c"]))
        l_qs = np.log(c["alpha_qs"]) + c["a"] * ld
        l_int = np.log(c["alpha_int"]) + c["m_star"] * self.lr
        l_in = np.log(c["alpha_inert"]) + 2.0 * self.lr - (2.0 * c["b"] - c["a"]) * ld
        above = self.phi >= c["phi_c"]
        return l_qs, l_int, l_in, above, c

    def log_p(self, x: Array) -> Array:
        l_qs, l_int, l_in, above, c = self.log_parts(x)
        with np.errstate(invalid="ignore"):
            up = l_int + np.logaddexp(0.0, c["w_qs"] * (l_qs - l_int)) / c["w_qs"]
            dn = l_int + np.logaddexp(0.0, c["w_inert"] * (l_in - l_int)) / c["w_inert"]
        return np.where(above, up, dn)

    def residuals(self, x: Array) -> Array:
        return (self.log_p(x) - self.lp) / self.s

    def shares(self, x: Array) -> dict[str, Array]:
        """``d ln p / d ln alpha_j`` per row."""
        l_qs, l_int, l_in, above, c = self.log_parts(x)
        lp = self.log_p(x)
        with np.errstate(over="ignore", invalid="ignore"):
            f_qs = np.where(above, np.exp(c["w_qs"] * (l_qs - lp)), 0.0)
            f_in = np.where(above, 0.0, np.exp(c["w_inert"] * (l_in - lp)))
        f_qs = np.nan_to_num(f_qs, nan=0.0)
        f_in = np.nan_to_num(f_in, nan=0.0)
        return {"alpha_qs": f_qs, "alpha_inert": f_in, "alpha_int": 1.0 - f_qs - f_in}


def _pressure_start(table: StateTable, phi_c: float, a: float, b: float, m_star: float) -> dict[str, float]:
    """Crude prefactor guesses from the asymptotes (medians over the rows where each should dominate)."""
    dphi = np.abs(table.phi - phi_c)
    hi_rate = table.rate >= np.quantile(table.rate, 0.8)
    a_int = np.median(table.p[hi_rate] / table.rate[hi_rate] ** m_star)
    above = (table.phi > phi_c) & (table.rate <= np.quantile(table.rate, 0.3))
    below = (table.phi < phi_c) & (table.rate <= np.quantile(table.rate, 0.3))
    a_qs = np.median(table.p[above] / dphi[above] ** a) if np.any(above) else model.ALPHA_QS_TABLE[3]
    a_in = (
        np.median(table.p[below] * dphi[below] ** (2 * b - a) / table.rate[below] ** 2)
        if np.any(below)
        else model.ALPHA_INERT
    )
    guess = {"ln_alpha_qs": a_qs, "ln_alpha_int": a_int, "ln_alpha_inert": a_in}
    return {k: float(np.log(v)) if np.isfinite(v) and v > 0 else 0.0 for k, v in guess.items()}


def _solve(pm: _PModel, x0: Array, bounds: tuple[Array, Array]) -> tuple[Array, float, Array]:
    x0 = np.clip(x0, bounds[0] + 1e-12, bounds[1] - 1e-12)
    res = least_squares(pm.residuals, x0, bounds=bounds, method="trf", x_scale="jac", max_nfev=2000)
    return res.x, float(2.0 * res.cost), res.jac


_PBOUNDS = {
    "ln_alpha_qs": (-30.0, 10.0),
    "ln_alpha_int": (-30.0, 10.0),
    "ln_alpha_inert": (-30.0, 10.0),
    "a": (0.05, 3.0),
    "b": (0.1, 4.0),
    "ln_w_qs": (np.log(0.05), np.log(20.0)),
    "ln_w_inert": (np.log(0.05), np.log(20.0)),
}


def pressure_profile(
    table: StateTable,
    phi_c_grid: Sequence[float],
    *,
    params: ModelParams | None = None,
) -> Array:
    """chi2 of the best prefactors per trial phi_c (exponents and blend held at ``params``, default Hookean)."""
    P = params or ModelParams.paper(float(table.mu[0]), extrapolate=True)
    return _profile_with_fixed(table, np.asarray(phi_c_grid, dtype=float), P, {})


def _local_minima(y: Array, k: int) -> list[int]:
    idx = [i for i in range(len(y)) if (i == 0 or y[i] <= y[i - 1]) and (i == len(y) - 1 or y[i] <= y[i + 1])]
    return sorted(idx, key=lambda i: y[i])[:k]


def fit_pressure(
    table: StateTable,
    *,
    free_exponents: bool = False,
    free_blend: bool = False,
    fixed: Mapping[str, float] | None = None,
    contact: model.Contact = "hooke",
    n_grid: int = 61,
    margin: float = 0.02,
) -> PressureFit:
    """Fit phi_c and the pressure prefactors (optionally a, b and the blend exponents).

    ``fixed`` holds named constants (``phi_c, alpha_qs, alpha_int, alpha_inert, a, b, w_qs,
    w_inert``) at given values; exponents not freed are held at the ``contact`` law's values.
    """
    table = table.for_mu(None)
    fixed = dict(fixed or {})
    unknown = set(fixed) - set(PRESSURE_KEYS)
    if unknown:
        raise FitError(sorted(unknown)[0], f"unknown pressure parameter; choose from {', '.join(PRESSURE_KEYS)}")
    P0 = ModelParams.paper(float(table.mu[0]), contact, extrapolate=True)
    m_star_tied = free_exponents or "a" in fixed or "b" in fixed
    held = {
        "a": fixed.get("a", P0.a),
        "b": fixed.get("b", P0.b),
        "ln_w_qs": np.log(fixed.get("w_qs", P0.w_qs)),
        "ln_w_inert": np.log(-fixed.get("w_inert", P0.w_inert)),
    }
    for k in ("alpha_qs", "alpha_int", "alpha_inert"):
        if k in fixed:
            if fixed[k] <= 0:
                raise FitError(k, f"fixed value must be > 0, got {fixed[k]}")
            held["ln_" + k] = float(np.log(fixed[k]))
    free: list[str] = [] if "phi_c" in fixed else ["phi_c"]
    free += ["ln_" + k for k in ("alpha_qs", "alpha_int", "alpha_inert") if k not in fixed]
    if free_exponents:
        free += [k for k in ("a", "b") if k not in fixed]
    if free_blend:
        free += [k for k in ("ln_w_qs", "ln_w_inert") if k[3:] not in fixed]
    for k in free:
        held.pop(k, None)
    n = len(table)
    if n <= len(free) + 1:
        raise FitError(free[0] if free else "p", f"{n} state points cannot determine {len(free)} parameters")
    if np.unique(np.round(table.phi, 10)).size < 2 and "phi_c" in free:
        raise FitError("phi_c", "all rows share one volume fraction")
    m_star = (held.get("a", P0.a) / held.get("b", P0.b)) if m_star_tied else P0.m_star

    phis = np.unique(table.phi)
    lo_pc, hi_pc = phis[0] - margin, phis[-1] + margin
    if "phi_c" in free:
        grid = np.unique(np.concatenate([np.linspace(lo_pc, hi_pc, n_grid), 0.5 * (phis[1:] + phis[:-1])]))
        Pp = P0.replace(
            a=held.get("a", P0.a),
            b=held.get("b", P0.b),
            m_star=m_star,
            w_qs=float(np.exp(held.get("ln_w_qs", 0.0))),
            w_inert=-float(np.exp(held.get("ln_w_inert", 0.0))),
        )
        prof = _profile_with_fixed(table, grid, Pp, held)
        starts_pc = [float(grid[i]) for i in _local_minima(prof, 3)]
    else:
        grid, prof = np.array([fixed["phi_c"]]), np.array([np.nan])
        starts_pc = [float(fixed["phi_c"])]

    lo = np.array([lo_pc if k == "phi_c" else _PBOUNDS[k][0] for k in free])
    hi = np.array([hi_pc if k == "phi_c" else _PBOUNDS[k][1] for k in free])
    best = None
    for pc in starts_pc:
        pm = _PModel(table, free, held, m_star_tied, m_star)
        st = _pressure_start(table, pc, held.get("a", P0.a), held.get("b", P0.b), m_star)
        st.update({"phi_c": pc, "a": P0.a, "b": P0.b, "ln_w_qs": 0.0, "ln_w_inert": 0.0})
        x, chi2, J = _solve(pm, np.array([st[k] for k in free]), (lo, hi))
        if best is None or chi2 < best[1]:
            best = (x, chi2, J, pm)
    assert best is not None
    x, chi2, J, pm = best
    vals = pm.natural(x)
    dof = n - len(free)
    chi2_red = chi2 / dof
    errors_given = table.has("p_err")
    scale = _scale(chi2_red, errors_given)

    # -- determinability ----------------------------------------------------------------
    pc = vals["phi_c"]
    n_above = int(np.sum(table.phi > pc))
    n_below = int(np.sum(table.phi < pc))
    if n_above == 0 and "ln_alpha_qs" in free:
        raise FitError(
            "alpha_qs",
            f"no state points above phi_c = {pc:.4f}: the quasi-static prefactor is "
            "undetermined (hold it with fixed={'alpha_qs': ...})",
        )
    if n_below == 0 and "ln_alpha_inert" in free:
        raise FitError(
            "alpha_inert",
            f"no state points below phi_c = {pc:.4f}: the inertial prefactor is "
            "undetermined (hold it with fixed={'alpha_inert': ...})",
        )
    if "phi_c" in free and (pc - lo_pc < 1e-3 * margin or hi_pc - pc < 1e-3 * margin):
        raise FitError(
            "phi_c",
            f"best fit {pc:.4f} lies at the edge of the search window "
            f"[{lo_pc:.4f}, {hi_pc:.4f}]: phi_c is not bracketed by the data",
        )
    shares = pm.shares(x)
    label = {"alpha_qs": "quasi-static", "alpha_int": "intermediate", "alpha_inert": "inertial"}
    for k, f in shares.items():
        if "ln_" + k in free and float(np.max(f)) < MIN_SHARE:
            raise FitError(
                k,
                f"the {label[k]} contribution never exceeds {MIN_SHARE:.0%} of p at any state "
                f"point (max {np.max(f):.1%}): data from too few regimes to determine it",
            )

    cov = _covariance(J, scale, free)
    sig = np.sqrt(np.diag(cov))
    errs = {k: 0.0 for k in PRESSURE_KEYS}
    for k, s in zip(free, sig, strict=True):
        if k == "phi_c" or k in ("a", "b"):
            errs[k] = float(s)
        elif k.startswith("ln_alpha"):
            errs[k[3:]] = float(vals[k[3:]] * s)
        elif k == "ln_w_qs":
            errs["w_qs"] = float(vals["w_qs"] * s)
        elif k == "ln_w_inert":
            errs["w_inert"] = float(-vals["w_inert"] * s)
    if "phi_c" in free:
        errs["phi_c"] = max(
            errs["phi_c"], _profile_halfwidth(table, vals, held, free, pm, x, chi2, scale, errs["phi_c"], phis, lo, hi)
        )
    values = {k: float(vals[k]) for k in PRESSURE_KEYS}
    values["m_star"] = float(vals["m_star"])
    return PressureFit(
        values=values,
        errors=errs,
        chi2_red=float(chi2_red),
        n=n,
        dof=dof,
        errors_given=errors_given,
        free=tuple(free),
        profile_phi_c=grid,
        profile_chi2=prof,
    )


def _profile_with_fixed(table: StateTable, grid: Array, P: ModelParams, held: Mapping[str, float]) -> Array:
    """Profile chi2 over phi_c; prefactors held in ``held`` stay fixed."""
    names = tuple(k for k in ("ln_alpha_qs", "ln_alpha_int", "ln_alpha_inert") if k not in held)
    base = {"a": P.a, "b": P.b, "ln_w_qs": np.log(P.w_qs), "ln_w_inert": np.log(-P.w_inert)}
    base.update({k: v for k, v in held.items() if k.startswith("ln_alpha")})
    lo = np.array([_PBOUNDS[k][0] for k in names])
    hi = np.array([_PBOUNDS[k][1] for k in names])
    out = np.empty(len(grid))
    for i, pc in enumerate(grid):
        pm = _PModel(table, names, {**base, "phi_c": float(pc)}, False, P.m_star)
        if not names:
            out[i] = float(np.sum(pm.residuals(np.array([])) ** 2))
            continue
        st = _pressure_start(table, float(pc), P.a, P.b, P.m_star)
        _, chi2, _ = _solve(pm, np.array([st[k] for k in names]), (lo, hi))
        out[i] = chi2
    return out


def _profile_halfwidth(
    table: StateTable,
    vals: Mapping[str, float],
    held: Mapping[str, float],
    free: Sequence[str],
    pm: _PModel,
    x: Array,
    chi2_min: float,
    scale: float,
    sigma_j: float,
    phis: Array,
    lo: Array,
    hi: Array,
) -> float:
    """Half-width of ``{phi_c : chi2_profile - chi2_min <= scale}`` (all other free parameters refitted)."""
    spacing = float(np.min(np.diff(phis))) if phis.size > 1 else 0.01
    window = max(4.0 * sigma_j, 2.0 * spacing)
    others = [k for k in free if k != "phi_c"]
    i_pc = list(free).index("phi_c")
    lo_o, hi_o = np.delete(lo, i_pc), np.delete(hi, i_pc)
    x_o = np.delete(x, i_pc)
    pc0 = vals["phi_c"]
    edges = []
    for sign in (-1.0, 1.0):
        deltas = window * np.array([0.25, 0.5, 0.75, 1.0])
        prev_d, prev_c = 0.0, 0.0
        edge = window
        xs = x_o.copy()
        for d in deltas:
            pc = pc0 + sign * d
            if not (lo[i_pc] <= pc <= hi[i_pc]):
                break
            pm2 = _PModel(table, others, {**held, "phi_c": pc}, pm.m_star_tied, pm.m_star)
            xs, c2, _ = _solve(pm2, xs, (lo_o, hi_o)) if others else (xs, float(np.sum(pm2.residuals(xs) ** 2)), None)
            dc = max(0.0, c2 - chi2_min)
            if dc >= scale:
                edge = prev_d + (d - prev_d) * (scale - prev_c) / (dc - prev_c)
                break
            prev_d, prev_c = d, dc
        edges.append(edge)
    return 0.5 * (edges[0] + edges[1])


# -- stress ratio ---------------------------------------------------------------------
@dataclass(frozen=True)
class StressRatioFit(_PartFit):
    """Stress-ratio constants (Eqs. 11-13)."""


_LOG_S = {"I0", "beta_1", "gamma_0", "beta_2"}
_SBOUNDS = {
    "eta_s": (0.0, 5.0),
    "alpha_1": (0.0, 5.0),
    "alpha_2": (0.0, 5.0),
    "I0": (np.log(1e-6), np.log(1e3)),
    "beta_1": (np.log(0.1), np.log(10.0)),
    "gamma_0": (np.log(1e-8), np.log(1e3)),
    "beta_2": (np.log(0.1), np.log(10.0)),
}


def fit_stress_ratio(table: StateTable, *, fixed: Mapping[str, float] | None = None) -> StressRatioFit:
    """Fit eta_s, I0, alpha_1, beta_1, gamma_0, alpha_2, beta_2 (Eqs. 11-13) to eta = tau/p."""
    table = table.for_mu(None)
    fixed = dict(fixed or {})
    unknown = set(fixed) - set(STRESS_KEYS)
    if unknown:
        raise FitError(sorted(unknown)[0], f"unknown stress-ratio parameter; choose from {', '.join(STRESS_KEYS)}")
    if np.any(table.tau <= 0):
        raise FitError("tau", "shear stress must be > 0 (positive shear rate) for the stress-ratio fit")
    eta_obs = table.eta
    I = table.inertial_number
    g = table.rate
    ee = table.eta_err
    errors_given = ee is not None and bool(np.all(np.isfinite(ee)) and np.all(ee > 0))
    s = ee / eta_obs if errors_given else np.ones(len(table))
    free = [k for k in STRESS_KEYS if k not in fixed]
    n = len(table)
    if n <= len(free) + 1:
        raise FitError(free[0] if free else "tau", f"{n} state points cannot determine {len(free)} parameters")

    def natural(x: Array) -> dict[str, float]:
        v = dict(fixed)
        for k, xi in zip(free, x, strict=True):
            v[k] = float(np.exp(xi)) if k in _LOG_S else float(xi)
        return v

    def predict(v: Mapping[str, float]) -> Array:
        r1 = _ratio(I, v["I0"], v["beta_1"])
        r2 = _ratio(g, v["gamma_0"], v["beta_2"])
        return v["eta_s"] + v["alpha_1"] * r1 - v["alpha_2"] * r2

    y0 = 1e-3

    def resid(x: Array) -> Array:
        y = predict(natural(x)) / eta_obs
        with np.errstate(divide="ignore", invalid="ignore"):
            ly = np.where(y > y0, np.log(np.maximum(y, y0)), np.log(y0) + (y - y0) / y0)
        return ly / s

    lo = np.array([_SBOUNDS[k][0] for k in free])
    hi = np.array([_SBOUNDS[k][1] for k in free])
    P0 = ModelParams.paper(float(np.clip(table.mu[0], 0, 1)))
    low_I = I <= np.quantile(I, 0.1)
    starts = []
    for eta_s0 in (P0.eta_s, float(np.median(eta_obs[low_I]))):
        for fI in (1.0, 0.3, 3.0):
            st = {
                "eta_s": eta_s0,
                "I0": P0.I0 * fI,
                "alpha_1": P0.alpha_1,
                "beta_1": P0.beta_1,
                "gamma_0": P0.gamma_0,
                "alpha_2": P0.alpha_2,
                "beta_2": P0.beta_2,
            }
            starts.append(np.array([np.log(st[k]) if k in _LOG_S else st[k] for k in free]))
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        res = least_squares(resid, x0, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=3000)
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    v = natural(best.x)
    chi2 = float(2.0 * best.cost)
    dof = n - len(free)
    chi2_red = chi2 / dof
    for k, (share, what) in {
        "I0": (_ratio(I, v["I0"], v["beta_1"]), "inertial numbers"),
        "gamma_0": (_ratio(g, v["gamma_0"], v["beta_2"]), "shear rates"),
    }.items():
        if k in free:
            sym = "I0" if k == "I0" else "gamma_0"
            if np.max(share) < MIN_SHARE:
                raise FitError(
                    k,
                    f"the data never reach the transition at {sym} = {v[k]:.3g} (largest "
                    f"{what} give {np.max(share):.1%} of it): {sym} and its amplitude are "
                    "not separable",
                )
    if "eta_s" in free and np.min(_ratio(I, v["I0"], v["beta_1"])) > 1.0 - MIN_SHARE:
        raise FitError(
            "eta_s", "no data at low inertial number (quasi-static plateau): eta_s and alpha_1 are not separable"
        )
    cov = _covariance(best.jac, _scale(chi2_red, errors_given), free)
    sig = np.sqrt(np.diag(cov))
    errs = {k: 0.0 for k in STRESS_KEYS}
    for k, sk in zip(free, sig, strict=True):
        errs[k] = float(v[k] * sk) if k in _LOG_S else float(sk)
    return StressRatioFit(
        values={k: float(v[k]) for k in STRESS_KEYS},
        errors=errs,
        chi2_red=float(chi2_red),
        n=n,
        dof=dof,
        errors_given=errors_given,
        free=tuple(free),
    )


def _ratio(x: Array, x0: float, beta: float) -> Array:
    """``1 / ((x0/x)**beta + 1)`` computed safely."""
    with np.errstate(over="ignore", divide="ignore"):
        z = beta * (np.log(x0) - np.log(x))
    return 1.0 / (1.0 + np.exp(np.clip(z, -700, 700)))


# -- both -----------------------------------------------------------------------------
@dataclass(frozen=True)
class FitResult:
    mu: float
    pressure: PressureFit
    stress_ratio: StressRatioFit

    @property
    def chi2_red(self) -> float:
        """Combined reduced chi2 of both fits (pooled over their degrees of freedom)."""
        a, b = self.pressure, self.stress_ratio
        return (a.chi2_red * a.dof + b.chi2_red * b.dof) / (a.dof + b.dof)

    def to_dict(self) -> dict[str, float]:
        out: dict[str, float] = {"mu": self.mu}
        for part in (self.pressure, self.stress_ratio):
            keys = ("phi_c", "alpha_qs", "alpha_int", "alpha_inert") if part is self.pressure else STRESS_KEYS
            for k in keys:
                out[k] = part.values[k]
                out[k + "_err"] = part.errors[k]
        if "a" in self.pressure.free or "b" in self.pressure.free:
            for k in ("a", "b"):
                out[k] = self.pressure.values[k]
                out[k + "_err"] = self.pressure.errors[k]
        out["chi2_red"] = self.chi2_red
        out["chi2_red_pressure"] = self.pressure.chi2_red
        out["chi2_red_stress_ratio"] = self.stress_ratio.chi2_red
        return out

    def model_params(self) -> ModelParams:
        pv, sv = self.pressure.values, self.stress_ratio.values
        return ModelParams(
            phi_c=pv["phi_c"],
            alpha_qs=pv["alpha_qs"],
            alpha_int=pv["alpha_int"],
            alpha_inert=pv["alpha_inert"],
            a=pv["a"],
            b=pv["b"],
            m_star=pv["m_star"],
            w_qs=pv["w_qs"],
            w_inert=pv["w_inert"],
            **sv,
        )


def fit(
    table: StateTable,
    *,
    free_exponents: bool = False,
    free_blend: bool = False,
    fixed: Mapping[str, float] | None = None,
    contact: model.Contact = "hooke",
) -> FitResult:
    """Fit pressure and stress-ratio constants to a single-mu table (see module docstring)."""
    table = table.for_mu(None)
    fixed = dict(fixed or {})
    fp = fit_pressure(
        table,
        free_exponents=free_exponents,
        free_blend=free_blend,
        fixed={k: v for k, v in fixed.items() if k in PRESSURE_KEYS},
        contact=contact,
    )
    fs = fit_stress_ratio(table, fixed={k: v for k, v in fixed.items() if k not in PRESSURE_KEYS})
    return FitResult(mu=float(table.mu[0]), pressure=fp, stress_ratio=fs)
