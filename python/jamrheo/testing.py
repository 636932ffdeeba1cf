"""Test helpers: synthetic state-point tables drawn from the model, and Hypothesis strategies.

Noise model of ``synthetic_table`` (stated so tests can reason about it):

* ``ln p_obs = ln p_model + s_p * N(0, 1)`` with ``s_p = noise * (1 + near_phic * exp(-|phi - phi_c| / phic_width))``,
  so ``near_phic > 0`` makes points near the jamming point noisier (as in Fig. 3a);
  ``p_err = s_p * p_obs`` (the relative error is ``s_p``).
* ``ln tau_obs = ln tau_model + s_tau * N(0, 1)`` independently, ``s_tau = tau_noise`` (default ``noise``),
  ``tau_err = s_tau * tau_obs``.
* ``p_std`` (temporal fluctuation, Fig. 3b) follows a *toy* law, not one from the paper:
  ``p_std / p = 0.05 + fluct_amp / (1 + rate / 1e-4) * exp(-(phi - phi_c + fluct_shift)**2 / (2 fluct_width**2))``
  times 10 % log-normal noise.  Its peak sits ``fluct_shift`` below phi_c, as the paper observes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .analysis import model
from .analysis.model import ModelParams
from .analysis.table import StateTable

__all__ = [
    "DEFAULT_OFFSETS",
    "DEFAULT_RATES",
    "synthetic_table",
    "model_params",
    "state_points",
    "FUZZ_MAX_N",
    "config_value",
    "engine_configs",
    "shear_configs",
    "run_controls",
]

DEFAULT_OFFSETS = np.array(
    [-0.08, -0.05, -0.03, -0.02, -0.012, -0.007, -0.004, 0.004, 0.007, 0.012, 0.02, 0.03, 0.05, 0.08]
)
DEFAULT_RATES = np.logspace(-6, 0, 13)


def synthetic_table(
    params: ModelParams | None = None,
    *,
    mu: float = 0.5,
    contact: model.Contact = "hooke",
    phis: ArrayLike | None = None,
    rates: ArrayLike | None = None,
    noise: float = 0.05,
    tau_noise: float | None = None,
    near_phic: float = 0.0,
    phic_width: float = 0.005,
    fluct_amp: float = 2.0,
    fluct_shift: float = 0.002,
    fluct_width: float = 0.004,
    seed: int = 0,
    with_errors: bool = True,
    with_fluctuations: bool = True,
) -> StateTable:
    """A full (phi x rate) grid of model state points with multiplicative log-normal noise.

    ``params`` defaults to ``ModelParams.paper(mu, contact)``; pass other constants to test
    recovery of non-paper values.  ``phis`` defaults to ``phi_c + DEFAULT_OFFSETS``.
    ``noise = 0`` gives exact model values (errors are then omitted unless ``with_errors``
    and a positive noise level).
    """
    P = params if params is not None else ModelParams.paper(mu, contact)
    rng = np.random.default_rng(seed)
    phis_a = np.asarray(P.phi_c + DEFAULT_OFFSETS if phis is None else phis, dtype=float)
    rates_a = np.asarray(DEFAULT_RATES if rates is None else rates, dtype=float)
    phi, rate = (g.ravel() for g in np.meshgrid(phis_a, rates_a, indexing="ij"))
    p_true = np.asarray(model.pressure(phi, rate, params=P))
    tau_true = np.asarray(model.shear_stress(phi, rate, params=P))
    s_p = noise * (1.0 + near_phic * np.exp(-np.abs(phi - P.phi_c) / phic_width))
    s_tau = np.full_like(phi, noise if tau_noise is None else tau_noise)
    p = p_true * np.exp(s_p * rng.standard_normal(phi.size))
    tau = tau_true * np.exp(s_tau * rng.standard_normal(phi.size))
    cols: dict[str, Any] = {"phi": phi, "rate": rate, "mu": np.full_like(phi, mu), "p": p, "tau": tau}
    if with_errors and noise > 0:
        cols["p_err"] = s_p * p
        cols["tau_err"] = s_tau * np.abs(tau)
    if with_fluctuations:
        peak = np.exp(-((phi - P.phi_c + fluct_shift) ** 2) / (2.0 * fluct_width**2))
        ratio = 0.05 + fluct_amp / (1.0 + rate / 1e-4) * peak
        cols["p_std"] = ratio * p * np.exp(0.1 * rng.standard_normal(phi.size))
    return StateTable(**cols)


# -- Hypothesis strategies ----------------------------------------------------------------
def model_params(contact: model.Contact = "hooke") -> Any:
    """Strategy for ``ModelParams`` with constants varied around (but not at) the paper's."""
    from hypothesis import strategies as st

    ex = model.ModelParams.paper(0.5, contact)
    frac = st.floats(0.5, 2.0)

    @st.composite
    def _build(draw: Any) -> ModelParams:
        return ModelParams(
            phi_c=draw(st.floats(0.56, 0.65)),
            alpha_qs=ex.alpha_qs * draw(frac),
            alpha_int=ex.alpha_int * draw(frac),
            alpha_inert=ex.alpha_inert * draw(frac),
            a=ex.a,
            b=ex.b,
            m_star=ex.m_star,
            eta_s=draw(st.floats(0.1, 0.5)),
            I0=ex.I0 * draw(frac),
            alpha_1=ex.alpha_1 * draw(frac),
            beta_1=ex.beta_1 * draw(st.floats(0.7, 1.4)),
            gamma_0=ex.gamma_0 * draw(frac),
            alpha_2=draw(st.floats(0.0, 0.09)),
            beta_2=ex.beta_2 * draw(st.floats(0.7, 1.4)),
        )

    return _build()


def state_points(
    phi_range: Sequence[float] = (0.45, 0.7),
    log10_rate_range: Sequence[float] = (-7.0, 0.0),
    mu_range: Sequence[float] = (0.0, 1.0),
) -> Any:
    """Strategy for ``(phi, rate, mu)`` tuples inside the model's domain."""
    from hypothesis import strategies as st

    return st.tuples(st.floats(*phi_range), st.floats(*log10_rate_range).map(lambda x: 10.0**x), st.floats(*mu_range))


# -- fuzzing the configuration --------------------------------------------------------------
#
# Strategies over every keyword of the engine's schema (``_core.CONFIG_SCHEMA``), drawn from
# three pools per kind: values inside the domain, edge values (the domain's ends, tiny and
# huge magnitudes, numpy scalar types) and invalid ones (NaN, infinities, wrong types, out
# of range).  Particle counts and sample intervals are kept small so that a run stays short:
# a fuzz campaign must never hang on a valid but enormous configuration.

#: The largest particle count a fuzzed configuration may ask the engine to build.
FUZZ_MAX_N = 400

_NUMPY_FLOATS = (np.float64, np.float32)
_NUMPY_INTS = (np.int64, np.int32, np.uint16)

#: Valid ranges by keyword (a draw from the valid pool lies here); edges come from these too.
_VALID_FLOAT: dict[str, tuple[float, float]] = {
    "phi": (1e-3, 0.62),
    "polydispersity": (0.0, 0.5),
    "diameter": (0.2, 5.0),
    "density": (0.1, 10.0),
    "kn": (0.1, 10.0),
    "kt_over_kn": (0.0, 1.0),
    "restitution": (0.05, 1.0),
    "gamma_n": (0.0, 1.0),
    "gamma_t": (0.0, 1.0),
    "mu": (0.0, 2.0),
    "shear_rate": (-0.1, 0.1),
    "dt_over_tc": (1e-3, 0.2),
    "skin": (0.01, 1.0),
    "hertz_ref_overlap": (1e-4, 0.2),
    "max_overlap": (0.05, 0.9),
}
_VALID_INT: dict[str, tuple[int, int]] = {
    "n": (60, FUZZ_MAX_N),
    "sample_interval": (1, 50),
    "seed": (0, 2**64 - 1),
    "threads": (0, 2),
}


def _mostly(valid: Any, *others: Any) -> Any:
    """``valid`` seven times in ten, else one of ``others`` (equally likely)."""
    from hypothesis import strategies as st

    return st.integers(0, 9).flatmap(lambda k: valid if k < 7 else others[(k - 7) * len(others) // 3])


def _as_numpy_float(t: tuple[float, type]) -> Any:
    with np.errstate(over="ignore"):  # 1e300 as float32 is inf: an edge value too
        return t[1](t[0])


def _float_value(name: str) -> Any:
    from hypothesis import strategies as st

    lo, hi = _VALID_FLOAT.get(name, (0.0, 1.0))
    valid = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    edge = st.sampled_from([lo, hi, 0.0, -0.0, 5e-324, 1e-300, 1e300, -1e-300, 2.0**-30])
    invalid = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 1e308, 7.0])
    numpy_number = st.tuples(st.one_of(valid, edge, invalid), st.sampled_from(_NUMPY_FLOATS)).map(_as_numpy_float)
    wrong_type = st.sampled_from(["0.5", True, [0.5], complex(0.5, 0.0)])
    # Mostly valid, so that many configurations get built and run.
    return _mostly(valid, edge, invalid, numpy_number, wrong_type)


def _int_value(name: str) -> Any:
    from hypothesis import strategies as st

    lo, hi = _VALID_INT.get(name, (0, 100))
    valid = st.integers(lo, hi)
    edge = st.sampled_from([lo, hi, 0, 1, 2**63, 2**64 - 1])
    invalid = st.sampled_from([-1, 2**64, 10**40, -(2**70)])
    if name == "n":  # large counts: refused (memory, 32-bit indices), never built
        edge = st.sampled_from([lo, hi, 0, 1, 2, 10, 10**12, 2**32, 2**64 - 1])
    if name == "sample_interval":
        edge = st.sampled_from([lo, hi, 0, 2**64 - 1])
    if name == "threads":
        edge = st.sampled_from([0, 1, 2, 1025, 2**64 - 1])
    numpy_number = st.tuples(st.integers(max(lo, 0), min(hi, 30000)), st.sampled_from(_NUMPY_INTS)).map(
        lambda t: t[1](t[0])
    )
    wrong_type = st.sampled_from([1.5, "3", True, b"1"])
    return _mostly(valid, edge, invalid, numpy_number, wrong_type)


def config_value(field: Mapping[str, Any]) -> Any:
    """Strategy for one value of a schema field (a dict of ``_core.CONFIG_SCHEMA``): valid, edge or invalid."""
    from hypothesis import strategies as st

    name, kind = field["name"], field["kind"]
    if kind == "int":
        return _int_value(name)
    if kind == "float":
        return _float_value(name)
    if kind == "optional float":
        return st.one_of(st.none(), _float_value(name))
    if kind == "bool":
        return _mostly(st.booleans(), st.just(np.bool_(True)), st.just(1), st.just("yes"))
    if kind == "str":
        return _mostly(
            st.sampled_from(["hooke", "hertz"]), st.sampled_from(["HERTZ", "lsd", "linear"]), st.just("jkr"), st.just(3)
        )
    raise ValueError(f"unknown kind {kind!r} of field {name!r}")


def engine_configs(max_fields: int | None = 8) -> Any:
    """Strategy for keyword dicts of ``jamrheo.Simulation``: a random subset of every schema field.

    ``n`` is always present (drawn small or absurd, never a large valid count) so that
    building a valid configuration stays cheap.
    """
    from hypothesis import strategies as st

    from . import _core

    fields = [f for f in _core.CONFIG_SCHEMA]
    by_name = {f["name"]: f for f in fields}
    names = [f["name"] for f in fields if f["name"] != "n"]

    @st.composite
    def _build(draw: Any) -> dict[str, Any]:
        chosen = draw(st.lists(st.sampled_from(names), unique=True, max_size=max_fields or len(names)))
        kw = {name: draw(config_value(by_name[name])) for name in chosen}
        kw["n"] = draw(config_value(by_name["n"]))
        if "restitution" in kw and "gamma_n" in kw and draw(st.booleans()):
            kw.pop("gamma_n")  # both given is an error; keep that case but not always
        return kw

    return _build()


#: ShearConfig name of an engine keyword where they differ.
_SHEAR_NAMES = {"shear_rate": "rate", "restitution": "e"}


def shear_configs() -> Any:
    """Strategy for keyword dicts of :class:`jamrheo.ShearConfig` (the engine keywords renamed)."""
    return engine_configs().map(lambda kw: {_SHEAR_NAMES.get(k, k): v for k, v in kw.items()})


def run_controls() -> Any:
    """Strategy for keyword dicts of :class:`jamrheo.RunControl`: short runs, edge and invalid values."""
    from hypothesis import strategies as st

    def value(lo: float, hi: float) -> Any:
        valid = st.floats(lo, hi)
        bad = st.sampled_from([0.0, -1.0, math.nan, math.inf, "1", True])
        return st.one_of(valid, valid, valid, bad, valid.map(np.float32))

    return st.fixed_dictionaries(
        {},
        optional={
            "rel_err": st.one_of(value(1e-3, 0.9), st.sampled_from([1.0, 1.5])),
            "max_strain": value(1e-3, 0.5),
            "min_strain": value(1e-3, 0.5),
            "chunk_strain": value(1e-3, 0.5),
        },
    )
