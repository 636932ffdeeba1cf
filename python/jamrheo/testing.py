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

from collections.abc import Sequence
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
