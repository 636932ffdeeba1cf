"""Figures are written, have the paper's axes, and draw the model over the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jamrheo.analysis import plots
from jamrheo.analysis.model import ModelParams
from jamrheo.testing import synthetic_table

SMALL = dict(phis=0.587 + np.array([-0.03, -0.008, 0.008, 0.03]), rates=np.logspace(-6, 0, 5))


def test_plot_all_writes_every_figure(tmp_path: Path) -> None:
    t = synthetic_table(seed=1, **SMALL)
    paths = plots.plot_all(t, tmp_path / "out", dpi=40)
    names = sorted(p.name for p in paths)
    assert names == sorted(
        [
            "fig1_isochores.png",
            "fig2_regime_map.png",
            "fig3b_fluctuations.png",
            "fig5_pressure_collapse.png",
            "fig7_eta_vs_I.png",
            "fig8_eta_collapse.png",
        ]
    )
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 2000


def test_plot_all_per_mu_and_without_fluctuations(tmp_path: Path) -> None:
    a = synthetic_table(ModelParams.paper(0.5), mu=0.5, seed=1, with_fluctuations=False, **SMALL)
    b = synthetic_table(ModelParams.paper(0.1), mu=0.1, seed=2, with_fluctuations=False, **SMALL)
    both = type(a)(**{c: np.concatenate([getattr(a, c), getattr(b, c)]) for c in a.columns})
    names = {p.name for p in plots.plot_all(both, tmp_path, dpi=30)}
    assert len(names) == 10 and "fig1_isochores_mu0.1.png" in names and "fig5_pressure_collapse_mu0.5.png" in names
    assert not any("fig3b" in n for n in names)


def test_isochore_figure_has_log_axes_data_and_model_lines() -> None:
    t = synthetic_table(seed=1, **SMALL)
    fig = plots.plot_isochores(t)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    # One model line per isochore plus the p_Int asymptote; one marker set per isochore.
    model_lines = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata()) == 200]
    assert len(model_lines) == 4
    assert ax.get_legend() is not None and len(ax.get_legend().get_texts()) == 5
    # The model lines pass through the data to within the noise.
    xd, yd = model_lines[0].get_xdata(), model_lines[0].get_ydata()
    sel = np.isclose(t.phi, t.phi.min())
    np.testing.assert_allclose(np.interp(np.log(t.rate[sel]), np.log(xd), np.log(yd)), np.log(t.p[sel]), atol=0.25)


def test_collapse_and_eta_figures_use_paper_axes() -> None:
    t = synthetic_table(seed=1, **SMALL)
    ax = plots.plot_pressure_collapse(t).axes[0]
    assert ax.get_xscale() == ax.get_yscale() == "log"
    assert "0.667" in ax.get_ylabel() and "1.33" in ax.get_xlabel()
    ax7 = plots.plot_eta_vs_I(t).axes[0]
    assert ax7.get_xscale() == "log" and ax7.get_yscale() == "linear"
    f8 = plots.plot_eta_collapse(t)
    assert len(f8.axes) == 2 and all(a.get_xscale() == "log" for a in f8.axes)
    f2 = plots.plot_regime_map(t).axes[0]
    labels = {tx.get_text() for tx in f2.get_legend().get_texts()}
    assert {"quasi-static", "intermediate", "inertial", "model boundary"} <= labels
