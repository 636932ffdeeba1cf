"""Fit the model constants to a table of state points at one friction coefficient.

Two independent weighted least-squares problems (``scipy.optimize.least_squares``):

Pressure (Eqs. 7-10).  Residuals ``(ln p_model - ln p_obs) / s_i`` with ``s_i = p_err/p``
(the relative error) when ``p_err`` is given, else ``s_i = 1``.  Free parameters:
``phi_c, ln alpha_QS, ln alpha_Int, ln alpha_Inert``; with ``free_exponents`` also ``a`` and
``b`` (``m* = a/b`` is then tied to them by the collapse condition a = b m*, unless
``free_m_star`` frees it as well); with ``free_blend`` also ``ln w_qs`` and ``ln(-w_inert)``.
Any parameter (phi_c included) can be held with ``fixed``; a held one has error 0 and is
listed in the result's ``fixed``.
The fit is non-convex in phi_c (rows change branch as phi_c moves past them and
``|phi - phi_c|^-(2b-a)`` diverges), so phi_c is first *profiled*: on a grid of trial
values spanning the data the other parameters are fitted with phi_c held, and the lowest
local minima of that chi2 profile start full fits; the best one wins.

Stress ratio (Eqs. 11-13).  Residuals ``(ln eta_model - ln eta_obs) / s_i`` with ``s_i``
the relative error of eta: the measured ``eta_err`` column when the table has it (p and
tau are strongly correlated in dense flows, so it is much smaller than the uncorrelated
combination), else ``p_err`` and ``tau_err`` combined as if uncorrelated, else 1; the
result's ``error_source`` says which.  The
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

Both parts (``fit``).  The two fits are independent: a part the data cannot determine is
``None`` in the :class:`FitResult` and listed in ``undetermined`` with the refusal's
parameter and reason; ``fit`` raises only when neither part is determined.

Systematic errors (``fit(systematics=True)``).  The pressure is refitted in the forms of
:data:`PRESSURE_VARIANTS` (paper's w = +1/-1 and exponents; blend free; a, b free; a, b, m*
free; all free) and the stress ratio with beta_1, beta_2 at Table II; ``model_err`` is the
largest distance of a variant's constant from the base fit.  phi_c also gets the largest
distance of the fluctuation-peak and separatrix estimates (:mod:`.phic`) from the fitted
value.  A part whose chi2 is far beyond its stated errors (p-value < ``MODEL_LIMITED_P``) is
``model_limited``: the notes say plainly that the model, not the data, limits the precision,
that the statistical errors are scaled by sqrt(chi2_red), and where the model-form spread
is larger still.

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
from scipy.stats import chi2 as chi2_dist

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
    "eta_relative_errors",
    "covariance",
    "Undetermined",
    "Systematics",
    "PRESSURE_VARIANTS",
    "STRESS_VARIANTS",
]

Array = NDArray[np.float64]

MIN_SHARE = 0.1
"""A contribution must carry at least this share ``d ln p / d ln alpha_j`` of p at some row."""

_SINGULAR_RCOND = 1e-8
PRESSURE_KEYS = ("phi_c", "alpha_qs", "alpha_int", "alpha_inert", "a", "b", "m_star", "w_qs", "w_inert")
STRESS_KEYS = ("eta_s", "I0", "alpha_1", "beta_1", "gamma_0", "alpha_2", "beta_2")


class FitError(ValueError):
    """The data cannot determine ``parameter``; the message says why."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


# -- generic helpers ------------------------------------------------------------------
def covariance(J: Array, scale: float, names: Sequence[str], *, rcond: float = _SINGULAR_RCOND) -> Array:
    """``(J^T J)^-1 * scale`` via SVD of the column-normalised Jacobian ``J``; refuses singular problems.

    ``names`` label the columns of ``J``.  :class:`FitError` names the parameter the data cannot
    determine: the first whose Jacobian column is zero or not finite, or, when the smallest
    singular value is below ``rcond`` times the largest, the one that dominates the degenerate
    direction (the message lists its partners).  Used by :mod:`jamrheo.analysis.refit` as well.
    """
    norms = np.linalg.norm(J, axis=0)
    for k, nrm in enumerate(norms):
        if not np.isfinite(nrm) or nrm == 0.0:
            raise FitError(names[k], "the data do not depend on this parameter (zero Jacobian column)")
    Jn = J / norms
    _, s, Vt = np.linalg.svd(Jn, full_matrices=False)
    if s[-1] < rcond * s[0]:
        k = int(np.argmax(np.abs(Vt[-1])))
        partners = [names[j] for j in np.argsort(-np.abs(Vt[-1]))[:3] if abs(Vt[-1][j]) > 0.2 and j != k]
        with_ = f" (degenerate with {', '.join(partners)})" if partners else ""
        raise FitError(names[k], f"singular Jacobian: the data cannot separate this parameter{with_}")
    cov_n = (Vt.T / s**2) @ Vt
    return cov_n / np.outer(norms, norms) * scale


def _scale(chi2_red: float, errors_given: bool) -> float:
    return max(1.0, chi2_red) if errors_given else chi2_red


MODEL_LIMITED_P = 1e-3
"""A fit whose chi2 has a p-value below this (given the stated errors) is limited by the model, not the data."""


@dataclass(frozen=True)
class _PartFit:
    """Fitted constants with 1-sigma errors (``errors[k]`` is 0 for held parameters).

    ``free`` lists the fitted parameters (in the internal parametrisation, e.g. ``ln_alpha_qs``),
    ``fixed`` the constants the caller held, ``error_source`` which errors weighted the fit.
    """

    values: dict[str, float]
    errors: dict[str, float]
    chi2_red: float
    n: int
    dof: int
    errors_given: bool
    free: tuple[str, ...]
    fixed: tuple[str, ...]
    error_source: str

    @property
    def error_scale(self) -> float:
        """Factor the Jacobian errors were multiplied by: ``sqrt(max(1, chi2_red))`` with given errors."""
        return float(np.sqrt(max(1.0, self.chi2_red))) if self.errors_given else 1.0

    @property
    def p_value(self) -> float | None:
        """Probability of a chi2 at least this large if the model were right and the errors correct."""
        if not self.errors_given or self.dof <= 0:
            return None
        return float(chi2_dist.sf(self.chi2_red * self.dof, self.dof))

    @property
    def model_limited(self) -> bool:
        """True when the misfit is far beyond the stated errors: the model form limits the precision."""
        pv = self.p_value
        return pv is not None and pv < MODEL_LIMITED_P and self.chi2_red > 1.0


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
        if "m_star" in v:
            out["m_star"] = v["m_star"]
        else:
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
    "m_star": (0.05, 1.5),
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
    free_m_star: bool = False,
    fixed: Mapping[str, float] | None = None,
    contact: model.Contact = "hooke",
    n_grid: int = 61,
    margin: float = 0.02,
) -> PressureFit:
    """Fit phi_c and the pressure prefactors (optionally a, b, m* and the blend exponents).

    ``fixed`` holds named constants (``phi_c, alpha_qs, alpha_int, alpha_inert, a, b, m_star,
    w_qs, w_inert``) at given values; exponents not freed are held at the ``contact`` law's
    values.  ``m* = a/b`` when a or b is fitted or held, unless ``free_m_star`` (or a held
    ``m_star``) unties it.
    """
    table = table.for_mu(None)
    fixed = {k: float(v) for k, v in (fixed or {}).items()}
    unknown = set(fixed) - set(PRESSURE_KEYS)
    if unknown:
        raise FitError(sorted(unknown)[0], f"unknown pressure parameter; choose from {', '.join(PRESSURE_KEYS)}")
    for k, v in fixed.items():
        if not np.isfinite(v):
            raise FitError(k, f"fixed value must be finite, got {v}")
    if "w_qs" in fixed and fixed["w_qs"] <= 0:
        raise FitError("w_qs", f"fixed value must be > 0 (an additive blend), got {fixed['w_qs']}")
    if "w_inert" in fixed and fixed["w_inert"] >= 0:
        raise FitError("w_inert", f"fixed value must be < 0 (a harmonic blend), got {fixed['w_inert']}")
    P0 = ModelParams.paper(float(table.mu[0]), contact, extrapolate=True)
    m_star_tied = (free_exponents or "a" in fixed or "b" in fixed) and not free_m_star and "m_star" not in fixed
    held: dict[str, float] = {
        "a": fixed.get("a", P0.a),
        "b": fixed.get("b", P0.b),
        "ln_w_qs": float(np.log(fixed.get("w_qs", P0.w_qs))),
        "ln_w_inert": float(np.log(-fixed.get("w_inert", P0.w_inert))),
    }
    if "phi_c" in fixed:
        held["phi_c"] = fixed["phi_c"]
    if "m_star" in fixed:
        held["m_star"] = fixed["m_star"]
    for k in ("alpha_qs", "alpha_int", "alpha_inert"):
        if k in fixed:
            if fixed[k] <= 0:
                raise FitError(k, f"fixed value must be > 0, got {fixed[k]}")
            held["ln_" + k] = float(np.log(fixed[k]))
    free: list[str] = [] if "phi_c" in fixed else ["phi_c"]
    free += ["ln_" + k for k in ("alpha_qs", "alpha_int", "alpha_inert") if k not in fixed]
    if free_exponents:
        free += [k for k in ("a", "b") if k not in fixed]
    if free_m_star and "m_star" not in fixed:
        free.append("m_star")
    if free_blend:
        free += [k for k in ("ln_w_qs", "ln_w_inert") if k[3:] not in fixed]
    for k in free:
        held.pop(k, None)
    n = len(table)
    if not free:
        raise FitError("phi_c", "every pressure parameter is held: nothing to fit")
    if n <= len(free) + 1:
        raise FitError(free[0], f"{n} state points cannot determine {len(free)} parameters")
    if np.unique(np.round(table.phi, 10)).size < 2 and "phi_c" in free:
        raise FitError("phi_c", "all rows share one volume fraction")
    if "m_star" in fixed:
        m_star = fixed["m_star"]
    else:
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
        st.update({"phi_c": pc, "a": P0.a, "b": P0.b, "m_star": m_star, "ln_w_qs": 0.0, "ln_w_inert": 0.0})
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

    cov = covariance(J, scale, free)
    sig = np.sqrt(np.diag(cov))
    errs = {k: 0.0 for k in PRESSURE_KEYS}
    for k, s in zip(free, sig, strict=True):
        if k in ("phi_c", "a", "b", "m_star"):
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
    if pm.m_star_tied and ("a" in free or "b" in free):  # m* = a/b: propagate
        ia, ib = (free.index(k) if k in free else None for k in ("a", "b"))
        g = np.zeros(len(free))
        if ia is not None:
            g[ia] = 1.0 / vals["b"]
        if ib is not None:
            g[ib] = -vals["a"] / vals["b"] ** 2
        errs["m_star"] = float(np.sqrt(g @ cov @ g))
    values = {k: float(vals[k]) for k in PRESSURE_KEYS}
    return PressureFit(
        values=values,
        errors=errs,
        chi2_red=float(chi2_red),
        n=n,
        dof=dof,
        errors_given=errors_given,
        free=tuple(free),
        fixed=tuple(k for k in PRESSURE_KEYS if k in fixed),
        error_source="p_err" if errors_given else "none",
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
    s, error_source = eta_relative_errors(table)
    errors_given = error_source != "none"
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
    cov = covariance(best.jac, _scale(chi2_red, errors_given), free)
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
        fixed=tuple(k for k in STRESS_KEYS if k in fixed),
        error_source=error_source,
    )


ETA_ERR_MEASURED = "eta_err"
ETA_ERR_UNCORRELATED = "p_err+tau_err (uncorrelated)"


def eta_relative_errors(table: StateTable) -> tuple[Array, str]:
    """Relative errors of eta and where they come from.

    The measured ``eta_err`` column when present, finite and > 0 everywhere (``"eta_err"``);
    else ``p_err`` and ``tau_err`` combined as if uncorrelated (an overestimate when p and
    tau fluctuate together; ``"p_err+tau_err (uncorrelated)"``); else ones (``"none"``).
    """
    eta = np.abs(table.eta)
    for source, ee in ((ETA_ERR_MEASURED, table.eta_err), (ETA_ERR_UNCORRELATED, table.eta_err_uncorrelated)):
        if ee is not None and bool(np.all(np.isfinite(ee)) and np.all(ee > 0)):
            return np.asarray(ee / eta, dtype=float), source
    return np.ones(len(table)), "none"


def _ratio(x: Array, x0: float, beta: float) -> Array:
    """``1 / ((x0/x)**beta + 1)`` computed safely."""
    with np.errstate(over="ignore", divide="ignore"):
        z = beta * (np.log(x0) - np.log(x))
    return 1.0 / (1.0 + np.exp(np.clip(z, -700, 700)))


# -- both -----------------------------------------------------------------------------
PARTS = ("pressure", "stress_ratio")
PART_KEYS = {"pressure": ("phi_c", "alpha_qs", "alpha_int", "alpha_inert"), "stress_ratio": STRESS_KEYS}
_LABEL = {"pressure": "pressure", "stress_ratio": "stress ratio"}


@dataclass(frozen=True)
class Undetermined:
    """A part of the fit the data cannot determine: the parameter named by the refusal, and why."""

    parameter: str
    reason: str

    @classmethod
    def from_error(cls, exc: FitError) -> Undetermined:
        return cls(exc.parameter, str(exc).split(": ", 1)[-1])

    def to_dict(self) -> dict[str, str]:
        return {"parameter": self.parameter, "reason": self.reason}


@dataclass(frozen=True)
class Systematics:
    """Model-form spread of the constants and the spread of the phi_c methods.

    ``variants`` maps a variant name to its fitted constants (and ``chi2_red``), ``failed``
    the variants the data could not determine to the reason.  ``model_err[k]`` is the largest
    ``|value_variant - value_base|`` over the variants that ran (None when no variant but the
    base ran: not assessed).  Prefactors of variants with other exponents carry other units
    (p_QS = alpha_QS |phi - phi_c|^a, ...), so their spread says how loosely the data pin the
    paper's form rather than a spread of one quantity.
    ``phi_c_methods`` holds the phi_c of every method of :mod:`jamrheo.analysis.phic` that
    ran (``None`` and a note otherwise); ``phi_c_method_err`` is the largest distance of
    one of them from the fitted phi_c.
    """

    base: str
    variants: dict[str, dict[str, float]]
    failed: dict[str, str]
    model_err: dict[str, float | None]
    phi_c_methods: dict[str, float | None]
    phi_c_method_notes: dict[str, str]
    phi_c_method_err: float | None

    def to_dict(self) -> dict[str, object]:
        return {
            "base": self.base,
            "variants": self.variants,
            "failed": self.failed,
            "model_err": self.model_err,
            "phi_c_methods": self.phi_c_methods,
            "phi_c_method_notes": self.phi_c_method_notes,
            "phi_c_method_err": self.phi_c_method_err,
        }


PRESSURE_VARIANTS: dict[str, dict[str, bool]] = {
    "paper": {},
    "free_blend": {"free_blend": True},
    "free_a_b": {"free_exponents": True},
    "free_a_b_m_star": {"free_exponents": True, "free_m_star": True},
    "free_all": {"free_exponents": True, "free_m_star": True, "free_blend": True},
}
"""Pressure model forms refitted for the model-form spread: the paper's (w = +1/-1, a, b, m* of
the contact law), the blend exponents free, a and b free (m* = a/b), a, b and m* free, all free."""

STRESS_VARIANTS: dict[str, dict[str, float]] = {"paper": {}, "beta_table_ii": {"beta_1": 1.5, "beta_2": 1.0}}
"""Stress-ratio forms: all seven constants free, and the transition sharpness held at Table II."""


@dataclass(frozen=True)
class FitResult:
    """Pressure and stress-ratio fits at one mu; a part the data cannot determine is ``None``
    and named in ``undetermined`` with the reason.  ``collapse`` holds the collapse exponents
    (or ``None`` with ``collapse_note`` saying why), ``systematics`` the model-form spread."""

    mu: float
    pressure: PressureFit | None
    stress_ratio: StressRatioFit | None
    undetermined: dict[str, Undetermined] = field(default_factory=dict)
    collapse: object | None = None
    collapse_note: str = ""
    systematics: Systematics | None = None

    @property
    def determined(self) -> tuple[str, ...]:
        return tuple(k for k in PARTS if getattr(self, k) is not None)

    def parts(self) -> list[tuple[str, _PartFit]]:
        return [(k, getattr(self, k)) for k in PARTS if getattr(self, k) is not None]

    @property
    def chi2_red(self) -> float:
        """Combined reduced chi2 of the determined fits (pooled over their degrees of freedom)."""
        ps = [f for _k, f in self.parts()]
        return sum(f.chi2_red * f.dof for f in ps) / sum(f.dof for f in ps)

    def value(self, key: str) -> float | None:
        for _k, f in self.parts():
            if key in f.values:
                return f.values[key]
        return None

    def total_error(self, key: str) -> float | None:
        """Statistical, model-form and (phi_c) method errors in quadrature; None if undetermined."""
        for _k, f in self.parts():
            if key in f.errors:
                terms = [f.errors[key]]
                if self.systematics is not None:
                    terms.append(self.systematics.model_err.get(key) or 0.0)
                    if key == "phi_c" and self.systematics.phi_c_method_err is not None:
                        terms.append(self.systematics.phi_c_method_err)
                return float(np.sqrt(sum(t * t for t in terms)))
        return None

    def dominant_error(self, key: str) -> str | None:
        """Which error is largest for ``key``: "statistical", "model form" or "phi_c methods"."""
        for _k, f in self.parts():
            if key in f.errors:
                c = {"statistical": f.errors[key]}
                if self.systematics is not None:
                    c["model form"] = self.systematics.model_err.get(key) or 0.0
                    if key == "phi_c" and self.systematics.phi_c_method_err is not None:
                        c["phi_c methods"] = self.systematics.phi_c_method_err
                return max(c, key=lambda n: c[n])
        return None

    def notes(self) -> list[str]:
        """Plain statements about what limits the precision and what is undetermined."""
        out = []
        for part, u in self.undetermined.items():
            out.append(
                f"{_LABEL[part]} constants undetermined ({u.parameter}: {u.reason}); "
                "the other part's constants are fitted on their own"
            )
        for part, f in self.parts():
            if f.fixed:
                out.append(f"{_LABEL[part]}: held, not fitted (error 0): {', '.join(f.fixed)}")
            if f.model_limited:
                keys = PART_KEYS[part]
                dom = [k for k in keys if self.dominant_error(k) not in (None, "statistical")]
                msg = (
                    f"{_LABEL[part]}: chi2_red = {f.chi2_red:.3g} >> 1 (p = {f.p_value:.1e}): the model, not the "
                    f"data, limits the precision; the statistical errors are scaled by sqrt(chi2_red) = "
                    f"{f.error_scale:.3g}"
                )
                if self.systematics is not None:
                    msg += (
                        f"; the model-form spread is larger still for {', '.join(dom)}"
                        if dom
                        else "; the model-form spread is smaller than the scaled statistical errors"
                    )
                out.append(msg)
            sy = self.systematics
            if sy is not None and all(sy.model_err.get(k) is None for k in PART_KEYS[part]):
                why = [f"{k} ({r})" for k, r in sy.failed.items() if k.startswith(part + ":")]
                out.append(
                    f"{_LABEL[part]}: model-form spread not assessed"
                    + (f": variant {'; '.join(why)} undetermined" if why else "")
                )
            if part == "stress_ratio" and f.error_source == ETA_ERR_UNCORRELATED:
                out.append(
                    "stress ratio weighted with p_err and tau_err combined as if uncorrelated (no eta_err column): "
                    "an overestimate in dense flows, where p and tau fluctuate together"
                )
        return out

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"mu": self.mu, "determined": list(self.determined)}
        out["undetermined"] = {
            k: {**u.to_dict(), "constants": list(PART_KEYS[k])} for k, u in self.undetermined.items()
        }
        for part in PARTS:
            f = getattr(self, part)
            for k in PART_KEYS[part]:
                out[k] = None if f is None else f.values[k]
                out[k + "_err"] = None if f is None else f.errors[k]
        p = self.pressure
        if p is not None:
            for k in ("a", "b", "m_star", "w_qs", "w_inert"):
                if k in p.free or "ln_" + k in p.free or (k == "m_star" and ("a" in p.free or "b" in p.free)):
                    out[k] = p.values[k]
                    out[k + "_err"] = p.errors[k]
        out["fixed"] = [k for _part, f in self.parts() for k in f.fixed]
        out["chi2_red"] = self.chi2_red
        for part in PARTS:
            f = getattr(self, part)
            out[f"chi2_red_{part}"] = None if f is None else f.chi2_red
            out[f"dof_{part}"] = None if f is None else f.dof
            out[f"{part}_error_source"] = None if f is None else f.error_source
            out[f"{part}_error_scale"] = None if f is None else f.error_scale
            out[f"{part}_model_limited"] = None if f is None else f.model_limited
        if self.systematics is not None:
            sy = self.systematics
            for part, _f in self.parts():
                for k in PART_KEYS[part]:
                    out[k + "_model_err"] = sy.model_err.get(k)
                    out[k + "_total_err"] = self.total_error(k)
                    out[k + "_dominant_error"] = self.dominant_error(k)
            if p is not None:
                out["phi_c_method_err"] = sy.phi_c_method_err
            out["systematics"] = sy.to_dict()
        if self.collapse is not None:
            out["collapse"] = self.collapse.to_dict()  # type: ignore[attr-defined]
        elif self.collapse_note:
            out["collapse"] = {"note": self.collapse_note}
        out["notes"] = self.notes()
        return out

    def model_params(self) -> ModelParams:
        """The fitted constants as model parameters; refuses (FitError) if a part is undetermined."""
        for part, u in self.undetermined.items():
            raise FitError(u.parameter, f"{_LABEL[part]} undetermined: {u.reason}")
        assert self.pressure is not None and self.stress_ratio is not None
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
    systematics: bool = True,
    collapse: bool = True,
) -> FitResult:
    """Fit pressure and stress-ratio constants to a single-mu table (see module docstring).

    The two parts are independent: one the data cannot determine is reported as undetermined
    (with the refusal's parameter and reason) and does not sink the other; only when neither
    is determined is :class:`FitError` raised.  ``systematics`` refits the model-form
    variants (:data:`PRESSURE_VARIANTS`, :data:`STRESS_VARIANTS`) and runs the other phi_c
    methods; ``collapse`` finds the collapse exponents a, b at the fitted phi_c.
    """
    table = table.for_mu(None)
    fixed = dict(fixed or {})
    fixed_p = {k: v for k, v in fixed.items() if k in PRESSURE_KEYS}
    fixed_s = {k: v for k, v in fixed.items() if k not in PRESSURE_KEYS}
    pkw = {"free_exponents": free_exponents, "free_blend": free_blend}
    fits: dict[str, _PartFit | None] = {}
    errors: dict[str, FitError] = {}
    try:
        fits["pressure"] = fit_pressure(table, **pkw, fixed=fixed_p, contact=contact)
    except FitError as exc:
        fits["pressure"], errors["pressure"] = None, exc
    try:
        fits["stress_ratio"] = fit_stress_ratio(table, fixed=fixed_s)
    except FitError as exc:
        fits["stress_ratio"], errors["stress_ratio"] = None, exc
    if len(errors) == 2:
        ep, es = errors["pressure"], errors["stress_ratio"]
        raise FitError(ep.parameter, f"{str(ep).split(': ', 1)[-1]}; stress ratio: {es}")
    fp = fits["pressure"]
    sys_ = _systematics(table, fits, pkw, fixed_p, fixed_s, contact) if systematics else None
    coll, note = None, ""
    if collapse:
        coll, note = _collapse(table, fp, contact)  # type: ignore[arg-type]
    return FitResult(
        mu=float(table.mu[0]),
        pressure=fp,  # type: ignore[arg-type]
        stress_ratio=fits["stress_ratio"],  # type: ignore[arg-type]
        undetermined={k: Undetermined.from_error(e) for k, e in errors.items()},
        collapse=coll,
        collapse_note=note,
        systematics=sys_,
    )


def _collapse(table: StateTable, fp: PressureFit | None, contact: model.Contact) -> tuple[object | None, str]:
    from .collapse import CollapseError, collapse_exponents

    if fp is None:
        return None, "no phi_c: the pressure fit is undetermined"
    try:
        return collapse_exponents(table, fp.values["phi_c"], fp.errors["phi_c"], contact=contact), ""
    except CollapseError as exc:
        return None, str(exc)


def _systematics(
    table: StateTable,
    fits: Mapping[str, _PartFit | None],
    pkw: Mapping[str, bool],
    fixed_p: Mapping[str, float],
    fixed_s: Mapping[str, float],
    contact: model.Contact,
) -> Systematics:
    variants: dict[str, dict[str, float]] = {}
    failed: dict[str, str] = {}
    model_err: dict[str, float | None] = {}
    base_names = []
    fp, fs = fits.get("pressure"), fits.get("stress_ratio")
    if fp is not None:
        base = next((n for n, kw in PRESSURE_VARIANTS.items() if dict(kw) == {k: v for k, v in pkw.items() if v}), "")
        base_names.append(f"pressure:{base or 'as requested'}")
        for name, kw in PRESSURE_VARIANTS.items():
            tag = f"pressure:{name}"
            if name == base:
                r: _PartFit = fp
            else:
                try:
                    r = fit_pressure(table, **kw, fixed=fixed_p, contact=contact)
                except FitError as exc:
                    failed[tag] = str(exc)
                    continue
            variants[tag] = {**r.values, "chi2_red": r.chi2_red}
        _spread(model_err, fp, [v for k, v in variants.items() if k.startswith("pressure:")])
    if fs is not None:
        base_names.append("stress_ratio:paper")
        for name, held in STRESS_VARIANTS.items():
            tag = f"stress_ratio:{name}"
            if not held:
                r = fs
            else:
                try:
                    r = fit_stress_ratio(table, fixed={**held, **fixed_s})
                except FitError as exc:
                    failed[tag] = str(exc)
                    continue
            variants[tag] = {**r.values, "chi2_red": r.chi2_red}
        _spread(model_err, fs, [v for k, v in variants.items() if k.startswith("stress_ratio:")])
    methods: dict[str, float | None] = {}
    notes: dict[str, str] = {}
    method_err = None
    if fp is not None:
        from .phic import PhicError, fluctuation_peak, separatrix

        methods["joint_fit"] = fp.values["phi_c"]
        notes["joint_fit"] = "this fit"
        for name, fn in (
            ("fluctuation_peak", lambda: fluctuation_peak(table)),
            ("separatrix", lambda: separatrix(table, m_star=fp.values["m_star"])),
        ):
            try:
                e = fn()
                methods[name], notes[name] = e.value, e.note
            except PhicError as exc:
                methods[name], notes[name] = None, str(exc)
        others = [v for k, v in methods.items() if k != "joint_fit" and v is not None]
        method_err = max((abs(v - fp.values["phi_c"]) for v in others), default=None)
    return Systematics(
        base=", ".join(base_names),
        variants=variants,
        failed=failed,
        model_err=model_err,
        phi_c_methods=methods,
        phi_c_method_notes=notes,
        phi_c_method_err=None if method_err is None else float(method_err),
    )


def _spread(out: dict[str, float | None], base: _PartFit, variants: Sequence[Mapping[str, float]]) -> None:
    """Largest distance of a variant from the base fit; None when no other variant ran (not assessed)."""
    others = [v for v in variants if any(v[k] != base.values[k] for k in base.values)]
    for k, v0 in base.values.items():
        out[k] = float(max(abs(v[k] - v0) for v in others)) if others else None
