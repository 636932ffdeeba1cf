"""The reproduction report: the paper's Tables I-II and Figs. 1-8 from the campaign's catalog.

``python -m jamrheo.reproduce --report`` reads ``bench/results/reproduction/runs.sqlite``
(rebuilt from the committed records if missing), fits every friction coefficient of the main
scene (Hooke, e = 0.7, N = 2000), and writes

* ``bench/results/reproduction/report.json``: Tables I-II with both kinds of uncertainty, the
  finite-size and restitution checks, the Hertzian fit, the cost, what is missing;
* ``bench/results/reproduction/report.md``: the same as Markdown tables, for docs/reproduction.md;
* the figures under ``docs/figures/reproduction/`` (with the misfit map of the refitted models,
  ``bench/results/model_fit.json`` and ``model_fit_collapse.json``, against the paper's constants).

It works on whatever part of the campaign has finished: a figure or a table row whose data
are not there yet says so instead of being drawn from too little.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._json import json_safe
from .analysis import model, phic
from .analysis.fitting import FitError, FitResult, fit
from .analysis.table import (
    HOMOGENEITY_LIMITS,
    SCENE,
    StateTable,
    TableError,
    drop_superseded,
    inhomogeneous_rows,
    select_scene,
)
from .catalog import Catalog

__all__ = ["MAIN_SCENE", "PAPER_TABLE_II", "build", "markdown"]

#: The scene of Tables I-II: the paper's Hookean runs.
MAIN_SCENE: dict[str, Any] = {"contact": "hooke", "e": 0.7, "n": 2000}

#: Table II of the paper (mu-independent rows; the mu-dependent ones are in `model`).
PAPER_TABLE_II = {
    "alpha_inert": model.ALPHA_INERT,
    "alpha_int": model.ALPHA_INT,
    "I0": model.I0,
    "alpha_1": model.ALPHA_1,
    "beta_1": model.BETA_1,
    "gamma_0": model.GAMMA_0,
    "alpha_2": model.ALPHA_2,
    "beta_2": model.BETA_2,
}
_COLUMNS = ("phi", "rate", "mu", "p", "tau", "p_err", "tau_err", "z", "p_std", "eta_err")


# ----- data -------------------------------------------------------------------------------------


def _columns(db: Path, *, superseded: bool = False) -> dict[str, np.ndarray]:
    """The done points' columns; without the runs a re-measurement replaced unless ``superseded``
    (the cost counts every run made)."""
    with Catalog(db) as cat:
        cols = cat.columns("done")
    if not superseded:
        cols = drop_superseded(cols, "catalog")
    if "p_std" not in cols and "sigma_p_over_p" in cols:
        cols["p_std"] = cols["sigma_p_over_p"] * cols["p"]
    return cols


def _table(cols: Mapping[str, np.ndarray], where: Mapping[str, Any], *, homogeneous: bool = True) -> StateTable | None:
    """The rows of one scene, or None if there are none; with ``homogeneous``, only the points
    whose flow stayed homogeneous simple shear (what the rheology describes; see `left_out`)."""
    try:
        sel = select_scene(dict(cols), where, "catalog")
    except TableError as exc:
        if "no rows" in str(exc):
            return None
        raise
    if homogeneous:
        good = ~inhomogeneous_rows(sel)
        if not np.any(good):
            return None
        sel = {k: np.asarray(v)[good] for k, v in sel.items()}
    return StateTable(**{k: sel[k] for k in _COLUMNS if k in sel})


def left_out(cols: Mapping[str, np.ndarray]) -> list[dict[str, Any]]:
    """The done points left out of every fit and table because their flow banded, clustered or
    crystallised, with the indices that say so."""
    keys = ("phi", "rate", "mu", "contact", "e", "n", *HOMOGENEITY_LIMITS)
    return [
        {k: (cols[k][i] if k == "contact" else float(cols[k][i])) for k in keys if k in cols}
        for i in np.flatnonzero(inhomogeneous_rows(cols))
    ]


def _mu_table(cols: Mapping[str, np.ndarray], mu: float, where: Mapping[str, Any]) -> StateTable | None:
    """The rows at ``mu``, leaving out rates the campaign has only started: an isochore set cut
    short at some phi would move the separatrix and the fluctuation peak (see `partial_rates`)."""
    every = _table(cols, where, homogeneous=False)  # a rate is complete by its points run
    t = _table(cols, where)
    if every is None or t is None or not np.any(np.isclose(t.mu, mu)):
        return None
    t = t.for_mu(mu)
    keep = ~np.isin(t.rate, partial_rates(every.for_mu(mu)))
    return t.select(keep) if np.any(keep) else None


def partial_rates(t: StateTable, share: float = 0.8) -> list[float]:
    """Rates holding fewer than ``share`` of the largest number of phi values any rate has."""
    rates, counts = np.unique(t.rate, return_counts=True)
    return [float(r) for r, c in zip(rates, counts, strict=True) if c < share * counts.max()]


# ----- tables -----------------------------------------------------------------------------------


def _fit(t: StateTable, contact: model.Contact = "hooke") -> tuple[FitResult | None, str]:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return fit(t, contact=contact), ""
    except FitError as exc:
        return None, str(exc)


def _entry(f: FitResult, key: str) -> dict[str, Any]:
    """A constant with its statistical, model-form and total error."""
    d = f.to_dict()
    return {
        "value": d.get(key),
        "stat": d.get(key + "_err"),
        "model_form": d.get(key + "_model_err"),
        "total": d.get(key + "_total_err"),
        "dominant": d.get(key + "_dominant_error"),
    }


def table_i(cols: Mapping[str, np.ndarray], fits: Mapping[float, FitResult]) -> list[dict[str, Any]]:
    """Table I: phi_c by friction, by the three methods, against the paper."""
    rows = []
    for mu, paper in zip(model.MU_TABLE, model.PHI_C_TABLE, strict=True):
        row: dict[str, Any] = {"mu": float(mu), "paper": float(paper)}
        t = _mu_table(cols, float(mu), MAIN_SCENE)
        f = fits.get(float(mu))
        if t is None:
            row["note"] = "no data yet"
            rows.append(row)
            continue
        row["points"] = len(t)
        row["lowest_rate"] = float(t.rate.min())
        full = _table(cols, MAIN_SCENE, homogeneous=False)  # complete by the points run
        left = partial_rates(full.for_mu(float(mu))) if full is not None else []
        if left:
            row["rates_left_out"] = left
        if f is not None and f.pressure is not None:
            row["joint_fit"] = _entry(f, "phi_c")
        for name, method in (("separatrix", phic.separatrix), ("fluctuation_peak", phic.fluctuation_peak)):
            try:
                est = method(t)
                row[name] = {"value": est.value, "stat": est.err}
            except phic.PhicError as exc:
                row[name] = {"value": None, "note": str(exc)}
        if f is not None and f.systematics is not None:
            row["method_spread"] = f.systematics.phi_c_method_err
        rows.append(row)
    return rows


def table_ii(fits: Mapping[float, FitResult]) -> dict[str, Any]:
    """Table II: the mu-dependent constants per mu, the others per mu and averaged over mu >= 0.1."""
    per_mu: dict[str, dict[str, Any]] = {}
    for mu, paper_eta, paper_aqs in zip(model.MU_TABLE, model.ETA_S_TABLE, model.ALPHA_QS_TABLE, strict=True):
        f = fits.get(float(mu))
        entry: dict[str, Any] = {"paper": {"eta_s": float(paper_eta), "alpha_qs": float(paper_aqs)}}
        if f is None:
            entry["note"] = "no fit (no data yet, or the fit failed)"
        else:
            for key in ("alpha_qs", "alpha_int", "alpha_inert", *STRESS_KEYS):
                if f.value(key) is not None:
                    entry[key] = _entry(f, key)
            entry["chi2_red_pressure"] = f.pressure.chi2_red if f.pressure else None
            entry["chi2_red_stress_ratio"] = f.stress_ratio.chi2_red if f.stress_ratio else None
            entry["undetermined"] = {k: u.reason for k, u in f.undetermined.items()}
            if f.collapse is not None:
                entry["collapse"] = f.collapse.to_dict()  # type: ignore[attr-defined]
        per_mu[f"{float(mu):g}"] = entry
    averaged: dict[str, Any] = {}
    for key, paper in PAPER_TABLE_II.items():
        vals, errs = [], []
        for mu, f in fits.items():
            if mu < 0.1 - 1e-9 or f.value(key) is None:
                continue
            e = _entry(f, key)
            if e["total"] is None or not np.isfinite(e["total"]) or e["total"] <= 0:
                continue
            vals.append(e["value"])
            errs.append(e["total"])
        if vals:
            v, w = np.asarray(vals), 1.0 / np.asarray(errs) ** 2
            mean = float(np.sum(w * v) / np.sum(w))
            averaged[key] = {
                "paper": paper,
                "value": mean,
                "err": float(np.sqrt(1.0 / np.sum(w))),
                "spread_over_mu": float(np.ptp(v)) if len(v) > 1 else None,
                "mus": len(v),
            }
        else:
            averaged[key] = {"paper": paper, "value": None, "note": "no mu >= 0.1 determines it yet"}
    return {"per_mu": per_mu, "mu_independent": averaged}


#: The stress-ratio constants of Eqs. 11-13.
STRESS_KEYS = ("eta_s", "I0", "alpha_1", "beta_1", "gamma_0", "alpha_2", "beta_2")


def checks(cols: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Finite size (N = 1000/4000 against 2000) and restitution (e = 0.5/0.9 against 0.7) at equal points."""
    out: dict[str, Any] = {}
    base = MAIN_SCENE
    ref = _table(cols, base)  # the main scene, once
    for label, vary, values in (("finite_size", "n", (1000, 4000)), ("restitution", "e", (0.5, 0.9))):
        rows = []
        for v in values:
            other = _table(cols, {**base, vary: v})
            if other is None or ref is None:
                continue
            for i in range(len(other)):
                m = (
                    np.isclose(ref.phi, other.phi[i])
                    & np.isclose(ref.rate, other.rate[i])
                    & np.isclose(ref.mu, other.mu[i])
                )
                if not np.any(m):
                    continue
                j = int(np.flatnonzero(m)[0])
                dp = other.p[i] / ref.p[j] - 1.0
                err = np.hypot(_rel(other.p_err, other.p, i), _rel(ref.p_err, ref.p, j))
                rows.append(
                    {
                        vary: v,
                        "mu": float(other.mu[i]),
                        "phi": float(other.phi[i]),
                        "rate": float(other.rate[i]),
                        "dp_rel": float(dp),
                        "dp_rel_err": float(err),
                        "sigma": float(abs(dp) / err) if err > 0 else None,
                    }
                )
        out[label] = sorted(rows, key=lambda r: (r[vary], -r["mu"], -r["rate"], r["phi"]))  # as Table I reads
    return out


def _rel(err: np.ndarray | None, val: np.ndarray, i: int) -> float:
    return float(err[i] / val[i]) if err is not None and np.isfinite(err[i]) else float("nan")


def cost(cols: Mapping[str, np.ndarray]) -> dict[str, Any]:
    cpu = np.nan_to_num(cols["cpu_s"], nan=0.0)
    out: dict[str, Any] = {"points": int(len(cpu)), "core_hours": float(cpu.sum() / 3600.0)}
    for name in ("contact", "e", "n"):
        if name in cols:
            out[f"core_hours_by_{name}"] = {
                f"{v}": float(cpu[cols[name] == v].sum() / 3600.0) for v in np.unique(cols[name])
            }
    return out


# ----- figures ----------------------------------------------------------------------------------


def figures(
    db: Path,
    cols: Mapping[str, np.ndarray],
    fits: Mapping[float, FitResult],
    outdir: Path,
    model_files: Sequence[Path] = (),
) -> dict[str, str]:
    """Draw what the data allow; returns {figure: path or the reason it was not drawn}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .analysis import plots

    outdir.mkdir(parents=True, exist_ok=True)
    done: dict[str, str] = {}

    def save(name: str, fig: Any) -> None:
        path = outdir / f"{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        done[name] = str(path)

    def params(mu: float) -> model.ModelParams | None:
        f = fits.get(mu)
        try:
            return f.model_params() if f is not None else None
        except FitError:
            return None

    for name, mu, draw in (
        ("fig1a_isochores_mu0.5", 0.5, plots.plot_isochores),
        ("fig1b_isochores_mu0.1", 0.1, plots.plot_isochores),
        ("fig2_regime_map_mu0.5", 0.5, plots.plot_regime_map),
        ("fig3b_fluctuations_mu0.5", 0.5, plots.plot_fluctuations),
        ("fig5a_collapse_mu0.5", 0.5, plots.plot_pressure_collapse),
        ("fig5b_collapse_mu0.1", 0.1, plots.plot_pressure_collapse),
        ("fig7a_eta_vs_I_mu0.5", 0.5, plots.plot_eta_vs_I),
        ("fig8_eta_collapse_mu0.5", 0.5, plots.plot_eta_collapse),
    ):
        t = _mu_table(cols, mu, MAIN_SCENE)
        if t is None:
            done[name] = "not drawn: no data at this mu yet"
            continue
        P = params(mu) or model.ModelParams.paper(mu)
        save(name, draw(t, P))
    save("fig3_series_mu0.5", _series_figure(db, cols))
    save("fig3d_z_fluctuations_mu0.5", _z_fluctuation_figure(db, cols))
    present = [f for f in model_files if f.exists()]
    if present:
        save("misfit_map", _misfit_figure(cols, present))
    else:
        done["misfit_map"] = f"not drawn: no refit model file ({', '.join(map(str, model_files)) or 'none given'})"
    save("fig4_restitution", _restitution_figure(cols))
    save("fig7b_eta_rise_all_mu", _eta_rise_figure(cols, fits))
    hertz = _mu_table(cols, 0.5, {**MAIN_SCENE, "contact": "hertz"})
    if hertz is None:
        done["fig6_hertz_collapse"] = "not drawn: no Hertzian data yet"
    else:
        f, why = _fit(hertz, "hertz")
        P = None
        if f is not None:
            try:
                P = f.model_params()
            except FitError:
                P = None
        save("fig6_hertz_collapse", plots.plot_pressure_collapse(hertz, P or model.ModelParams.paper(0.5, "hertz")))
    return done


def _series_figure(db: Path, cols: Mapping[str, np.ndarray]) -> Any:
    """Fig. 3a/c: p(t)/<p> and Z(t) near phi_c at the lowest rate run at mu = 0.5."""
    import matplotlib.pyplot as plt

    fig, (ax_p, ax_z) = plt.subplots(2, 1, figsize=(6.0, 5.0), sharex=True)
    sel = _select_mask(cols, {**MAIN_SCENE}) & np.isclose(cols["mu"], 0.5)
    if not np.any(sel):
        ax_p.text(0.5, 0.5, "no data yet", ha="center", transform=ax_p.transAxes)
        return fig
    r0 = float(np.min(cols["rate"][sel]))
    sel &= np.isclose(cols["rate"], r0)
    phis = np.unique(cols["phi"][sel])
    phi_c = 0.587
    pick = sorted(phis, key=lambda x: abs(x - phi_c))[:3]
    with Catalog(db) as cat:
        for phi in sorted(pick):
            k = int(np.flatnonzero(sel & np.isclose(cols["phi"], phi))[0])
            s = cat.series(str(cols["key"][k]))
            # <p> is the run's steady-state mean (the start from rest left out), as in the paper
            ax_p.plot(s["strain"], s["p"] / cols["p"][k], lw=0.6, label=rf"$\phi = {phi:.3f}$")
            ax_z.plot(s["strain"], s["z"], lw=0.6)
    ax_p.set_yscale("log")  # near phi_c p(t) spans decades (bursts, and the start from rest)
    ax_p.set_ylabel(r"$p(t) / \langle p \rangle$")
    ax_z.set_ylabel(r"$Z(t)$")
    ax_z.set_xlabel("strain")
    ax_p.set_title(rf"$\mu = 0.5$, $\hat\gamma = {r0:.2g}$ (paper: $3.2\times10^{{-5}}$)")
    ax_p.legend(fontsize=8, frameon=False)
    return fig


def _z_fluctuation_figure(db: Path, cols: Mapping[str, np.ndarray]) -> Any:
    """Fig. 3d: sigma_Z / Z against phi at the lowest rate run at mu = 0.5, from the stored series
    (steady part: after each run's transient)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    sel = _select_mask(cols, MAIN_SCENE) & np.isclose(cols["mu"], 0.5)
    if not np.any(sel):
        ax.text(0.5, 0.5, "no data yet", ha="center", transform=ax.transAxes)
        return fig
    r0 = float(np.min(cols["rate"][sel]))
    idx = np.flatnonzero(sel & np.isclose(cols["rate"], r0))
    phis, ratios = [], []
    with Catalog(db) as cat:
        for k in idx:
            s = cat.series(str(cols["key"][k]))
            z = s["z"][s["strain"] >= float(np.nan_to_num(cols["transient_strain"][k]))]
            if z.size > 10 and np.mean(z) > 0:
                phis.append(float(cols["phi"][k]))
                ratios.append(float(np.std(z) / np.mean(z)))
    o = np.argsort(phis)
    ax.plot(np.asarray(phis)[o], np.asarray(ratios)[o], "s-", color="tab:green", ms=4)
    ax.axvline(0.587, color="k", ls=":", label=r"paper $\phi_c$")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\phi$")
    ax.set_ylabel(r"$\sigma_Z / Z$")
    ax.set_title(rf"Coordination fluctuations, $\mu = 0.5$, $\hat\gamma = {r0:.2g}$")
    ax.legend(fontsize=8, frameon=False)
    return fig


def _misfit_figure(cols: Mapping[str, np.ndarray], model_files: Sequence[Path]) -> Any:
    """The misfit map: p(model) / p(data) - 1 over (phi, gamma_hat) for every mu of the main
    scene, a row for each refitted model and the paper's constants in the last. Points a refit
    was not fitted to (newer than its file) are an out-of-sample check."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    from .analysis.refit import GlobalModel

    models = [GlobalModel.from_json(f) for f in model_files]
    rows = [(gm.form.name, gm) for gm in models] + [("paper", None)]
    mus = [float(m) for m in model.MU_TABLE]
    fig, axes = plt.subplots(
        len(rows), len(mus), figsize=(3.0 * len(mus), 3.0 * len(rows)), sharex="col", sharey=True, squeeze=False
    )
    norm = TwoSlopeNorm(vmin=-0.3, vcenter=0.0, vmax=0.3)
    sc = None
    every = _table(cols, MAIN_SCENE)  # point by point: partial rates included
    for j, mu in enumerate(mus):
        t = every.for_mu(mu) if every is not None and np.any(np.isclose(every.mu, mu)) else None
        for i, (label, gm) in enumerate(rows):
            ax = axes[i, j]
            if t is None:
                ax.text(0.5, 0.5, "no data yet", ha="center", transform=ax.transAxes)
                continue
            if gm is not None:
                pred = gm.pressure_at(t.phi, np.full_like(t.phi, mu), t.rate)
            else:
                pred = np.asarray(model.pressure(t.phi, t.rate, params=model.ModelParams.paper(mu)))
            mis = np.clip(pred / t.p - 1.0, -0.3, 0.3)
            sc = ax.scatter(t.phi, t.rate, c=mis, cmap="RdBu_r", norm=norm, s=22, edgecolors="none")
            ax.set_yscale("log")
            ax.set_title(rf"{label}, $\mu = {mu:g}$", fontsize=9)
            if i == len(rows) - 1:
                ax.set_xlabel(r"$\phi$")
    for i in range(len(rows)):
        axes[i, 0].set_ylabel(r"$\hat\gamma$")
    if sc is not None:
        fig.colorbar(sc, ax=axes, shrink=0.8, label=r"$p_{model}/p_{data} - 1$ (clipped at $\pm 30\%$)")
    return fig


def _select_mask(cols: Mapping[str, np.ndarray], where: Mapping[str, Any]) -> np.ndarray:
    m = np.ones(len(cols["phi"]), dtype=bool)
    for k, v in where.items():
        c = cols[k]
        m &= (c == v) if c.dtype == object else np.isclose(c.astype(float), float(v))
    return m


def _restitution_figure(cols: Mapping[str, np.ndarray]) -> Any:
    """Fig. 4: sigma_p/p against phi for e = 0.5, 0.7, 0.9 at the lowest common rate, per mu."""
    import matplotlib.pyplot as plt

    mus = (0.5, 0.1, 0.0)
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.6))
    for ax, mu in zip(axes, mus, strict=True):
        drawn = False
        for e in (0.5, 0.7, 0.9):
            m = _select_mask(cols, {**MAIN_SCENE, "e": e}) & np.isclose(cols["mu"], mu)
            if not np.any(m):
                continue
            r0 = float(np.min(cols["rate"][m]))
            m &= np.isclose(cols["rate"], r0)
            o = np.argsort(cols["phi"][m])
            ax.plot(
                cols["phi"][m][o],
                (cols["p_std"][m] / cols["p"][m])[o],
                "o-",
                ms=4,
                label=rf"$e = {e}$, $\hat\gamma = {r0:.2g}$",
            )
            drawn = True
        ax.axvline(model.interpolate_mu(mu, model.PHI_C_TABLE), color="k", ls=":")
        ax.set_yscale("log")
        ax.set_xlabel(r"$\phi$")
        ax.set_title(rf"$\mu = {mu}$")
        if drawn:
            ax.legend(fontsize=7, frameon=False)
        else:
            ax.text(0.5, 0.5, "no data yet", ha="center", transform=ax.transAxes)
    axes[0].set_ylabel(r"$\sigma_p / p$")
    return fig


def _eta_rise_figure(cols: Mapping[str, np.ndarray], fits: Mapping[float, FitResult]) -> Any:
    """Fig. 7b: eta - eta_s against I at the lowest rate, all mu (the paper: collapse for mu >= 0.1)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    for mu in model.MU_TABLE:
        t = _mu_table(cols, float(mu), MAIN_SCENE)
        f = fits.get(float(mu))
        if t is None or f is None or f.value("eta_s") is None:
            continue
        r0 = float(t.rate.min())
        m = np.isclose(t.rate, r0)
        eta_s = float(f.value("eta_s"))  # type: ignore[arg-type]
        ax.plot(t.inertial_number[m], t.eta[m] - eta_s, "o", ms=4, label=rf"$\mu = {mu:g}$")
    I = np.logspace(-4, 0, 100)
    ax.plot(I, model.ALPHA_1 / ((model.I0 / I) ** model.BETA_1 + 1.0), "k-", lw=1, label="Eq. 11, Table II")
    ax.set_xscale("log")
    ax.set_xlabel(r"$I$")
    ax.set_ylabel(r"$\eta - \eta_s$")
    ax.set_title("Rise of the stress ratio at the lowest rate run")
    ax.legend(fontsize=7, frameon=False)
    return fig


# ----- the report -------------------------------------------------------------------------------


def build(root: Path, figdir: Path | None = None, model_files: Sequence[Path] = ()) -> dict[str, Any]:
    """Fit, tabulate and draw; write report.json and report.md under ``root``. ``model_files``,
    refitted models (`jamrheo fit --out`), add the misfit map."""
    db = root / "runs.sqlite"
    cols = _columns(db)
    fits: dict[float, FitResult] = {}
    failed: dict[str, str] = {}
    for mu in model.MU_TABLE:
        t = _mu_table(cols, float(mu), MAIN_SCENE)
        if t is None:
            continue
        f, why = _fit(t)
        if f is None:
            failed[f"{float(mu):g}"] = why
        else:
            fits[float(mu)] = f
    held = _hold_eta_soft(cols, fits)
    rep: dict[str, Any] = {
        "scene": MAIN_SCENE,
        "eta_soft_held": held,
        "scenes_present": {
            k: {str(v): int(np.sum(cols[k] == v)) for v in np.unique(cols[k])} for k in SCENE if k in cols
        },
        "table_i": table_i(cols, fits),
        "table_ii": table_ii(fits),
        "fit_failures": failed,
        "left_out_inhomogeneous": left_out(cols),
        "checks": checks(cols),
        "cost": cost(_columns(db, superseded=True)),
    }
    if figdir is not None:
        rep["figures"] = figures(db, cols, fits, figdir, model_files)
    (root / "report.json").write_text(json.dumps(json_safe(rep), indent=1) + "\n")
    (root / "report.md").write_text(markdown(rep))
    return rep


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


ETA_SOFT = ("gamma_0", "alpha_2", "beta_2")


def _hold_eta_soft(cols: Mapping[str, np.ndarray], fits: dict[float, FitResult]) -> dict[str, Any]:
    """Where the data cannot determine the stress ratio (mu = 0: its softening sets in beyond the
    rates run), refit it with eta_soft held at the mean over mu >= 0.1, as the paper fits eta_soft
    for mu >= 0.1 only and takes one set for all. Returns which mu were refitted, with what."""
    avg = table_ii(fits)["mu_independent"]
    hold = {k: avg[k]["value"] for k in ETA_SOFT if avg[k].get("value") is not None}
    out: dict[str, Any] = {}
    if len(hold) < len(ETA_SOFT):
        return out
    for mu, f in list(fits.items()):
        if f.stress_ratio is not None or "stress_ratio" not in f.undetermined:
            continue
        t = _mu_table(cols, mu, MAIN_SCENE)
        if t is None:
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                g = fit(t, fixed=hold, systematics=False, collapse=False)
        except FitError as exc:
            out[f"{mu:g}"] = {"held": hold, "note": str(exc)}
            continue
        if g.stress_ratio is None:
            out[f"{mu:g}"] = {"held": hold, "note": "still undetermined"}
            continue
        # Keep the pressure part (with its systematics) of the first fit; take the stress ratio held.
        fits[mu] = FitResult(
            mu=f.mu,
            pressure=f.pressure,
            stress_ratio=g.stress_ratio,
            undetermined={},
            collapse=f.collapse,
            collapse_note=f.collapse_note,
            systematics=f.systematics,
        )
        out[f"{mu:g}"] = {"held": hold, "chi2_red_stress_ratio": g.stress_ratio.chi2_red}
    return out


def _pm(e: Mapping[str, Any] | None, digits: int = 4) -> str:
    if not e or e.get("value") is None:
        return "-"
    v = e["value"]
    s = f"{v:.{digits}g}"
    if e.get("stat") is not None:
        s += f" ± {e['stat']:.2g}"
    if e.get("model_form") is not None:
        s += f" (form {e['model_form']:.2g})"
    return s


def markdown(rep: Mapping[str, Any]) -> str:
    lines = [
        "<!-- written by `python -m jamrheo.reproduce --report`; do not edit -->",
        f"Scene: {rep['scene']}; {rep['cost']['points']} points done, {rep['cost']['core_hours']:.2f} core-hours.",
        "",
        "**Table I** (phi_c): ± statistical, (form ...) model-form spread.",
        "",
        "| mu | paper | joint fit | separatrix | fluctuation peak | method spread | points | lowest rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rep["table_i"]:
        if "points" not in r:
            lines.append(f"| {r['mu']:g} | {r['paper']} | {r.get('note', '')} | | | | | |")
            continue
        spread = r.get("method_spread")
        lines.append(
            f"| {r['mu']:g} | {r['paper']} | {_pm(r.get('joint_fit'))} | {_pm(r.get('separatrix'))} | "
            f"{_pm(r.get('fluctuation_peak'))} | {_num(spread, '.2g')} | {r['points']} | "
            f"{r['lowest_rate']:.2g} |"
        )
    t2 = rep["table_ii"]
    left = {f"{r['mu']:g}": r["rates_left_out"] for r in rep["table_i"] if r.get("rates_left_out")}
    if left:
        lines += [
            "",
            "Rates the campaign has only started are left out until their isochores are complete: "
            + "; ".join(f"mu = {k}: {', '.join(f'{x:g}' for x in v)}" for k, v in left.items())
            + ".",
        ]
    lines += [
        "",
        "**Table II**, mu-dependent constants:",
        "",
        "| mu | eta_s (paper) | eta_s | alpha_QS (paper) | alpha_QS | chi2_red p / eta |",
        "|---|---|---|---|---|---|",
    ]
    for mu, e in t2["per_mu"].items():
        c2p, c2s = e.get("chi2_red_pressure"), e.get("chi2_red_stress_ratio")
        lines.append(
            f"| {mu} | {e['paper']['eta_s']} | {_pm(e.get('eta_s'), 3)} | {e['paper']['alpha_qs']} | "
            f"{_pm(e.get('alpha_qs'), 3)} | {_num(c2p, '.3g')} / {_num(c2s, '.3g')} |"
        )
    lines += [
        "",
        "**Table II**, mu-independent constants (weighted mean over mu >= 0.1, total errors):",
        "",
        "| constant | paper | jamrheo | spread over mu |",
        "|---|---|---|---|",
    ]
    for k, e in t2["mu_independent"].items():
        if e.get("value") is None:
            lines.append(f"| {k} | {e['paper']} | {e.get('note', '-')} | |")
        else:
            sp = e.get("spread_over_mu")
            lines.append(f"| {k} | {e['paper']} | {e['value']:.3g} ± {e['err']:.2g} | {_num(sp, '.2g')} |")
    for label, rows in rep["checks"].items():
        if rows:
            lines += [
                "",
                f"**{label.replace('_', ' ')}**: p against the main scene at the same point",
                "",
                "| varied | mu | phi | rate | dp/p | sigma |",
                "|---|---|---|---|---|---|",
            ]
            for r in rows:
                var = "n" if "n" in r else "e"
                lines.append(
                    f"| {var} = {r[var]} | {r['mu']:g} | {r['phi']:.3f} | {r['rate']:.2g} | "
                    f"{r['dp_rel']:+.3f} ± {r['dp_rel_err']:.3f} | "
                    f"{_num(r['sigma'], '.1f')} |"
                )
    for mu, h in rep.get("eta_soft_held", {}).items():
        held = ", ".join(f"{k} = {v:.3g}" for k, v in h["held"].items())
        lines += ["", f"At mu = {mu} the stress ratio is fitted with eta_soft held at the mu >= 0.1 mean ({held})."]
    gone = rep.get("left_out_inhomogeneous") or []
    if gone:
        lines += [
            "",
            f"Left out of every fit and table: {len(gone)} point(s) whose flow was not homogeneous "
            f"(limits {dict(HOMOGENEITY_LIMITS)}): "
            + "; ".join(
                f"{g.get('contact', '')} mu = {g['mu']:g}, phi = {g['phi']:.3f}, rate = {g['rate']:.2g} "
                f"(banding {g.get('banding_index', float('nan')):.2f}, Q6 {g.get('q6', float('nan')):.2f})"
                for g in gone
            )
            + ".",
        ]
    if rep.get("fit_failures"):
        lines += ["", "Fits that failed: " + "; ".join(f"mu = {k}: {v}" for k, v in rep["fit_failures"].items())]
    return "\n".join(lines) + "\n"
