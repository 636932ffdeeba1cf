"""Figures in the manner of the paper, data as markers and the model as lines.

Uses matplotlib's object API with the Agg canvas (no pyplot, no global state, no windows).
Each ``plot_*`` function returns a ``matplotlib.figure.Figure``; ``plot_all`` writes PNGs.
The model drawn is ``params`` if given, else the paper's constants at the table's mu.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import model, phic, regimes
from .collapse import eta_star, eta_star_model, scaled
from .model import INERTIAL, INTERMEDIATE, QUASI_STATIC, ModelParams
from .table import StateTable

__all__ = [
    "plot_isochores",
    "plot_regime_map",
    "plot_fluctuations",
    "plot_pressure_collapse",
    "plot_eta_vs_I",
    "plot_eta_collapse",
    "plot_all",
]

_REGIME_STYLE = {
    QUASI_STATIC: ("tab:blue", "s"),
    INTERMEDIATE: ("tab:green", "o"),
    INERTIAL: ("tab:red", "^"),
    regimes.UNDETERMINED: ("0.6", "x"),
}


def _figure(ncols: int = 1) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(6.4 * ncols, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _params(table: StateTable, params: ModelParams | None) -> ModelParams:
    return params if params is not None else ModelParams.paper(float(table.mu[0]), extrapolate=True)


def _colours(phis: np.ndarray) -> dict[float, tuple[float, ...]]:
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    n = max(len(phis) - 1, 1)
    return {float(f): cmap(0.95 * i / n) for i, f in enumerate(phis)}


def _legend(ax: Axes, title: str = r"$\phi$") -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(
            fontsize=7, title=title, title_fontsize=8, ncol=2 if len(handles) > 8 else 1, loc="best", frameon=False
        )


def _mu_title(table: StateTable, what: str) -> str:
    return f"{what}, $\\mu = {float(table.mu[0]):g}$"


def plot_isochores(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Fig. 1: p d/k against gamma_hat, one colour per phi, model isochores as lines."""
    t = table.for_mu(None)
    P = _params(t, params)
    fig, (ax,) = _figure()
    iso = t.isochores()
    col = _colours(np.array([f for _m, f, _i in iso]))
    g = np.logspace(np.log10(t.rate.min()) - 0.3, np.log10(t.rate.max()) + 0.3, 200)
    for _mu, phi, idx in iso:
        c = col[phi]
        yerr = t.p_err[idx] if t.has("p_err") else None
        ax.errorbar(t.rate[idx], t.p[idx], yerr=yerr, fmt="o", ms=4, color=c, label=f"{phi:.4g}")
        ax.plot(g, model.pressure(phi, g, params=P), "-", lw=1, color=c)
    ax.plot(g, P.alpha_int * g**P.m_star, "k--", lw=1, label=r"$p_{\rm Int}$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\hat\gamma$")
    ax.set_ylabel(r"$p d / k$")
    ax.set_title(_mu_title(t, f"Isochores ($\\phi_c = {P.phi_c:.4g}$)"))
    _legend(ax)
    return fig


def plot_regime_map(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Fig. 2: phi against gamma_hat, each state point marked by the regime of its local slope,
    with the model's boundaries (equal contributions) as lines."""
    t = table.for_mu(None)
    P = _params(t, params)
    res = regimes.local_slopes(t, m_star=P.m_star)
    fig, (ax,) = _figure()
    for name, (c, mk) in _REGIME_STYLE.items():
        sel = res.regime == name
        if np.any(sel):
            ax.scatter(t.rate[sel], t.phi[sel], c=c, marker=mk, s=22, label=name)
    lo, hi = float(t.phi.min()), float(t.phi.max())
    span = max(hi - P.phi_c, P.phi_c - lo, 0.0) + 0.01
    dph = np.logspace(-8, np.log10(span), 300)
    for side, ph in (("above", P.phi_c + dph), ("below", P.phi_c - dph)):
        ax.plot(
            model.regime_boundary_rates(ph, params=P),
            ph,
            "k-",
            lw=1.2,
            label="model boundary" if side == "above" else None,
        )
    ax.axhline(P.phi_c, color="k", ls=":", lw=1, label=rf"$\phi_c = {P.phi_c:.4g}$")
    ax.set_xscale("log")
    ax.set_xlim(t.rate.min() / 3, t.rate.max() * 3)
    ax.set_ylim(lo - 0.005, hi + 0.005)
    ax.set_xlabel(r"$\hat\gamma$")
    ax.set_ylabel(r"$\phi$")
    lo_t, hi_t = regimes.thresholds(P.m_star)
    ax.set_title(_mu_title(t, f"Regime map (slope thresholds {lo_t:g}, {hi_t:g})"))
    ax.legend(fontsize=8, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def plot_fluctuations(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Fig. 3b: sigma_p / p against phi at the lowest rate, with phi_c (model) and the fitted peak."""
    t = table.for_mu(None)
    P = _params(t, params)
    fig, (ax,) = _figure()
    if not t.has("p_std"):
        ax.text(0.5, 0.5, "no p_std column", ha="center", va="center", transform=ax.transAxes)
        return fig
    r0 = float(t.rate.min())
    sel = np.isclose(t.rate, r0, rtol=1e-6)
    order = np.argsort(t.phi[sel])
    phi = t.phi[sel][order]
    ratio = (t.p_std[sel] / t.p[sel])[order]
    ax.plot(phi, ratio, "o-", color="tab:blue", ms=5, label=rf"data, $\hat\gamma = {r0:.2g}$")
    ax.axvline(P.phi_c, color="k", ls=":", label=rf"model $\phi_c = {P.phi_c:.4g}$")
    try:
        est = phic.fluctuation_peak(t)
        ax.axvspan(
            est.value - est.err,
            est.value + est.err,
            color="tab:orange",
            alpha=0.3,
            label=rf"peak $ {est.value:.4f} \pm {est.err:.4f}$",
        )
    except phic.PhicError:
        pass
    ax.set_yscale("log")
    ax.set_xlabel(r"$\phi$")
    ax.set_ylabel(r"$\sigma_p / p$")
    ax.set_title(_mu_title(t, "Pressure fluctuations"))
    ax.legend(fontsize=8, frameon=False)
    return fig


def plot_pressure_collapse(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Figs. 5-6: p* = p/|dphi|^a against gamma* = rate/|dphi|^b, with the blended master curves."""
    t = table.for_mu(None)
    P = _params(t, params)
    sc = scaled(t, P.phi_c, P.a, P.b)
    fig, (ax,) = _figure()
    iso = t.isochores()
    col = _colours(np.array([f for _m, f, _i in iso]))
    for _mu, phi, idx in iso:
        keep = np.isin(sc.rows, idx)
        if not np.any(keep):
            continue
        mk = "o" if phi > P.phi_c else "^"
        ax.plot(sc.gamma_star[keep], sc.p_star[keep], mk, ms=4, color=col[phi], label=f"{phi:.4g}")
    gs = np.logspace(np.log10(sc.gamma_star.min()) - 0.3, np.log10(sc.gamma_star.max()) + 0.3, 300)
    p_int = P.alpha_int * gs**P.m_star
    ax.plot(gs, model.blend(np.full_like(gs, P.alpha_qs), p_int, P.w_qs), "k-", lw=1.5, label=r"model, $\phi > \phi_c$")
    ax.plot(gs, model.blend(P.alpha_inert * gs**2, p_int, P.w_inert), "k--", lw=1.5, label=r"model, $\phi < \phi_c$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(rf"$\dot\gamma^* = \hat\gamma / |\phi - \phi_c|^{{{P.b:.3g}}}$")
    ax.set_ylabel(rf"$p^* = p / |\phi - \phi_c|^{{{P.a:.3g}}}$")
    ax.set_title(_mu_title(t, "Pressure collapse"))
    _legend(ax)
    return fig


def plot_eta_vs_I(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Fig. 7: eta = tau/p against I, model per isochore (lines) and eta_hard(I) (dashed)."""
    t = table.for_mu(None)
    P = _params(t, params)
    fig, (ax,) = _figure()
    iso = t.isochores()
    col = _colours(np.array([f for _m, f, _i in iso]))
    g = np.logspace(np.log10(t.rate.min()) - 0.3, np.log10(t.rate.max()) + 0.3, 200)
    for _mu, phi, idx in iso:
        ax.plot(t.inertial_number[idx], t.eta[idx], "o", ms=4, color=col[phi], label=f"{phi:.4g}")
        pm = np.asarray(model.pressure(phi, g, params=P))
        Im = np.asarray(model.inertial_number(g, pm))
        ax.plot(Im, model.stress_ratio(Im, g, params=P), "-", lw=0.8, color=col[phi])
    Ih = np.logspace(np.log10(t.inertial_number.min()) - 0.5, np.log10(t.inertial_number.max()) + 0.5, 200)
    ax.plot(Ih, model.eta_hard(Ih, params=P), "k--", lw=1.5, label=r"$\eta_{\rm hard}(I)$")
    ax.set_xscale("log")
    ax.set_xlabel(r"$I$")
    ax.set_ylabel(r"$\eta = \tau / p$")
    ax.set_title(_mu_title(t, "Stress ratio"))
    _legend(ax)
    return fig


def plot_eta_collapse(table: StateTable, params: ModelParams | None = None) -> Figure:
    """Fig. 8: (a) eta_soft = eta_hard(I) - eta against gamma_hat; (b) eta* against I."""
    t = table.for_mu(None)
    P = _params(t, params)
    fig, (ax1, ax2) = _figure(2)
    iso = t.isochores()
    col = _colours(np.array([f for _m, f, _i in iso]))
    I, es = eta_star(t, P)
    soft_obs = np.asarray(model.eta_hard(I, params=P)) - t.eta
    for _mu, phi, idx in iso:
        ax1.plot(t.rate[idx], soft_obs[idx], "o", ms=4, color=col[phi], label=f"{phi:.4g}")
        ax2.plot(I[idx], es[idx], "o", ms=4, color=col[phi], label=f"{phi:.4g}")
    g = np.logspace(np.log10(t.rate.min()) - 0.3, np.log10(t.rate.max()) + 0.3, 200)
    ax1.plot(g, model.eta_soft(g, params=P), "k-", lw=1.5, label=r"$\eta_{\rm soft}$ (Eq. 12)")
    Ih = np.logspace(np.log10(I.min()) - 0.5, np.log10(I.max()) + 0.5, 200)
    ax2.plot(Ih, eta_star_model(Ih, P), "k-", lw=1.5, label=r"$\eta_{\rm hard} - \eta_s$ (Eq. 11)")
    ax1.set_xscale("log")
    ax1.set_xlabel(r"$\hat\gamma$")
    ax1.set_ylabel(r"$\eta_{\rm soft} = \eta_{\rm hard}(I) - \eta$")
    ax1.set_title(_mu_title(t, "(a) softness correction"))
    ax2.set_xscale("log")
    ax2.set_xlabel(r"$I$")
    ax2.set_ylabel(r"$\eta^* = \eta - \eta_s + \eta_{\rm soft}$")
    ax2.set_title(_mu_title(t, r"(b) $\eta^*$ collapse"))
    _legend(ax1)
    _legend(ax2)
    return fig


_ALL = (
    ("fig1_isochores", plot_isochores),
    ("fig2_regime_map", plot_regime_map),
    ("fig3b_fluctuations", plot_fluctuations),
    ("fig5_pressure_collapse", plot_pressure_collapse),
    ("fig7_eta_vs_I", plot_eta_vs_I),
    ("fig8_eta_collapse", plot_eta_collapse),
)


def plot_all(table: StateTable, outdir: str | Path, params: ModelParams | None = None, *, dpi: int = 110) -> list[Path]:
    """Write every figure as PNG into ``outdir`` (created); one set per mu (suffix ``_mu<value>``
    when the table holds several).  Fig. 3b is skipped without a ``p_std`` column."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    mus = table.mus()
    paths: list[Path] = []
    for mu in mus:
        t = table.for_mu(float(mu))
        suffix = "" if mus.size == 1 else f"_mu{float(mu):g}"
        for name, fn in _ALL:
            if fn is plot_fluctuations and not t.has("p_std"):
                continue
            fig = fn(t, params)
            path = out / f"{name}{suffix}.png"
            fig.savefig(path, dpi=dpi)
            paths.append(path)
    return paths
