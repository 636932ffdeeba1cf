"""The pressure laws a refit model can use: the paper's blend of asymptotes, or a free collapse.

Each law is a :class:`PressureForm`: named constants (``ln_`` keys are the logarithm of a
positive constant), ``ln p`` as a function of them, the three asymptotes (quasi-static,
intermediate, inertial) that name a point's regime, the local slope ``d ln p / d ln rate`` and
the starting values a fit tries.  Constants may be arrays (one value a row: smooth functions of
mu evaluated at each row's mu).  With ``d = phi - phi_c`` and ``g`` the shear rate:

``refit-blend`` (v1): the paper's structure, Eqs. 6-10, with free exponents and blends::

    ln p_QS    = ln alpha_qs    + a ln|d|
    ln p_Int   = ln alpha_int   + m_star ln g              + c_int   d
    ln p_Inert = ln alpha_inert + 2 ln g - (2b - a) ln|d|  + c_inert d
    p = (p_QS**w_qs + p_Int**w_qs)**(1/w_qs) (d >= 0),  (p_Inert**w_in + p_Int**w_in)**(1/w_in) (d < 0)

``refit-collapse`` (v1): the crossover's shape left free.  On each side of phi_c::

    ln p = a ln|d| + S(x) + c d,        x = ln g - b ln|d|
    S(x) = ln alpha_int + m* x + sum_k beta_k w softplus((x_k - x) / w),    m* = a / b

``refit-collapse`` (v2): v1 times a softness factor::

    ln p = (v1) - lambda_s ln(1 + (g / g_s)**2)

At fixed phi below phi_c the Bagnold coefficient p/g**2 is flat to 1e-2 and then falls, by
30-60 % at g = 0.1, as far from phi_c (phi = 0.45) as near it: soft particles whose collisions
last a fair share of the time between them (Campbell's elastic-inertial flow), which the
collapse, organised by g/|d|**b, cannot place.  The factor acts on both sides, so p stays
continuous at phi_c (on the inertial side alone it fitted as well, but jumped there); the
critical law p ~ g**m* is then that of g << g_s.  As fitted to the campaign, g_s is 0.004-0.02
and the factor mostly tilts the high-rate slope by -2 lambda_s (docs/refit.md): two constants,
10 more points within 10 % with the stress ratio v2.

``refit-collapse`` (v3): v2 with a softness scale that moves with phi::

    ln p = (v1) - lambda_s ln(1 + (g / g_s(phi))**2),    ln g_s(phi) = ln g_s + c_s d

One fixed g_s cannot put the bend of a dilute isochore (phi = 0.45, where p/g**2 falls from
g ~ 1e-2) and the high-rate tilt near phi_c at the rates the data ask for; with c_s free, on v2's 524
campaign points, a one-off fit put 488 within 10 % in place of 477 and the misses away from phi_c
went from 21 to 10 (the committed file's counts: docs/refit.md).
d = 0 leaves g_s as it was, so p stays continuous at phi_c.  v1 and v2 files still load.

``S`` is piecewise linear with K smooth kinks at ``x_k = x_c + (k - (K-1)/2) h`` (width
``w = h/2``).  Its slope is m* as x -> +inf (the intermediate regime, p ~ g**m* whatever d),
and, by the constraint on ``sum beta_k``, 2 as x -> -inf below phi_c (Bagnold) and 0 above
(quasi-static, p ~ |d|**a).  Both sides share ``ln alpha_int`` and m* = a/b, so p is continuous
at phi_c, where it is ``alpha_int g**m*``: the critical point of the blend, without the blend's
single exponent deciding how sharply every isochore turns.  The asymptote prefactors follow:
``ln alpha_qs = ln alpha_int + sum_k beta_k x_k`` on the upper side, ``ln alpha_inert`` the same
on the lower.  Why: per mu it describes 483 of 524 campaign points within 10 % in p against 467
for the blend (``bench/results/refit_forms.md``); the misses it removes are the strip just
below phi_c and the sharp bend of dilute isochores, where one blend exponent per mu cannot be
both sharp and soft (docs/refit.md).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import model
from .table import StateTable

__all__ = ["PressureForm", "BLEND", "COLLAPSE", "COLLAPSE_V1", "COLLAPSE_V2", "FORMS", "BY_ID", "KINKS"]

Array = NDArray[np.float64]
Constants = Mapping[str, Array]


@dataclass(frozen=True)
class PressureForm:
    """One pressure law: its constants and what can be computed from them."""

    name: str
    version: int
    keys: tuple[str, ...]
    #: ``ln p`` at (phi, rate).
    log_pressure: Callable[[Constants, Array, Array], Array]
    #: ``ln p_QS, ln p_Int, ln p_Inert`` and the side ``phi >= phi_c``.
    asymptotes: Callable[[Constants, Array, Array], tuple[Array, Array, Array, Array]]
    #: ``d ln p / d ln rate``.
    local_slope: Callable[[Constants, Array, Array], Array]
    #: Starting values of a single-mu fit (several; the best fit wins).
    starts: Callable[[StateTable, model.Contact, Array], list[dict[str, float]]]
    #: Constants derived from the fitted ones (natural values), reported beside them.
    derived: Callable[[Constants], dict[str, Array]]
    #: Bounds of the single-mu fits (keys not named are unbounded; phi_c: the data's range).
    bounds: Mapping[str, tuple[float, float]]

    @property
    def id(self) -> str:
        """``name/version``: what a fitted part keeps to find its law again (:data:`BY_ID`)."""
        return f"{self.name}/{self.version}"


# -- refit-blend --------------------------------------------------------------------------
BLEND_KEYS = (
    "phi_c",
    "ln_alpha_qs",
    "ln_alpha_int",
    "ln_alpha_inert",
    "a",
    "b",
    "m_star",
    "ln_w_qs",
    "ln_w_inert_mag",
    "c_int",
    "c_inert",
)


def _blend_asymptotes(c: Constants, phi: Array, rate: Array) -> tuple[Array, Array, Array, Array]:
    d = phi - c["phi_c"]
    lr = np.log(rate)
    with np.errstate(divide="ignore"):
        ld = np.log(np.abs(d))
    l_qs = c["ln_alpha_qs"] + c["a"] * ld
    l_int = c["ln_alpha_int"] + c["m_star"] * lr + c["c_int"] * d
    l_in = c["ln_alpha_inert"] + 2.0 * lr - (2.0 * c["b"] - c["a"]) * ld + c["c_inert"] * d
    return l_qs, l_int, l_in, d >= 0.0


def _blend_log_pressure(c: Constants, phi: Array, rate: Array) -> Array:
    l_qs, l_int, l_in, above = _blend_asymptotes(c, phi, rate)
    wq, wi = np.exp(c["ln_w_qs"]), -np.exp(c["ln_w_inert_mag"])
    with np.errstate(invalid="ignore", over="ignore"):
        up = l_int + np.logaddexp(0.0, wq * (l_qs - l_int)) / wq
        dn = l_int + np.logaddexp(0.0, wi * (l_in - l_int)) / wi
    return np.where(above, up, dn)


def _blend_local_slope(c: Constants, phi: Array, rate: Array) -> Array:
    """The blend-share-weighted mean of the asymptotic slopes (0, m*, 2)."""
    l_qs, _l_int, l_in, above = _blend_asymptotes(c, phi, rate)
    lp = _blend_log_pressure(c, phi, rate)
    with np.errstate(over="ignore", invalid="ignore"):
        f_qs = np.exp(np.exp(c["ln_w_qs"]) * (l_qs - lp))
        f_in = np.exp(-np.exp(c["ln_w_inert_mag"]) * (l_in - lp))
    f_qs = np.nan_to_num(f_qs, nan=0.0, posinf=1.0)
    f_in = np.nan_to_num(f_in, nan=0.0, posinf=1.0)
    return np.where(above, (1.0 - f_qs) * c["m_star"], 2.0 * f_in + (1.0 - f_in) * c["m_star"])


def _alpha_int_start(table: StateTable, m_star: float) -> float:
    hi = table.rate >= np.max(table.rate) * 0.99
    return float(np.median(table.p[hi] / table.rate[hi] ** m_star))


def _blend_starts(table: StateTable, contact: model.Contact, phi_cs: Array) -> list[dict[str, float]]:
    P = model.ModelParams.paper(0.5, contact)
    alpha_int = _alpha_int_start(table, P.m_star)
    return [
        {
            "phi_c": float(pc),
            "ln_alpha_qs": float(np.log(0.3)),
            "ln_alpha_int": float(np.log(alpha_int)),
            "ln_alpha_inert": float(np.log(0.025)),
            "a": P.a,
            "b": P.b,
            "m_star": P.m_star,
            "ln_w_qs": 0.0,
            "ln_w_inert_mag": 0.0,
            "c_int": 0.0,
            "c_inert": 0.0,
        }
        for pc in phi_cs
    ]


_EXPONENT_BOUNDS = {"a": (0.2, 3.0), "b": (0.5, 4.0), "ln_alpha_int": (-15.0, 5.0)}

BLEND = PressureForm(
    name="refit-blend",
    version=1,
    keys=BLEND_KEYS,
    log_pressure=_blend_log_pressure,
    asymptotes=_blend_asymptotes,
    local_slope=_blend_local_slope,
    starts=_blend_starts,
    derived=lambda c: {},
    bounds={
        **_EXPONENT_BOUNDS,
        "ln_alpha_qs": (-15.0, 5.0),
        "ln_alpha_inert": (-15.0, 5.0),
        "m_star": (0.1, 1.5),
        "ln_w_qs": (-3.0, 3.0),
        "ln_w_inert_mag": (-3.0, 3.0),
        "c_int": (-60.0, 60.0),
        "c_inert": (-60.0, 60.0),
    },
)


# -- refit-collapse -----------------------------------------------------------------------
#: Kinks of each side's scaling function: 5 was best of 3-6, per mu (bench/refit_forms.py) and
#: in the global fit (docs/refit.md).
KINKS = 5
_SIDES = ("lo", "up")  # lo: phi < phi_c (inertial side), up: phi >= phi_c (quasi-static side)
COLLAPSE_KEYS = (
    "phi_c",
    "a",
    "b",
    "ln_alpha_int",
    "c_lo",
    "c_up",
    "xc_lo",
    "ln_h_lo",
    "xc_up",
    "ln_h_up",
    *(f"beta_{s}_{k}" for s in _SIDES for k in range(KINKS - 1)),
)
#: Slope of S as x -> -inf minus m*: -(m* - 2) below phi_c, -m* above (see the module docstring).
_FAR = {"lo": 2.0, "up": 0.0}


def _kinks(c: Constants, side: str) -> tuple[Array, Array, Array]:
    """Kink positions and amplitudes (each ``(K, ...)``) and the width, of one side."""
    m_star = c["a"] / c["b"]
    free = [np.asarray(c[f"beta_{side}_{k}"], dtype=float) for k in range(KINKS - 1)]
    last = (m_star - _FAR[side]) - sum(free)
    beta = np.stack(np.broadcast_arrays(*free, last))
    h = np.exp(np.asarray(c[f"ln_h_{side}"], dtype=float))
    offsets = (np.arange(KINKS) - (KINKS - 1) / 2).reshape((KINKS,) + (1,) * np.ndim(h))
    return np.asarray(c[f"xc_{side}"]) + offsets * h, beta, 0.5 * h


def _along(xk: Array, beta: Array, x: Array) -> tuple[Array, Array]:
    """Kinks of scalar constants against a column of points: a trailing axis to broadcast on."""
    if xk.ndim == 1 and np.ndim(x) >= 1:
        return xk[:, None], beta[:, None]
    return xk, beta


def _scaling_function(c: Constants, side: str, x: Array) -> Array:
    xk, beta, w = _kinks(c, side)
    xk, beta = _along(xk, beta, x)
    return c["ln_alpha_int"] + c["a"] / c["b"] * x + np.sum(beta * w * np.logaddexp(0.0, (xk - x) / w), axis=0)


def _scaling_variable(c: Constants, phi: Array, rate: Array) -> tuple[Array, Array, Array]:
    d = phi - c["phi_c"]
    ld = np.log(np.maximum(np.abs(d), 1e-12))  # at d = 0 exactly the limit x -> inf is taken numerically
    return d, ld, np.log(rate) - c["b"] * ld


def _collapse_log_pressure(c: Constants, phi: Array, rate: Array) -> Array:
    d, ld, x = _scaling_variable(c, phi, rate)
    lo = c["a"] * ld + _scaling_function(c, "lo", x) + c["c_lo"] * d
    up = c["a"] * ld + _scaling_function(c, "up", x) + c["c_up"] * d
    return np.where(d < 0.0, lo, up)


def _far_prefactor(c: Constants, side: str) -> Array:
    """``ln alpha`` of the x -> -inf asymptote of S on ``side`` (alpha_inert below, alpha_qs above)."""
    xk, beta, _w = _kinks(c, side)
    return c["ln_alpha_int"] + np.sum(beta * xk, axis=0)


def _collapse_asymptotes(c: Constants, phi: Array, rate: Array) -> tuple[Array, Array, Array, Array]:
    d, ld, _x = _scaling_variable(c, phi, rate)
    lr = np.log(rate)
    side_c = np.where(d < 0.0, c["c_lo"], c["c_up"])
    l_qs = _far_prefactor(c, "up") + c["a"] * ld + c["c_up"] * d
    l_int = c["ln_alpha_int"] + c["a"] / c["b"] * lr + side_c * d
    l_in = _far_prefactor(c, "lo") + 2.0 * lr - (2.0 * c["b"] - c["a"]) * ld + c["c_lo"] * d
    return l_qs, l_int, l_in, d >= 0.0


def _collapse_local_slope(c: Constants, phi: Array, rate: Array) -> Array:
    """dS/dx = m* - sum_k beta_k sigmoid((x_k - x)/w), on the side of the point."""
    d, _ld, x = _scaling_variable(c, phi, rate)
    out = []
    for side in _SIDES:
        xk, beta, w = _kinks(c, side)
        xk, beta = _along(xk, beta, x)
        share = 0.5 * (1.0 + np.tanh(0.5 * (xk - x) / w))  # the logistic function, overflow-free
        out.append(c["a"] / c["b"] - np.sum(beta * share, axis=0))
    return np.where(d < 0.0, out[0], out[1])


def _collapse_starts(table: StateTable, contact: model.Contact, phi_cs: Array) -> list[dict[str, float]]:
    P = model.ModelParams.paper(0.5, contact)
    out = []
    for pc in phi_cs:
        d = table.phi - pc
        if np.sum(d < 0) < 5 or np.sum(d >= 0) < 5:
            continue
        for a, b in ((P.a * 1.5, P.b * 1.1), (P.a, P.b)):  # frictionless flows sit near the first
            x = np.log(table.rate) - b * np.log(np.maximum(np.abs(d), 1e-6))
            m_star = a / b
            st = {"phi_c": float(pc), "a": a, "b": b, "ln_alpha_int": float(np.log(_alpha_int_start(table, m_star)))}
            for side, xs in (("lo", x[d < 0]), ("up", x[d >= 0])):
                st[f"c_{side}"] = 0.0
                st[f"xc_{side}"] = float(np.median(xs))
                spread = float(np.quantile(xs, 0.9) - np.quantile(xs, 0.1))
                st[f"ln_h_{side}"] = float(np.log(max(spread, 0.5) / (KINKS - 1)))
                for k in range(KINKS - 1):
                    st[f"beta_{side}_{k}"] = (m_star - _FAR[side]) / KINKS
            out.append(st)
    return out


def _collapse_derived(c: Constants) -> dict[str, Array]:
    out = {
        "m_star": c["a"] / c["b"],
        "alpha_qs": np.exp(_far_prefactor(c, "up")),
        "alpha_inert": np.exp(_far_prefactor(c, "lo")),
    }
    for side in _SIDES:
        _xk, beta, _w = _kinks(c, side)
        out[f"beta_{side}_{KINKS - 1}"] = beta[-1]
    return out


COLLAPSE_V1 = PressureForm(
    name="refit-collapse",
    version=1,
    keys=COLLAPSE_KEYS,
    log_pressure=_collapse_log_pressure,
    asymptotes=_collapse_asymptotes,
    local_slope=_collapse_local_slope,
    starts=_collapse_starts,
    derived=_collapse_derived,
    bounds={**_EXPONENT_BOUNDS, "ln_h_lo": (np.log(0.05), np.log(20.0)), "ln_h_up": (np.log(0.05), np.log(20.0))},
)


# -- refit-collapse v2 and v3: the softness factor ----------------------------------------------------
SOFT_KEYS = ("ln_g_s", "lambda_s")
#: The factor's power of g at g >> g_s is -2 lambda_s (beta 2 fixed: per-mu fits with it free
#: wandered to 0.2-7 without a better fit, and a free g_s ran off to infinity where the factor
#: is not needed, mu >= 0.3; with the amplitude lambda_s, "not needed" is lambda_s = 0).
SOFT_POWER = 2.0


def _softness(c: Constants, phi: Array, rate: Array) -> tuple[Array, Array]:
    """``-lambda_s ln(1 + (g/g_s)**2)`` and its slope in ln g; v3 moves g_s with phi (no ``c_s``: v2)."""
    ln_g_s = c["ln_g_s"] + (c["c_s"] * (phi - c["phi_c"]) if "c_s" in c else 0.0)
    z = SOFT_POWER * (np.log(rate) - ln_g_s)
    logistic = 0.5 * (1.0 + np.tanh(0.5 * z))
    return -c["lambda_s"] * np.logaddexp(0.0, z), -c["lambda_s"] * SOFT_POWER * logistic


def _soft_log_pressure(c: Constants, phi: Array, rate: Array) -> Array:
    return _collapse_log_pressure(c, phi, rate) + _softness(c, phi, rate)[0]


def _soft_local_slope(c: Constants, phi: Array, rate: Array) -> Array:
    return _collapse_local_slope(c, phi, rate) + _softness(c, phi, rate)[1]


def _soft_starts(table: StateTable, contact: model.Contact, phi_cs: Array) -> list[dict[str, float]]:
    return [
        {**st, "ln_g_s": float(np.log(g_s)), "lambda_s": 1.0}
        for st in _collapse_starts(table, contact, phi_cs)
        for g_s in (0.15, 0.4)
    ]


COLLAPSE_V2 = PressureForm(
    name="refit-collapse",
    version=2,
    keys=COLLAPSE_KEYS + SOFT_KEYS,
    log_pressure=_soft_log_pressure,
    asymptotes=_collapse_asymptotes,  # the regimes' asymptotes are those of rigid particles
    local_slope=_soft_local_slope,
    starts=_soft_starts,
    derived=_collapse_derived,
    bounds={**COLLAPSE_V1.bounds, "ln_g_s": (float(np.log(1e-3)), float(np.log(10.0))), "lambda_s": (-1.0, 5.0)},
)


def _moving_soft_starts(table: StateTable, contact: model.Contact, phi_cs: Array) -> list[dict[str, float]]:
    # v2's starts with a fixed scale.  A second start at c_s = 20 made the campaign's fit take 1.7x as
    # long and end at a higher floor (6.2 % against 6.1 %, 490 points within 10 % against 492): the
    # best per-mu start is not the best node for the fit across mu.
    return [{**st, "c_s": 0.0} for st in _soft_starts(table, contact, phi_cs)]


COLLAPSE = PressureForm(
    name="refit-collapse",
    version=3,
    keys=COLLAPSE_V2.keys + ("c_s",),
    log_pressure=_soft_log_pressure,
    asymptotes=_collapse_asymptotes,
    local_slope=_soft_local_slope,
    starts=_moving_soft_starts,
    derived=_collapse_derived,
    bounds={**COLLAPSE_V2.bounds, "c_s": (-50.0, 50.0)},
)

#: The latest version of each law, by name (what a fit uses).
FORMS = {f.name: f for f in (BLEND, COLLAPSE)}
#: Every version, by :attr:`PressureForm.id` (what a model file may name).
BY_ID = {f.id: f for f in (BLEND, COLLAPSE_V1, COLLAPSE_V2, COLLAPSE)}
