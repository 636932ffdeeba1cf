"""The blended rheological model of Chialvo, Sun & Sundaresan, PRE 85, 021305 (2012).

Units: everything is dimensionless with d = rho_s = k_n = 1, so the paper's
``gamma_hat`` is simply ``rate`` and ``p`` means ``p d / k``.  The inertial
number is then ``I = gamma_hat / sqrt(p)``.

Pressure (Eqs. 5-10).  With ``dphi = |phi - phi_c|`` the three asymptotes are

    p_QS    = alpha_QS    * dphi**a                       (m = 0)
    p_Int   = alpha_Int   * gamma**m_star                 (m = m_star)
    p_Inert = alpha_Inert * gamma**2 / dphi**(2*b - a)    (m = 2)

They follow from the collapse Eq. 5, ``p_j / dphi**a ~ (gamma / dphi**b)**m_j``:
``m = 0`` gives ``dphi**a``; ``m = m_star`` gives ``gamma**m_star * dphi**(a - b m_star)``,
which is phi-independent (as observed) only if ``a = b m_star``; ``m = 2`` gives
``gamma**2 * dphi**(a - 2 b)``.  Hookean (linear spring-dashpot) contacts have
``a = 2/3, b = 4/3, m_star = 1/2`` so ``2b - a = 2`` (Eq. 10).  The Hertzian
variant of Sec. V / Fig. 6 has ``a = 1, b = 4/3, m_star = 3/4`` (again ``a = b m_star``),
so ``p_QS ~ dphi**1``, ``p_Int ~ gamma**(3/4)`` and ``p_Inert ~ gamma**2 / dphi**(5/3)``.
The paper gives no Hertzian prefactors; ``ModelParams.paper(mu, contact="hertz")``
reuses the Hookean Table I/II values for phi_c, the alphas and the stress-ratio
constants, so its absolute values are only indicative.

The contributions are blended by Eq. 6, ``B(y1, y2) = (y1**w + y2**w)**(1/w)``:
``p = B(p_QS, p_Int; w_qs)`` for ``phi >= phi_c`` (``w_qs = +1``, additive) and
``p = B(p_Inert, p_Int; w_inert)`` for ``phi < phi_c`` (``w_inert = -1``, harmonic), Eq. 7.

Stress ratio (Eqs. 11-13)::

    eta_hard(I)     = eta_s + alpha_1 / ((I0 / I)**beta_1 + 1)
    eta_soft(gamma) = alpha_2 / ((gamma_0 / gamma)**beta_2 + 1)
    eta             = eta_hard(I) - eta_soft(gamma),    tau = eta * p.

The model does not keep eta positive: for mu = 0 (eta_s = 0.105 < alpha_2 = 0.2) it
turns negative at high rate; the paper fits eta_soft for mu >= 0.1 only.

mu-dependence: phi_c (Table I), eta_s and alpha_QS (Table II) are tabulated at
mu = 0, 0.1, 0.3, 0.5, 1.0 and interpolated piecewise-linearly in mu.  mu outside
[0, 1] is refused unless ``extrapolate=True``, which continues the end segments
linearly for mu > 1 (negative mu is always refused).

Sign convention (Eqs. 14-15): stresses are compression-positive, as in the
paper's Eq. 3 and Eq. 15: ``sigma = p (I - eta S_hat)``, so ``p = tr(sigma)/3 > 0``
and for simple shear ``D = gamma/2 (e_x e_z + e_z e_x)`` with ``gamma > 0`` one gets
``sigma_xz = -eta p = -tau``.  The project's scalar shear stress ``tau = eta p`` is
positive for positive shear rate.  ``stress_tensor(..., compression_positive=False)``
returns the tension-positive (Cauchy) tensor ``-sigma`` whose ``xz`` component is
``+tau``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ModelDomainError",
    "ModelParams",
    "ModelPoint",
    "MU_TABLE",
    "PHI_C_TABLE",
    "ETA_S_TABLE",
    "ALPHA_QS_TABLE",
    "QUASI_STATIC",
    "INTERMEDIATE",
    "INERTIAL",
    "interpolate_mu",
    "contributions",
    "blend",
    "pressure",
    "inertial_number",
    "eta_hard",
    "eta_soft",
    "stress_ratio",
    "shear_stress",
    "local_slope",
    "regime",
    "regime_boundary_rates",
    "evaluate",
    "phi_from_pressure",
    "PHI_MAX",
    "shear_rate_from_D",
    "stress_tensor",
    "eta",
    "tau",
]

Contact = Literal["hooke", "hertz"]

QUASI_STATIC = "quasi-static"
INTERMEDIATE = "intermediate"
INERTIAL = "inertial"

# Table I and the mu-dependent rows of Table II.
MU_TABLE = np.array([0.0, 0.1, 0.3, 0.5, 1.0])
PHI_C_TABLE = np.array([0.636, 0.613, 0.596, 0.587, 0.581])
ETA_S_TABLE = np.array([0.105, 0.268, 0.357, 0.382, 0.405])
ALPHA_QS_TABLE = np.array([0.095, 0.083, 0.14, 0.20, 0.25])

# mu-independent rows of Table II.
ALPHA_INERT = 0.021
ALPHA_INT = 0.099
I0 = 0.32
ALPHA_1 = 0.37
BETA_1 = 1.5
GAMMA_0 = 0.1
ALPHA_2 = 0.2
BETA_2 = 1.0

_EXPONENTS = {
    "hooke": {"a": 2.0 / 3.0, "b": 4.0 / 3.0, "m_star": 0.5},
    "hertz": {"a": 1.0, "b": 4.0 / 3.0, "m_star": 0.75},
}


class ModelDomainError(ValueError):
    """An argument lies outside the model's domain; ``parameter`` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


def interpolate_mu(mu: float, values: ArrayLike, *, extrapolate: bool = False) -> float:
    """Piecewise-linear interpolation of a quantity tabulated at ``MU_TABLE``.

    Raises ``ModelDomainError('mu', ...)`` for mu outside [0, 1] unless
    ``extrapolate`` (then the last segment is continued linearly for mu > 1).
    """
    mu = float(mu)
    vals = np.asarray(values, dtype=float)
    if not np.isfinite(mu):
        raise ModelDomainError("mu", f"must be finite, got {mu!r}")
    if mu < 0.0:
        raise ModelDomainError("mu", f"friction coefficient must be >= 0, got {mu}")
    if mu > MU_TABLE[-1]:
        if not extrapolate:
            raise ModelDomainError(
                "mu", f"{mu} is outside the tabulated range [0, 1]; pass extrapolate=True to extrapolate"
            )
        slope = (vals[-1] - vals[-2]) / (MU_TABLE[-1] - MU_TABLE[-2])
        return float(vals[-1] + slope * (mu - MU_TABLE[-1]))
    return float(np.interp(mu, MU_TABLE, vals))


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    """All constants of the blended model (Eqs. 6-13), in d = rho_s = k = 1 units."""

    phi_c: float
    alpha_qs: float
    alpha_int: float = ALPHA_INT
    alpha_inert: float = ALPHA_INERT
    a: float = 2.0 / 3.0
    b: float = 4.0 / 3.0
    m_star: float = 0.5
    w_qs: float = 1.0
    w_inert: float = -1.0
    eta_s: float
    I0: float = I0
    alpha_1: float = ALPHA_1
    beta_1: float = BETA_1
    gamma_0: float = GAMMA_0
    alpha_2: float = ALPHA_2
    beta_2: float = BETA_2

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
                raise ModelDomainError(f.name, f"must be a finite number, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if not 0.0 < self.phi_c < 1.0:
            raise ModelDomainError("phi_c", f"must lie in (0, 1), got {self.phi_c}")
        for name in (
            "alpha_qs",
            "alpha_int",
            "alpha_inert",
            "a",
            "b",
            "m_star",
            "I0",
            "alpha_1",
            "beta_1",
            "gamma_0",
            "beta_2",
        ):
            if getattr(self, name) <= 0.0:
                raise ModelDomainError(name, f"must be > 0, got {getattr(self, name)}")
        if self.alpha_2 < 0.0:
            raise ModelDomainError("alpha_2", f"must be >= 0, got {self.alpha_2}")
        if self.eta_s < 0.0:
            raise ModelDomainError("eta_s", f"must be >= 0, got {self.eta_s}")
        if self.w_qs <= 0.0:
            raise ModelDomainError("w_qs", f"must be > 0 (additive blend), got {self.w_qs}")
        if self.w_inert >= 0.0:
            raise ModelDomainError("w_inert", f"must be < 0 (harmonic blend), got {self.w_inert}")
        if self.inert_exponent <= 0.0:
            raise ModelDomainError("b", f"need 2b - a > 0 so that p_Inert diverges at phi_c, got {self.inert_exponent}")

    @property
    def inert_exponent(self) -> float:
        """Exponent of ``|phi - phi_c|`` in the denominator of p_Inert: ``2b - a``."""
        return 2.0 * self.b - self.a

    @property
    def collapse_consistent(self) -> bool:
        """True when ``a == b * m_star``, the condition for a phi-free intermediate asymptote."""
        return bool(np.isclose(self.a, self.b * self.m_star, rtol=1e-9, atol=1e-12))

    def replace(self, **changes: float) -> ModelParams:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def paper(cls, mu: float, contact: Contact = "hooke", *, extrapolate: bool = False) -> ModelParams:
        """Tables I and II at friction ``mu`` (piecewise-linear in mu between entries).

        ``contact="hertz"`` swaps in the Hertzian exponents a = 1, m* = 3/4, b = 4/3
        and keeps the Hookean prefactors (the paper tabulates no Hertzian ones).
        """
        if contact not in _EXPONENTS:
            raise ModelDomainError("contact", f"must be 'hooke' or 'hertz', got {contact!r}")
        return cls(
            phi_c=interpolate_mu(mu, PHI_C_TABLE, extrapolate=extrapolate),
            alpha_qs=interpolate_mu(mu, ALPHA_QS_TABLE, extrapolate=extrapolate),
            eta_s=interpolate_mu(mu, ETA_S_TABLE, extrapolate=extrapolate),
            **_EXPONENTS[contact],
        )


def _params(mu: float | None, params: ModelParams | None, contact: Contact = "hooke") -> ModelParams:
    if params is not None:
        if not isinstance(params, ModelParams):
            raise ModelDomainError("params", f"must be a ModelParams, got {type(params).__name__}")
        return params
    if mu is None:
        raise ModelDomainError("mu", "give either mu or params")
    return ModelParams.paper(mu, contact)


def _check_array(
    name: str, x: ArrayLike, *, low: float | None = None, high: float | None = None, low_inclusive: bool = False
) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ModelDomainError(name, "must be finite")
    if low is not None:
        bad = arr < low if low_inclusive else arr <= low
        if np.any(bad):
            op = ">=" if low_inclusive else ">"
            raise ModelDomainError(name, f"must be {op} {low}, got {arr[bad].ravel()[0]}")
    if high is not None and np.any(arr >= high):
        raise ModelDomainError(name, f"must be < {high}, got {arr[arr >= high].ravel()[0]}")
    return arr


#: Largest volume fraction the model is evaluated at: the densest packing of
#: equal spheres (the engine's own bound).  Above it there is no packing to
#: describe, and Eq. 8's p_QS ~ (phi - phi_c)^a would be extrapolated far beyond
#: the data (the paper's reach to phi ~ 0.65).
PHI_MAX = 0.74


def _check_phi(phi: ArrayLike) -> NDArray[np.float64]:
    return _check_array("phi", phi, low=0.0, high=PHI_MAX)


def _check_rate(rate: ArrayLike) -> NDArray[np.float64]:
    return _check_array("rate", rate, low=0.0)


def contributions(
    phi: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The three asymptotes ``(p_QS, p_Int, p_Inert)`` of Eqs. 8-10 (general exponents).

    ``p_Inert`` is ``inf`` exactly at phi = phi_c; ``p_QS`` is 0 there.
    """
    P = _params(mu, params, contact)
    phi_a, rate_a = np.broadcast_arrays(_check_phi(phi), _check_rate(rate))
    dphi = np.abs(phi_a - P.phi_c)
    p_qs = P.alpha_qs * dphi**P.a
    p_int = P.alpha_int * rate_a**P.m_star
    with np.errstate(divide="ignore"):
        p_inert = P.alpha_inert * rate_a**2 / dphi**P.inert_exponent
    return p_qs, p_int, p_inert


def blend(y1: ArrayLike, y2: ArrayLike, w: float) -> NDArray[np.float64]:
    """Eq. 6, ``(y1**w + y2**w)**(1/w)``, evaluated as ``y2 (1 + (y1/y2)**w)**(1/w)``.

    This form is safe for ``y1 = 0`` (w > 0) and ``y1 = inf`` (w < 0); ``y2 > 0`` is required.
    """
    y1 = np.asarray(y1, dtype=float)
    y2 = np.asarray(y2, dtype=float)
    with np.errstate(over="ignore"):
        return y2 * (1.0 + (y1 / y2) ** w) ** (1.0 / w)


def pressure(
    phi: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> NDArray[np.float64] | float:
    """Pressure ``p d / k`` of Eq. 7 at volume fraction ``phi`` and ``gamma_hat = rate``.

    Give either ``mu`` (paper constants, optionally Hertzian via ``contact``) or ``params``.
    Returns a float for scalar input, else an array of the broadcast shape.
    """
    P = _params(mu, params, contact)
    p_qs, p_int, p_inert = contributions(phi, rate, params=P)
    phi_a = np.broadcast_to(np.asarray(phi, dtype=float), p_qs.shape)
    above = phi_a >= P.phi_c
    p = np.where(above, blend(p_qs, p_int, P.w_qs), blend(p_inert, p_int, P.w_inert))
    return _out(p)


def _out(x: NDArray[np.float64]) -> NDArray[np.float64] | float:
    return float(x) if np.ndim(x) == 0 else x


def inertial_number(rate: ArrayLike, p: ArrayLike) -> NDArray[np.float64] | float:
    """``I = gamma_hat / sqrt(p)`` (d = rho_s = 1, p in units of k/d)."""
    rate_a = _check_array("rate", rate, low=0.0, low_inclusive=True)
    p_a = _check_array("p", p, low=0.0)
    return _out(rate_a / np.sqrt(p_a))


def eta_hard(
    I: ArrayLike, mu: float | None = None, *, params: ModelParams | None = None, contact: Contact = "hooke"
) -> NDArray[np.float64] | float:
    """Eq. 11, ``eta_s + alpha_1 / ((I0/I)**beta_1 + 1)`` (I = 0 gives eta_s)."""
    P = _params(mu, params, contact)
    I_a = _check_array("I", I, low=0.0, low_inclusive=True)
    return _out(P.eta_s + _sigmoid(I_a, P.I0, P.beta_1, P.alpha_1))


def eta_soft(
    rate: ArrayLike, mu: float | None = None, *, params: ModelParams | None = None, contact: Contact = "hooke"
) -> NDArray[np.float64] | float:
    """Eq. 12, ``alpha_2 / ((gamma_0/gamma)**beta_2 + 1)``."""
    P = _params(mu, params, contact)
    g = _check_array("rate", rate, low=0.0, low_inclusive=True)
    return _out(_sigmoid(g, P.gamma_0, P.beta_2, P.alpha_2))


def _sigmoid(x: NDArray[np.float64], x0: float, beta: float, amp: float) -> NDArray[np.float64]:
    """``amp / ((x0/x)**beta + 1)`` written as ``amp * r/(1 + r)``, r = (x/x0)**beta, safe for 0 and inf."""
    with np.errstate(over="ignore"):
        r = (x / x0) ** beta
    return np.where(np.isinf(r), amp, amp * r / (1.0 + np.where(np.isinf(r), 0.0, r)))


def stress_ratio(
    I: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> NDArray[np.float64] | float:
    """Eq. 13, ``eta(I, gamma_hat) = eta_hard(I) - eta_soft(gamma_hat)``."""
    P = _params(mu, params, contact)
    I_a, g = np.broadcast_arrays(np.asarray(I, dtype=float), np.asarray(rate, dtype=float))
    return _out(np.asarray(eta_hard(I_a, params=P)) - np.asarray(eta_soft(g, params=P)))


def shear_stress(
    phi: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> NDArray[np.float64] | float:
    """``tau = eta(I(p), gamma_hat) * p`` with p from Eq. 7."""
    P = _params(mu, params, contact)
    p = np.asarray(pressure(phi, rate, params=P))
    g = np.broadcast_to(np.asarray(rate, dtype=float), p.shape)
    eta = np.asarray(stress_ratio(np.asarray(inertial_number(g, p)), g, params=P))
    return _out(eta * p)


def local_slope(
    phi: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> NDArray[np.float64] | float:
    """Analytic ``m = d ln p / d ln gamma_hat`` of the model.

    With ``f = (y_j / p)**w`` the share of contribution j in the blend,
    ``m = f_j m_j + (1 - f_j) m_star``: the contribution-weighted mean of the asymptotic slopes.
    """
    P = _params(mu, params, contact)
    p_qs, p_int, p_inert = contributions(phi, rate, params=P)
    phi_a = np.broadcast_to(np.asarray(phi, dtype=float), p_qs.shape)
    above = phi_a >= P.phi_c
    p = np.where(above, blend(p_qs, p_int, P.w_qs), blend(p_inert, p_int, P.w_inert))
    with np.errstate(over="ignore", divide="ignore"):
        f_qs = (p_qs / p) ** P.w_qs
        f_inert = np.where(np.isinf(p_inert), 0.0, (p_inert / p) ** P.w_inert)
    m = np.where(above, (1.0 - f_qs) * P.m_star, 2.0 * f_inert + (1.0 - f_inert) * P.m_star)
    return _out(m)


def regime(
    phi: ArrayLike,
    rate: ArrayLike,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
) -> NDArray[np.str_] | str:
    """Which contribution dominates the blend at a model point.

    Above phi_c (additive blend) the larger of p_QS, p_Int dominates: "quasi-static"
    if ``p_QS > p_Int`` else "intermediate".  Below phi_c (harmonic blend) the smaller
    dominates: "inertial" if ``p_Inert < p_Int`` else "intermediate".  phi = phi_c is
    "intermediate".  For the w = +-1 blends this is the same as classifying the local
    slope (``local_slope``) by the midpoints m*/2 and (m* + 2)/2, which is what
    ``jamrheo.analysis.regimes`` does with data.
    """
    P = _params(mu, params, contact)
    p_qs, p_int, p_inert = contributions(phi, rate, params=P)
    phi_a = np.broadcast_to(np.asarray(phi, dtype=float), p_qs.shape)
    out = np.full(p_qs.shape, INTERMEDIATE, dtype=object)
    out[(phi_a > P.phi_c) & (p_qs > p_int)] = QUASI_STATIC
    out[(phi_a < P.phi_c) & (p_inert < p_int)] = INERTIAL
    if out.ndim == 0:
        return str(out[()])
    return out.astype(str)


def regime_boundary_rates(
    phi: ArrayLike, mu: float | None = None, *, params: ModelParams | None = None, contact: Contact = "hooke"
) -> NDArray[np.float64] | float:
    """Rate at which the dominant contribution changes at ``phi`` (the regime-map boundary, Fig. 2).

    Above phi_c: ``p_QS = p_Int`` -> ``gamma = (alpha_QS dphi**a / alpha_Int)**(1/m*)``.
    Below phi_c: ``p_Inert = p_Int`` -> ``gamma = (alpha_Int dphi**(2b-a) / alpha_Inert)**(1/(2-m*))``.
    Zero at phi_c.
    """
    P = _params(mu, params, contact)
    phi_a = _check_phi(phi)
    dphi = np.abs(phi_a - P.phi_c)
    g_qs = (P.alpha_qs * dphi**P.a / P.alpha_int) ** (1.0 / P.m_star)
    g_in = (P.alpha_int * dphi**P.inert_exponent / P.alpha_inert) ** (1.0 / (2.0 - P.m_star))
    return _out(np.where(phi_a >= P.phi_c, g_qs, g_in))


@dataclass(frozen=True)
class ModelPoint:
    phi: float
    rate: float
    mu: float | None
    p: float
    tau: float
    eta: float
    inertial_number: float
    regime: str
    local_slope: float

    def to_dict(self) -> dict[str, float | str | None]:
        return dataclasses.asdict(self)


def evaluate(
    phi: float, rate: float, mu: float | None = None, *, params: ModelParams | None = None, contact: Contact = "hooke"
) -> ModelPoint:
    """All model outputs at one state point."""
    P = _params(mu, params, contact)
    p = float(pressure(phi, rate, params=P))
    I = float(inertial_number(rate, p))
    eta = float(stress_ratio(I, rate, params=P))
    return ModelPoint(
        phi=float(phi),
        rate=float(rate),
        mu=None if mu is None else float(mu),
        p=p,
        tau=eta * p,
        eta=eta,
        inertial_number=I,
        regime=str(regime(phi, rate, params=P)),
        local_slope=float(local_slope(phi, rate, params=P)),
    )


def phi_from_pressure(
    p: float,
    rate: float,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
    bounds: tuple[float, float] = (0.0, PHI_MAX),
) -> float:
    """Invert Eq. 7: the volume fraction at which the model gives pressure ``p`` at ``rate``.

    p(phi) is strictly increasing at fixed rate and equals p_Int at phi_c, so the branch is
    fixed by comparing p with p_Int, and the blend inverts in closed form:
    ``y_j = (p**w - p_Int**w)**(1/w)``, then ``dphi`` from Eq. 8 or Eq. 10.
    Raises ``ModelDomainError('p', ...)`` if no phi in ``bounds`` gives ``p``.
    """
    P = _params(mu, params, contact)
    p = float(_check_array("p", p, low=0.0))
    rate = float(_check_rate(rate))
    p_int = P.alpha_int * rate**P.m_star
    if np.isclose(p, p_int, rtol=1e-14, atol=0.0):
        phi = P.phi_c
    elif p > p_int:
        p_qs = (p**P.w_qs - p_int**P.w_qs) ** (1.0 / P.w_qs)
        phi = P.phi_c + (p_qs / P.alpha_qs) ** (1.0 / P.a)
    else:
        p_inert = (p**P.w_inert - p_int**P.w_inert) ** (1.0 / P.w_inert)
        phi = P.phi_c - (P.alpha_inert * rate**2 / p_inert) ** (1.0 / P.inert_exponent)
    lo, hi = bounds
    if not (lo < phi < hi) or not np.isfinite(phi):
        p_lo = pressure(min(max(lo, 1e-12), P.phi_c), rate, params=P) if lo < P.phi_c else float("nan")
        p_hi = pressure(min(hi, PHI_MAX * (1.0 - 1e-12)), rate, params=P)
        raise ModelDomainError(
            "p",
            f"no volume fraction in ({lo}, {hi}) gives p = {p:g} at rate {rate:g} "
            f"(model range there is about {p_lo:.3g} .. {p_hi:.3g})",
        )
    return float(phi)


def shear_rate_from_D(D: ArrayLike) -> float:
    """Eq. 14, ``gamma_hat = 2 |D|`` with ``|D| = sqrt(D:D / 2)``."""
    D_a = _check_D(D)
    return float(2.0 * np.sqrt(0.5 * np.sum(D_a * D_a)))


def _check_D(D: ArrayLike) -> NDArray[np.float64]:
    D_a = np.asarray(D, dtype=float)
    if D_a.shape != (3, 3):
        raise ModelDomainError("D", f"strain-rate tensor must be 3x3, got shape {D_a.shape}")
    if not np.all(np.isfinite(D_a)):
        raise ModelDomainError("D", "must be finite")
    scale = float(np.max(np.abs(D_a)))
    if scale == 0.0:
        raise ModelDomainError("D", "is zero: the flow direction (and the model's rate) is undefined")
    if np.max(np.abs(D_a - D_a.T)) > 1e-10 * scale:
        raise ModelDomainError("D", "must be symmetric (pass the strain-rate tensor, not the velocity gradient)")
    return 0.5 * (D_a + D_a.T)


def stress_tensor(
    D: ArrayLike,
    phi: float,
    mu: float | None = None,
    *,
    params: ModelParams | None = None,
    contact: Contact = "hooke",
    compression_positive: bool = True,
) -> NDArray[np.float64]:
    """Eq. 15, ``sigma = p (I - eta S_hat)`` with ``S_hat = (D - tr(D)/3 I) / |D|``.

    ``gamma_hat = 2|D|`` (Eq. 14) sets p and eta.  Compression-positive by default
    (simple shear: ``sigma_xz = -eta p``); ``compression_positive=False`` returns ``-sigma``.
    """
    P = _params(mu, params, contact)
    D_a = _check_D(D)
    modD = float(np.sqrt(0.5 * np.sum(D_a * D_a)))
    rate = 2.0 * modD
    p = float(pressure(phi, rate, params=P))
    eta = float(stress_ratio(float(inertial_number(rate, p)), rate, params=P))
    S = D_a - np.trace(D_a) / 3.0 * np.eye(3)
    sigma = p * (np.eye(3) - eta * S / modD)
    return sigma if compression_positive else -sigma


# Short aliases matching the paper's symbols.
eta = stress_ratio
tau = shear_stress
