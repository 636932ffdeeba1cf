"""A refit of the rheology model across friction: every constant a smooth function of mu.

The paper's constants (Tables I-II) miss jamrheo's state points by up to 60-90 % in p.  This
module refits a pressure law and the stress ratio of Eqs. 11-13 to a whole table at once.  The
pressure law is one of :data:`FORMS` (:mod:`jamrheo.analysis.pressure_forms`): ``refit-blend``
keeps the paper's structure (three asymptotes joined by power-mean blends, Eqs. 6-10; the
default, described here), ``refit-collapse`` leaves the crossover's shape free.  Everything
below (smooth functions of mu, weights, floor, fitting, errors, misfit) applies to both.

Form ``refit-blend`` version 1.  With ``d = phi - phi_c`` and ``g`` the shear rate::

    ln p_QS    = ln alpha_qs    + a ln|d|
    ln p_Int   = ln alpha_int   + m_star ln g              + c_int   d
    ln p_Inert = ln alpha_inert + 2 ln g - (2b - a) ln|d|  + c_inert d
    p = (p_QS**w_qs + p_Int**w_qs)**(1/w_qs)            d >= 0
    p = (p_Inert**w_in + p_Int**w_in)**(1/w_in)        d < 0,   w_in = -w_inert_mag
    eta = eta_s + alpha_1 / ((I0/I)**beta_1 + 1) - alpha_2 / ((gamma_0/s)**beta_2 + 1),  I = g / sqrt(p)
    s = g * p**kappa      (stress ratio version 2; version 1, the paper's Eq. 12, is kappa = 0)

Changes from the paper, each because the data ask for it:

* ``a, b, m_star`` free and not tied by ``a = b m_star``: the collapse exponents measured on
  this data are not the paper's 2/3, 4/3 (issue 13), and m* fitted alone differs from a/b.
* ``w_qs, w_inert`` free: the paper's +1 / -1 blends are too sharp or too soft depending on mu.
* ``c_int, c_inert``: the first analytic correction to scaling.  The asymptotes are exact only
  at phi_c; at fixed high rate p/g**m_star grows by ~50 % across the data's phi range, and the
  Bagnold coefficient p/g**2 is not a pure power of (phi_c - phi) from 0.45 to phi_c.  A factor
  ``exp(c (phi - phi_c))`` is 1 at phi_c and so leaves the critical behaviour alone.
* ``kappa``: the paper finds the softness departure of eta a function of the rate alone (Fig. 8a,
  mu >= 0.1).  Here that holds at mu >= 0.5 (kappa ~ 0.1), but not at low friction: at mu = 0 the
  depression of eta at 1e-2 is 20 % next to phi_c and nil at phi = 0.45, at the same rate.  Letting
  the softness variable be ``g p**kappa`` (p = p d/k, the mean overlap), the global fit gives
  kappa = 2.5, 1.0, 0.27, 0.15, 0.13 at mu = 0, 0.1, 0.3, 0.5, 1 and halves the stress-ratio floor
  (2.4 % -> 1.3 %; docs/refit.md).
* Every constant ``q`` is ``q(mu) = q_0 + q_1 s + q_2 s**2`` with ``s = 1 - exp(-mu/mu_f)``: the
  effect of friction saturates once contacts rarely slide (phi_c and eta_s in Table I-II change
  little beyond mu ~ 0.5), and one friction scale ``mu_f`` per part, fitted, sets where.  The
  degree is ``min(2, n_mu - 1)``; ``mu_f`` is fitted when ``n_mu >= 4`` and held at
  :data:`MU_F_DEFAULT` otherwise.  A single-mu table gives constants (degree 0) valid at that mu only.
  Positive constants (alphas, I0, gamma_0, |w|) are smooth in their logarithm.

Weighting.  Pressure residuals ``(ln p_model - ln p) / s_i``, stress-ratio residuals
``(eta_model/eta - 1) / s_i``, with ``s_i**2 = (err_i / value_i)**2 + floor**2``.  The floor is a
model-discrepancy term solved for so that chi2_red = 1 (0 if the data's own errors already give
chi2_red <= 1): with statistical errors of 0.3-2 % and a model good to a few per cent, an
unfloored fit would fit the cheap high-rate points to 0.3 % and let the slow ones miss by 30 %.
The floor is reported; it is the model's typical error, not hidden.

Fitting.  Each mu is fitted alone first (degree 0, several phi_c starts); the smooth functions
are started from those values and refitted globally.  The two parts are independent.  Errors:
``cov = (J^T J)^-1 max(1, chi2_red)``; per-mu values are propagated from the coefficients.

Misfit.  ``model/data - 1`` in p and tau, max and rms, per regime (the model's own regime at the
point, as :func:`jamrheo.analysis.model.regime` defines it), so the refit and the paper are judged
on the same points.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq, least_squares

from . import model
from .fitting import FitError, covariance
from .model import INERTIAL, INTERMEDIATE, QUASI_STATIC, ModelDomainError, ModelPoint
from .pressure_forms import BLEND, BY_ID, FORMS, PressureForm
from .table import StateTable

__all__ = [
    "FORMS",
    "SCHEMA",
    "MU_F_DEFAULT",
    "STRESS_KEYS",
    "RefitError",
    "GlobalModel",
    "RegimeMisfit",
    "fit_global",
    "misfit",
    "paper_misfit",
    "table_hash",
]

Array = NDArray[np.float64]

SCHEMA = {"name": "jamrheo.refit-model", "version": 1}

#: Friction scale held when too few mu values determine it (Table I's phi_c(mu) decays on ~0.2).
MU_F_DEFAULT = 0.2

#: The stress ratio's constants by version (see the module docstring); fits use the latest.
STRESS_VERSIONS = {
    1: ("eta_s", "ln_alpha_1", "ln_I0", "beta_1", "alpha_2", "ln_gamma_0", "beta_2"),
    2: ("eta_s", "ln_alpha_1", "ln_I0", "beta_1", "alpha_2", "ln_gamma_0", "beta_2", "kappa"),
}
STRESS_VERSION = 2
STRESS_KEYS = STRESS_VERSIONS[STRESS_VERSION]
PARTS = ("pressure", "stress_ratio")
REGIMES = (QUASI_STATIC, INTERMEDIATE, INERTIAL)

# Bounds of the per-mu (degree-0) fits of the stress ratio (the pressure forms carry their own);
# the global refinement is unbounded.
_BOUNDS = {
    "eta_s": (0.0, 1.5),
    "ln_alpha_1": (-6.0, 4.0),
    "ln_I0": (-6.0, 7.0),
    "beta_1": (0.1, 4.0),
    "alpha_2": (0.0, 2.0),
    "ln_gamma_0": (-60.0, 10.0),  # the scale of g p**kappa: p down to 1e-7 at kappa up to 4
    "beta_2": (0.1, 4.0),
    "kappa": (-1.0, 4.0),
}


class RefitError(ValueError):
    """The data cannot determine ``parameter``, or a model file is unusable; the message says why."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


# -- the form -----------------------------------------------------------------------------
def _basis(mu: Array, degree: int, mu_f: float) -> Array:
    """Rows ``[1, s, s**2][:degree+1]`` with ``s = 1 - exp(-mu/mu_f)``."""
    s = 1.0 - np.exp(-np.asarray(mu, dtype=float) / mu_f)
    return np.stack([s**k for k in range(degree + 1)], axis=-1)


def _sigmoid(x: Array, ln_x0: Array, beta: Array) -> Array:
    """``1 / ((x0/x)**beta + 1)``, computed as a logistic function of ``beta ln(x/x0)``."""
    z = np.clip(beta * (np.log(x) - ln_x0), -700.0, 700.0)
    return 1.0 / (1.0 + np.exp(-z))


def _softness_variable(c: Mapping[str, Array], inertial: Array, rate: Array) -> Array:
    """``s = g p**kappa`` with ``p = (g / I)**2``; ``s = g`` for version 1 (no kappa)."""
    if "kappa" not in c:
        return rate
    return rate * np.exp(2.0 * c["kappa"] * (np.log(rate) - np.log(inertial)))


def _eta(c: Mapping[str, Array], inertial: Array, rate: Array) -> Array:
    hard = c["eta_s"] + np.exp(c["ln_alpha_1"]) * _sigmoid(inertial, c["ln_I0"], c["beta_1"])
    return hard - c["alpha_2"] * _sigmoid(_softness_variable(c, inertial, rate), c["ln_gamma_0"], c["beta_2"])


# -- a part's coefficients ----------------------------------------------------------------
@dataclass(frozen=True)
class _Part:
    """Coefficients of one part: ``coef[key]`` has ``degree + 1`` entries."""

    keys: tuple[str, ...]
    degree: int
    mu_f: float
    fit_mu_f: bool
    coef: dict[str, Array]
    #: The pressure form's id (``name/version``, :data:`~jamrheo.analysis.pressure_forms.BY_ID`);
    #: empty for the stress ratio.
    form: str = ""

    def vector(self) -> Array:
        x = np.concatenate([self.coef[k] for k in self.keys])
        return np.append(x, np.log(self.mu_f)) if self.fit_mu_f else x

    def with_vector(self, x: Array) -> _Part:
        n = self.degree + 1
        coef = {k: np.asarray(x[i * n : (i + 1) * n], dtype=float) for i, k in enumerate(self.keys)}
        mu_f = float(np.exp(x[-1])) if self.fit_mu_f else self.mu_f
        return _Part(self.keys, self.degree, mu_f, self.fit_mu_f, coef, self.form)

    def names(self) -> list[str]:
        out = [f"{k}[{j}]" for k in self.keys for j in range(self.degree + 1)]
        return out + (["ln_mu_f"] if self.fit_mu_f else [])

    def values(self, mu: ArrayLike) -> dict[str, Array]:
        B = _basis(np.asarray(mu, dtype=float), self.degree, self.mu_f)
        return {k: B @ self.coef[k] for k in self.keys}

    @property
    def law(self) -> PressureForm:
        return BY_ID[self.form]


def _raw_residuals(part: _Part, table: StateTable, kind: str) -> Any:
    """Unweighted residuals as a function of the part's vector: ``ln p_model - ln p`` or ``eta_model/eta - 1``."""
    if kind == "pressure":
        y = np.log(table.p)

        law = part.law

        def raw(x: Array) -> Array:
            return law.log_pressure(part.with_vector(x).values(table.mu), table.phi, table.rate) - y

        return raw
    inertial = table.inertial_number

    def raw_eta(x: Array) -> Array:
        return _eta(part.with_vector(x).values(table.mu), inertial, table.rate) / table.eta - 1.0

    return raw_eta


def _residual_fn(part: _Part, table: StateTable, kind: str, floor: float) -> Any:
    sig = np.sqrt(_rel_errors(table, kind) ** 2 + floor**2)
    raw = _raw_residuals(part, table, kind)
    return lambda x: raw(x) / sig


def _rel_errors(table: StateTable, kind: str) -> Array:
    """Relative standard errors of p or eta (zeros when the table has none: the floor carries the weight)."""
    if kind == "pressure":
        return table.p_err / table.p if table.has("p_err") else np.zeros(len(table))
    if table.has("eta_err"):
        return table.eta_err / np.abs(table.eta)
    unc = table.eta_err_uncorrelated
    if unc is not None and np.all(np.isfinite(unc)):
        return unc / np.abs(table.eta)
    return np.zeros(len(table))


def _solve_floor(raw: Array, s: Array, dof: int) -> float:
    """The floor f >= 0 with ``sum raw**2 / (s**2 + f**2) = dof`` (0 if already below)."""

    def g(f: float) -> float:
        return float(np.sum(raw**2 / (s**2 + f**2)) - dof)

    if dof <= 0 or g(1e-12) <= 0.0:
        return 0.0
    return float(brentq(g, 1e-12, 10.0 * float(np.sqrt(np.mean(raw**2))) + 1e-6))


@dataclass(frozen=True)
class _PartResult:
    part: _Part
    floor: float
    chi2_red: float
    n: int
    dof: int
    cov: Array | None
    singular: str | None


#: Stopping tolerances of every least-squares fit. SciPy's default 1e-8 spends most iterations
#: creeping along the near-degenerate valleys of the collapse's kinks: at 1e-6 its per-mu fits
#: end with the same chi2 to four digits and the same phi_c to five, 3-12x sooner.
_TOLERANCES = {"ftol": 1e-6, "xtol": 1e-6, "gtol": 1e-6}


def _optimize(part: _Part, table: StateTable, kind: str, floor: float, bounded: bool) -> tuple[_Part, float, Array]:
    fn = _residual_fn(part, table, kind, floor)
    x0 = part.vector()
    if bounded:
        bounds = part.law.bounds if part.form else _BOUNDS
        lo = np.array([bounds.get(k, (-np.inf, np.inf))[0] for k in part.keys])
        hi = np.array([bounds.get(k, (-np.inf, np.inf))[1] for k in part.keys])
        if "phi_c" in part.keys:
            i = part.keys.index("phi_c")
            lo[i], hi[i] = float(np.min(table.phi)), float(np.max(table.phi))
        x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
        r = least_squares(fn, x0, bounds=(lo, hi), x_scale="jac", max_nfev=3000, **_TOLERANCES)
    else:
        r = least_squares(fn, x0, x_scale="jac", max_nfev=3000, **_TOLERANCES)
    return part.with_vector(r.x), float(2.0 * r.cost), r.jac


def _fit_part(part: _Part, table: StateTable, kind: str, *, bounded: bool, floor: float | None) -> _PartResult:
    """Fit, then solve the floor for chi2_red = 1 and refit, until the floor settles."""
    f = 0.05 if floor is None else floor
    n, k = len(table), len(part.vector())
    dof = n - k
    if dof <= 0:
        raise RefitError(part.keys[0], f"{n} state points cannot determine {k} parameters")
    for _ in range(1 if floor is not None else 4):
        part, _chi2, J = _optimize(part, table, kind, f, bounded)
        if floor is not None:
            break
        raw = _raw_residuals(part, table, kind)(part.vector())
        f_new = _solve_floor(raw, _rel_errors(table, kind), dof)
        done = abs(f_new - f) < 0.05 * max(f, 1e-3)
        f = f_new
        if done:
            break
    part, chi2, J = _optimize(part, table, kind, f, bounded)
    chi2_red = chi2 / dof
    cov, singular = _covariance(J, max(1.0, chi2_red), part.names())
    return _PartResult(part, f, chi2_red, n, dof, cov, singular)


def _covariance(J: Array, scale: float, names: Sequence[str]) -> tuple[Array | None, str | None]:
    """:func:`~jamrheo.analysis.fitting.covariance`, a singular problem returned as the name of the
    parameter it blames (errors then omitted) instead of raised."""
    try:
        return covariance(J, scale, names, rcond=1e-10), None
    except FitError as exc:
        return None, exc.parameter


# -- the starts ---------------------------------------------------------------------------
_STRESS_STARTS = (
    {"eta_s": 0.35, "ln_alpha_1": np.log(0.5), "ln_I0": np.log(0.5), "beta_1": 1.0},
    {"eta_s": 0.05, "ln_alpha_1": np.log(0.5), "ln_I0": np.log(3.0), "beta_1": 0.5},
)


def _single(keys: tuple[str, ...], values: Mapping[str, float], form: str = "") -> _Part:
    return _Part(keys, 0, MU_F_DEFAULT, False, {k: np.array([float(values[k])]) for k in keys}, form)


def _fit_one_mu(
    table: StateTable, contact: model.Contact, law: PressureForm = BLEND
) -> tuple[_PartResult, _PartResult]:
    """Degree-0 fits at one mu: pressure from the form's starts (several phi_c), stress ratio from two."""
    phis = np.unique(table.phi)
    if phis.size < 4:
        raise RefitError("phi", f"mu = {table.mu[0]:g}: {phis.size} volume fractions cannot place phi_c")
    if np.unique(table.rate).size < 3:
        raise RefitError("rate", f"mu = {table.mu[0]:g}: need at least 3 shear rates to separate the regimes")
    starts = np.unique(np.quantile(phis[1:-1], np.linspace(0.2, 1.0, 7)))
    best_p = None
    for st in law.starts(table, contact, starts):
        part = _single(law.keys, st, law.id)
        r = _fit_part(part, table, "pressure", bounded=True, floor=0.05)
        if best_p is None or r.chi2_red < best_p.chi2_red:
            best_p = r
    if best_p is None:
        raise RefitError("phi", f"mu = {table.mu[0]:g}: too few points on one side of every phi_c tried")
    best_s = None
    ln_p = float(np.median(np.log(table.p)))
    for kappa in (0.0, 0.5, 1.5):  # from the paper's rate alone to a mostly overlap-driven softness
        for st in _STRESS_STARTS:
            for shift in (-1.0, 1.0):
                tail = {"alpha_2": 0.3, "beta_2": 0.7, "kappa": kappa, "ln_gamma_0": np.log(0.1) + kappa * ln_p + shift}
                r = _fit_part(_single(STRESS_KEYS, {**st, **tail}), table, "stress_ratio", bounded=True, floor=0.05)
                if best_s is None or r.chi2_red < best_s.chi2_red:
                    best_s = r
    assert best_s is not None
    return best_p, best_s


# -- the model ----------------------------------------------------------------------------
@dataclass(frozen=True)
class RegimeMisfit:
    """``model/data - 1`` over the points of one regime (``all`` for every point).

    ``within_10`` counts the points where both p and tau are within 10 %; ``beyond_noise`` those
    where p or tau misses by more than 10 % *and* by more than twice the point's own standard
    error (stated errors; where a table has none, every miss past 10 % counts). A point near
    phi_c whose flow flips between jammed and flowing states can miss by 30 % within its error;
    ``beyond_noise`` is what the form itself fails to describe.
    """

    regime: str
    n: int
    p_max: float | None
    p_rms: float | None
    tau_max: float | None
    tau_rms: float | None
    within_10: int = 0
    beyond_noise: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "p_max": self.p_max,
            "p_rms": self.p_rms,
            "tau_max": self.tau_max,
            "tau_rms": self.tau_rms,
            "within_10": self.within_10,
            "beyond_noise": self.beyond_noise,
        }


#: The misfit that counts as describing a point (issue 13's target).
MISFIT_TARGET = 0.10


def misfit(table: StateTable, p: ArrayLike, tau: ArrayLike, regimes: ArrayLike) -> dict[str, RegimeMisfit]:
    """Max and rms of ``p/p_data - 1`` and ``tau/tau_data - 1`` per regime and over ``all``."""
    rp = np.asarray(p, dtype=float) / table.p - 1.0
    rt = np.asarray(tau, dtype=float) / table.tau - 1.0
    reg = np.asarray(regimes).astype(str)
    zero = np.zeros(len(table))  # a missing error: every miss past the target counts
    sp = zero if table.p_err is None else np.nan_to_num(table.p_err / table.p)
    st = zero if table.tau_err is None else np.nan_to_num(np.abs(table.tau_err / table.tau))
    within = (np.abs(rp) <= MISFIT_TARGET) & (np.abs(rt) <= MISFIT_TARGET)
    beyond = (np.abs(rp) > np.maximum(MISFIT_TARGET, 2 * sp)) | (np.abs(rt) > np.maximum(MISFIT_TARGET, 2 * st))
    out = {}
    for name in (*REGIMES, "all"):
        k = np.ones(len(table), bool) if name == "all" else reg == name
        if not np.any(k):
            out[name] = RegimeMisfit(name, 0, None, None, None, None)
            continue
        out[name] = RegimeMisfit(
            name,
            int(k.sum()),
            float(np.max(np.abs(rp[k]))),
            float(np.sqrt(np.mean(rp[k] ** 2))),
            float(np.max(np.abs(rt[k]))),
            float(np.sqrt(np.mean(rt[k] ** 2))),
            int(np.sum(within[k])),
            int(np.sum(beyond[k])),
        )
    return out


def paper_misfit(table: StateTable, regimes: ArrayLike, contact: model.Contact = "hooke") -> dict[str, RegimeMisfit]:
    """The paper's constants (Tables I-II, interpolated in mu) on the same points and regimes."""
    p = np.empty(len(table))
    tau = np.empty(len(table))
    for mu in table.mus():
        k = table.mu == mu
        P = model.ModelParams.paper(float(mu), contact)
        p[k] = model.pressure(table.phi[k], table.rate[k], params=P)
        tau[k] = model.shear_stress(table.phi[k], table.rate[k], params=P)
    return misfit(table, p, tau, regimes)


def table_hash(table: StateTable) -> str:
    """sha256 of the table's columns (name, then float64 bytes, in row order): the data's fingerprint."""
    h = hashlib.sha256()
    for name in table.columns:
        h.update(name.encode())
        h.update(np.ascontiguousarray(table.column(name), dtype="<f8").tobytes())
    return h.hexdigest()


_NATURAL = {
    "ln_alpha_qs": "alpha_qs",
    "ln_alpha_int": "alpha_int",
    "ln_alpha_inert": "alpha_inert",
    "ln_w_qs": "w_qs",
    "ln_w_inert_mag": "w_inert",
    "ln_alpha_1": "alpha_1",
    "ln_I0": "I0",
    "ln_gamma_0": "gamma_0",
    "ln_g_s": "g_s",
}


def _natural(key: str, v: float) -> tuple[str, float]:
    if key == "ln_w_inert_mag":
        return "w_inert", -float(np.exp(v))
    if key in _NATURAL:
        return _NATURAL[key], float(np.exp(v))
    return key, float(v)


@dataclass(frozen=True)
class GlobalModel:
    """A fitted refit model: evaluate it anywhere in ``mu_range`` for its ``contact``.

    ``pressure`` and ``stress_ratio`` hold each part's basis degree, friction scale ``mu_f`` and
    coefficients; ``info`` the errors, fit statistics, data provenance and misfit (JSON-ready).
    """

    contact: str
    mu_range: tuple[float, float]
    pressure: _Part
    stress_ratio: _Part
    info: dict[str, Any] = field(default_factory=dict, compare=False)

    # -- evaluation ---------------------------------------------------------------------
    def _check(self, mu: ArrayLike, contact: str | None) -> Array:
        if contact is not None and contact != self.contact:
            raise ModelDomainError("contact", f"this model was fitted to {self.contact} data, not {contact!r}")
        m = np.asarray(mu, dtype=float)
        if not np.all(np.isfinite(m)):
            raise ModelDomainError("mu", "must be finite")
        lo, hi = self.mu_range
        bad = (m < lo - 1e-9) | (m > hi + 1e-9)
        if np.any(bad):
            rng = f"mu = {lo:g}" if lo == hi else f"[{lo:g}, {hi:g}]"
            raise ModelDomainError("mu", f"{m[bad].ravel()[0]:g} is outside the fitted range {rng}")
        return m

    @property
    def form(self) -> PressureForm:
        """The pressure law (:mod:`jamrheo.analysis.pressure_forms`)."""
        return self.pressure.law

    def constants(self, mu: float) -> dict[str, float]:
        """The model's constants at ``mu`` in their natural form (alpha_qs, w_inert < 0, ...),
        with those the form derives from them (for the collapse: m_star, alpha_qs, alpha_inert)."""
        m = self._check(mu, None)
        return {**_natural_values(self.pressure, float(m)), **_natural_values(self.stress_ratio, float(m))}

    def _arrays(
        self, phi: ArrayLike, mu: ArrayLike, rate: ArrayLike, contact: str | None
    ) -> tuple[Array, Array, Array]:
        m = self._check(mu, contact)
        ph = _checked("phi", phi, model.PHI_MAX)
        r = _checked("rate", rate, np.inf)
        ph, m, r = np.broadcast_arrays(ph, m, r)
        return ph.astype(float), m.astype(float), r.astype(float)

    def pressure_at(self, phi: ArrayLike, mu: ArrayLike, rate: ArrayLike, contact: str | None = None) -> Array:
        ph, m, r = self._arrays(phi, mu, rate, contact)
        return np.exp(self.form.log_pressure(self.pressure.values(m), ph, r))

    def stress_ratio_at(self, inertial: ArrayLike, mu: ArrayLike, rate: ArrayLike) -> Array:
        m = self._check(mu, None)
        inertial_a, m, r = np.broadcast_arrays(np.asarray(inertial, float), m, np.asarray(rate, float))
        return _eta(self.stress_ratio.values(m), inertial_a, r)

    def shear_stress_at(self, phi: ArrayLike, mu: ArrayLike, rate: ArrayLike, contact: str | None = None) -> Array:
        p = self.pressure_at(phi, mu, rate, contact)
        ph, m, r = self._arrays(phi, mu, rate, contact)
        return self.stress_ratio_at(r / np.sqrt(p), m, r) * p

    def regime_at(self, phi: ArrayLike, mu: ArrayLike, rate: ArrayLike, contact: str | None = None) -> NDArray[np.str_]:
        """The dominant contribution, by the rule of :func:`jamrheo.analysis.model.regime`."""
        ph, m, r = self._arrays(phi, mu, rate, contact)
        c = self.pressure.values(m)
        l_qs, l_int, l_in, above = self.form.asymptotes(c, ph, r)
        out = np.full(ph.shape, INTERMEDIATE, dtype=object)
        out[(ph > c["phi_c"]) & (l_qs > l_int)] = QUASI_STATIC
        out[~above & (l_in < l_int)] = INERTIAL
        return out.astype(str)

    def local_slope_at(self, phi: ArrayLike, mu: ArrayLike, rate: ArrayLike, contact: str | None = None) -> Array:
        """``d ln p / d ln rate`` (for the blend, the share-weighted mean of the asymptotic slopes 0, m*, 2)."""
        ph, m, r = self._arrays(phi, mu, rate, contact)
        return self.form.local_slope(self.pressure.values(m), ph, r)

    def evaluate(self, phi: float, mu: float, rate: float, contact: str | None = None) -> ModelPoint:
        """All outputs at one state point, as :func:`jamrheo.analysis.model.evaluate` gives them."""
        p = float(self.pressure_at(phi, mu, rate, contact))
        inertial = float(rate) / np.sqrt(p)
        eta = float(self.stress_ratio_at(inertial, mu, rate))
        return ModelPoint(
            phi=float(phi),
            rate=float(rate),
            mu=float(mu),
            p=p,
            tau=eta * p,
            eta=eta,
            inertial_number=float(inertial),
            regime=str(self.regime_at(phi, mu, rate)),
            local_slope=float(self.local_slope_at(phi, mu, rate)),
        )

    # -- judging ------------------------------------------------------------------------
    def misfit(self, table: StateTable) -> dict[str, RegimeMisfit]:
        """``model/data - 1`` per regime (this model's regime at each point)."""
        p = self.pressure_at(table.phi, table.mu, table.rate)
        tau = self.shear_stress_at(table.phi, table.mu, table.rate)
        return misfit(table, p, tau, self.regime_at(table.phi, table.mu, table.rate))

    def worst(self, table: StateTable, k: int = 8) -> list[dict[str, float | str]]:
        """The ``k`` points with the largest |misfit| in p or tau."""
        p = self.pressure_at(table.phi, table.mu, table.rate)
        tau = self.shear_stress_at(table.phi, table.mu, table.rate)
        rp, rt = p / table.p - 1.0, tau / table.tau - 1.0
        reg = self.regime_at(table.phi, table.mu, table.rate)
        idx = np.argsort(-np.maximum(np.abs(rp), np.abs(rt)))[:k]
        return [
            {
                "phi": float(table.phi[i]),
                "mu": float(table.mu[i]),
                "rate": float(table.rate[i]),
                "regime": str(reg[i]),
                "p_misfit": float(rp[i]),
                "tau_misfit": float(rt[i]),
                "p_rel_err": float(table.p_err[i] / table.p[i]) if table.has("p_err") else None,  # type: ignore[dict-item]
            }
            for i in idx
        ]

    # -- files --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        law = self.form

        def part(p: _Part) -> dict[str, Any]:
            return {
                "degree": p.degree,
                "mu_f": p.mu_f,
                "mu_f_fitted": p.fit_mu_f,
                "coefficients": {k: [float(v) for v in p.coef[k]] for k in p.keys},
            }

        return {
            "schema": dict(SCHEMA),
            "form": {
                "name": law.name,
                "version": law.version,
                "basis": "q(mu) = sum_j q[j] s**j, s = 1 - exp(-mu/mu_f); ln_ keys are ln of the constant",
                "defined_in": "jamrheo.analysis.pressure_forms",
            },
            "stress_form": {"name": "refit-eta", "version": _stress_version(self.stress_ratio)},
            "contact": self.contact,
            "mu_range": list(self.mu_range),
            "pressure": part(self.pressure),
            "stress_ratio": part(self.stress_ratio),
            **self.info,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """The model as strict JSON text; written to ``path`` too when given."""
        text = json.dumps(_json_safe(self.to_dict()), indent=2, allow_nan=False) + "\n"
        if path is not None:
            Path(path).write_text(text, encoding="utf-8")
        return text

    @classmethod
    def from_dict(cls, d: Any) -> GlobalModel:
        """Rebuild from :meth:`to_dict` output; refuses (:class:`RefitError`) anything else."""
        if not isinstance(d, dict):
            raise RefitError("params", f"expected a JSON object, got {type(d).__name__}")
        if d.get("schema") != SCHEMA:
            raise RefitError("schema", f"expected {SCHEMA}, got {d.get('schema')!r}")
        form = d.get("form")
        law = BY_ID.get(f"{form.get('name')}/{form.get('version')}") if isinstance(form, dict) else None
        if law is None:
            got = (form.get("name"), form.get("version")) if isinstance(form, dict) else form
            known = ", ".join(f"{f.name} version {f.version}" for f in BY_ID.values())
            raise RefitError("form", f"expected one of {known}, got {got!r}")
        stress_form = d.get("stress_form", {"name": "refit-eta", "version": 1})  # files before version 2 lack it
        if (
            not isinstance(stress_form, dict)
            or stress_form.get("name") != "refit-eta"
            or stress_form.get("version") not in STRESS_VERSIONS
        ):
            known = ", ".join(f"refit-eta version {v}" for v in STRESS_VERSIONS)
            raise RefitError("stress_form", f"expected one of {known}, got {stress_form!r}")
        contact = d.get("contact")
        if contact not in ("hooke", "hertz"):
            raise RefitError("contact", f"must be 'hooke' or 'hertz', got {contact!r}")
        rng = d.get("mu_range")
        if not (isinstance(rng, list) and len(rng) == 2 and all(_is_num(v) for v in rng) and 0 <= rng[0] <= rng[1]):
            raise RefitError("mu_range", f"must be [low, high] with 0 <= low <= high, got {rng!r}")
        parts = {
            "pressure": _part_from_dict("pressure", d.get("pressure"), law.keys, law.id),
            "stress_ratio": _part_from_dict(
                "stress_ratio", d.get("stress_ratio"), STRESS_VERSIONS[stress_form["version"]]
            ),
        }
        skip = ("schema", "form", "stress_form", "contact", "mu_range", *PARTS)
        info = {k: v for k, v in d.items() if k not in skip}
        return cls(contact, (float(rng[0]), float(rng[1])), parts["pressure"], parts["stress_ratio"], info)

    @classmethod
    def from_json(cls, source: str | Path) -> GlobalModel:
        """Load a model file (a path), refusing a missing, non-JSON or foreign one with :class:`RefitError`."""
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise RefitError("params", f"no such file: {path}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise RefitError("params", f"cannot read {path}: {exc}") from None
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise RefitError("params", f"{path} is not JSON ({exc.msg}, line {exc.lineno})") from None
        return cls.from_dict(d)


def _stress_version(part: _Part) -> int:
    return next(v for v, keys in STRESS_VERSIONS.items() if keys == part.keys)


def _checked(name: str, x: ArrayLike, high: float) -> Array:
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ModelDomainError(name, "must be finite")
    bad = (a <= 0.0) | (a >= high)
    if np.any(bad):
        raise ModelDomainError(name, f"must lie in (0, {high:g}), got {a[bad].ravel()[0]:g}")
    return a


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _part_from_dict(name: str, d: Any, keys: tuple[str, ...], form: str = "") -> _Part:
    if not isinstance(d, dict):
        raise RefitError(name, "missing or not an object")
    deg, mu_f = d.get("degree"), d.get("mu_f")
    if not isinstance(deg, int) or isinstance(deg, bool) or not 0 <= deg <= 2:
        raise RefitError(f"{name}.degree", f"must be 0, 1 or 2, got {deg!r}")
    if not _is_num(mu_f) or mu_f <= 0:
        raise RefitError(f"{name}.mu_f", f"must be a positive number, got {mu_f!r}")
    coef = d.get("coefficients")
    if not isinstance(coef, dict):
        raise RefitError(f"{name}.coefficients", "missing or not an object")
    out = {}
    for k in keys:
        v = coef.get(k)
        if not (isinstance(v, list) and len(v) == deg + 1 and all(_is_num(x) for x in v)):
            raise RefitError(f"{name}.{k}", f"needs {deg + 1} finite coefficient(s), got {v!r}")
        out[k] = np.array(v, dtype=float)
    extra = set(coef) - set(keys)
    if extra:
        raise RefitError(f"{name}.{sorted(extra)[0]}", "unknown constant for this form")
    return _Part(keys, deg, float(mu_f), bool(d.get("mu_f_fitted", False)), out, form)


def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _json_safe(x.item())
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def _natural_values(part: _Part, mu: float) -> dict[str, float]:
    """A part's constants at ``mu`` in natural form, then what its pressure form derives from them."""
    c = part.values(np.array([mu]))
    out = dict(_natural(k, float(v[0])) for k, v in c.items())
    if part.form:
        out.update({k: float(np.asarray(v).ravel()[0]) for k, v in part.law.derived(c).items()})
    return out


# -- the fit ------------------------------------------------------------------------------
def _smooth_start(nodes: Sequence[tuple[float, _Part]], degree: int, mu_f: float, fit_mu_f: bool) -> _Part:
    """Least-squares smooth functions through per-mu values."""
    mus = np.array([m for m, _ in nodes])
    keys = nodes[0][1].keys
    B = _basis(mus, degree, mu_f)
    coef = {k: np.linalg.lstsq(B, np.array([p.coef[k][0] for _, p in nodes]), rcond=None)[0] for k in keys}
    return _Part(keys, degree, mu_f, fit_mu_f, coef, nodes[0][1].form)


def _transition_notes(part: _Part, table: StateTable, mus: Array) -> list[str]:
    """Where a stress-ratio transition lies beyond the data, only its power-law tail is determined."""
    out = []
    for mu in mus:
        k = table.mu == mu
        c = {key: float(v[0]) for key, v in part.values(np.array([mu])).items()}
        s = _softness_variable(c, table.inertial_number[k], table.rate[k])
        for x0, data_max, amp, what in (
            ("ln_I0", np.max(table.inertial_number[k]), "ln_alpha_1", "I0"),
            ("ln_gamma_0", np.max(s), "alpha_2", "gamma_0"),
        ):
            if np.exp(c[x0]) > 10.0 * data_max:
                out.append(
                    f"mu = {mu:g}: {what} = {np.exp(c[x0]):.3g} lies beyond 10x the data's largest value "
                    f"({data_max:.3g}): only the power-law tail {amp} * (x/{what})**beta is determined there"
                )
    return out


#: How close (in ln p) the model must come to a far asymptote at some data point for that
#: asymptote's prefactor to count as measured rather than extrapolated.
REACH = float(np.log(1.1))


def _asymptote_notes(part: _Part, table: StateTable, mus: Array) -> list[str]:
    """Where the model at no data point comes within 10 % of its Bagnold or quasi-static
    asymptote, that prefactor is an extrapolation of the form (with the collapse, of its
    outermost kink) and says nothing the data measured."""
    out = []
    for mu in mus:
        k = table.mu == mu
        c = part.values(table.mu[k])
        lp = part.law.log_pressure(c, table.phi[k], table.rate[k])
        l_qs, _l_int, l_in, above = part.law.asymptotes(c, table.phi[k], table.rate[k])
        for side, far, name in ((~above, l_in, "alpha_inert"), (above, l_qs, "alpha_qs")):
            if not np.any(side):
                continue
            near = float(np.min(np.abs(far[side] - lp[side])))
            if near > REACH:
                out.append(
                    f"mu = {mu:g}: at no data point is the model within {np.expm1(REACH):.0%} of its "
                    f"{name} asymptote (closest: a factor {np.exp(near):.3g}): {name} is an extrapolation"
                )
    return out


def _part_summary(r: _PartResult, mus: Array, table: StateTable) -> dict[str, Any]:
    """Coefficient errors and per-mu natural values with propagated errors."""
    x = r.part.vector()
    sig = np.sqrt(np.diag(r.cov)) if r.cov is not None else np.full(len(x), np.nan)
    coef_err = {}
    n = r.part.degree + 1
    for i, k in enumerate(r.part.keys):
        coef_err[k] = [float(v) for v in sig[i * n : (i + 1) * n]]
    at_mu: dict[str, dict[str, dict[str, float | None]]] = {}
    for mu in mus:
        vals = _natural_values(r.part, float(mu))
        grads = None
        if r.cov is not None:
            steps = np.eye(len(x)) * 1e-6
            up = [_natural_values(r.part.with_vector(x + h), float(mu)) for h in steps]
            dn = [_natural_values(r.part.with_vector(x - h), float(mu)) for h in steps]
            grads = {n: np.array([(u[n] - v[n]) / 2e-6 for u, v in zip(up, dn, strict=True)]) for n in vals}
        at_mu[f"{float(mu):g}"] = {
            n: {"value": v, "error": None if grads is None else float(np.sqrt(max(grads[n] @ r.cov @ grads[n], 0.0)))}
            for n, v in vals.items()
        }
    out: dict[str, Any] = {
        "coefficient_errors": coef_err,
        "mu_f_error": float(r.part.mu_f * sig[-1]) if r.part.fit_mu_f else None,
        "at_mu": at_mu,
        "floor": r.floor,
        "chi2_red": r.chi2_red,
        "n": r.n,
        "dof": r.dof,
        "errors_scaled_by": float(np.sqrt(max(1.0, r.chi2_red))),
    }
    notes = _asymptote_notes(r.part, table, mus) if r.part.form else _transition_notes(r.part, table, mus)
    if notes:
        out["notes"] = notes
    if r.singular is not None:
        out["undetermined"] = f"singular Jacobian: {r.singular} is degenerate with other coefficients; errors omitted"
    return out


def fit_global(
    table: StateTable,
    *,
    contact: model.Contact = "hooke",
    source: Mapping[str, Any] | None = None,
    form: str = BLEND.name,
) -> GlobalModel:
    """Fit the refit form to every row of ``table`` (one or several mu); see the module docstring.

    ``form`` names the pressure law (:data:`FORMS`: ``refit-blend``, the paper's structure, or
    ``refit-collapse``). ``source`` (e.g. ``{"path": ...}``) is stored with the data's row count,
    hash and mu values.
    """
    if contact not in ("hooke", "hertz"):
        raise RefitError("contact", f"must be 'hooke' or 'hertz', got {contact!r}")
    if form not in FORMS:
        raise RefitError("form", f"must be one of {sorted(FORMS)}, got {form!r}")
    if len(table) < 20:
        raise RefitError("data", f"{len(table)} state points are too few for the refit (need >= 20)")
    mus = table.mus()
    nodes_p, nodes_s = [], []
    for mu in mus:
        rp, rs = _fit_one_mu(table.for_mu(float(mu)), contact, FORMS[form])
        nodes_p.append((float(mu), rp))
        nodes_s.append((float(mu), rs))
    if mus.size == 1:
        res_p = _fit_part(nodes_p[0][1].part, table, "pressure", bounded=True, floor=None)
        res_s = _fit_part(nodes_s[0][1].part, table, "stress_ratio", bounded=True, floor=None)
    else:
        degree = min(2, mus.size - 1)
        fit_mu_f = mus.size >= degree + 2
        res_p = _global(table, "pressure", [(m, r.part) for m, r in nodes_p], degree, fit_mu_f)
        res_s = _global(table, "stress_ratio", [(m, r.part) for m, r in nodes_s], degree, fit_mu_f)
    gm = GlobalModel(contact, (float(mus[0]), float(mus[-1])), res_p.part, res_s.part)
    reg = gm.regime_at(table.phi, table.mu, table.rate)
    info = {
        "data": {
            **dict(source or {}),
            "rows": len(table),
            "sha256": table_hash(table),
            "mu": [float(m) for m in mus],
            "contact": contact,
        },
        "fit": {"pressure": _part_summary(res_p, mus, table), "stress_ratio": _part_summary(res_s, mus, table)},
        "misfit": {k: v.to_dict() for k, v in gm.misfit(table).items()},
        "paper_misfit": {k: v.to_dict() for k, v in paper_misfit(table, reg, contact).items()},
        "misfit_note": "model/data - 1; regimes are this model's at each point; paper_misfit uses the same regimes",
        "worst_points": gm.worst(table),
    }
    return GlobalModel(gm.contact, gm.mu_range, gm.pressure, gm.stress_ratio, info)


def _global(
    table: StateTable, kind: str, nodes: Sequence[tuple[float, _Part]], degree: int, fit_mu_f: bool
) -> _PartResult:
    """Refine smooth functions of mu on all rows; with a free mu_f, start from a few scales."""
    best = None
    for mu_f in (0.1, 0.2, 0.4) if fit_mu_f else (MU_F_DEFAULT,):
        start = _smooth_start(nodes, degree, mu_f, fit_mu_f)
        r = _fit_part(start, table, kind, bounded=False, floor=None)
        if best is None or (r.floor, r.chi2_red) < (best.floor, best.chi2_red):
            best = r
    assert best is not None
    return best
