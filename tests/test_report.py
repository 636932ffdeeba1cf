"""The reproduction report on a synthetic catalog whose answer is known: model points (paper
constants, 2 % noise) for two frictions, a Hertzian set, and an N = 1000 copy 1 % above."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from jamrheo import report
from jamrheo.analysis import model
from jamrheo.catalog import Catalog
from jamrheo.sweep.points import grid
from jamrheo.testing import synthetic_table

pytest.importorskip("matplotlib")

RATES = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5]


def _fill(cat: Catalog, t, *, seed: int, scale: float = 1.0, **scene: object) -> None:
    rng = np.random.default_rng(seed)
    for i in range(len(t)):
        (pt,) = grid([float(t.phi[i])], [float(t.rate[i])], mu=float(t.mu[i]), **scene)
        cat.add([pt])
        p = float(t.p[i]) * scale
        strain = np.linspace(0.0, 4.0, 64)
        cat.finish(
            pt.key,
            {
                "p": p,
                "p_err": float(t.p_err[i]) * scale,
                "tau": float(t.tau[i]) * scale,
                "tau_err": float(t.tau_err[i]) * scale,
                "eta": float(t.tau[i] / t.p[i]),
                "eta_err": 0.01 * float(t.tau[i] / t.p[i]),
                "sigma_p_over_p": float(t.p_std[i] / t.p[i]),
                "z": 4.0,
                "cpu_s": 36.0,
                "series": {
                    "strain": strain.tolist(),
                    "p": (p * (1 + 0.1 * rng.standard_normal(64))).tolist(),
                    "tau": (0.4 * p * np.ones(64)).tolist(),
                    "z": (4 + 0.1 * rng.standard_normal(64)).tolist(),
                },
            },
        )


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("repro")
    offsets = np.array([-0.1, -0.05, -0.02, -0.01, -0.005, 0.005, 0.01, 0.02, 0.04])
    with Catalog(root / "runs.sqlite", create=True) as cat:
        for k, mu in enumerate((0.5, 0.1)):
            P = model.ModelParams.paper(mu)
            t = synthetic_table(P, mu=mu, phis=P.phi_c + offsets, rates=RATES, noise=0.02, seed=k)
            _fill(cat, t, seed=k, n=2000)
        small = synthetic_table(mu=0.5, phis=[0.577, 0.597], rates=[1e-3], noise=0.02, seed=7)
        ref = synthetic_table(mu=0.5, phis=[0.577, 0.597], rates=[1e-3], noise=0.0, with_errors=False)
        big = small.replace(p=ref.p, tau=ref.tau)  # exact values, 1 % up: the finite-size shift to find
        _fill(cat, big, seed=9, scale=1.01, n=1000)
        H = model.ModelParams.paper(0.5, "hertz")
        th = synthetic_table(H, mu=0.5, contact="hertz", phis=H.phi_c + offsets, rates=RATES, noise=0.02, seed=5)
        _fill(cat, th, seed=5, n=2000, contact="hertz")
        # A crystallised, banded point far above phi_c, its p 40x below the flowing branch: left out.
        (xtal,) = grid([0.65], [1e-5], mu=0.5, n=2000)
        cat.add([xtal])
        cat.finish(
            xtal.key,
            {
                "p": 1e-4,
                "p_err": 1e-5,
                "tau": 1e-5,
                "tau_err": 1e-6,
                "q6": 0.45,
                "banding_index": 0.25,
                "warnings": ["flow not homogeneous: crystallisation: Q6 0.45 > 0.2"],
            },
        )
    # The refitted model is fitted to the same synthetic table, so the misfit map is drawn too.
    from jamrheo.analysis.refit import fit_global
    from jamrheo.analysis.table import load

    with pytest.warns(UserWarning, match="left out 1 point"):
        table = load(root / "runs.sqlite", where={"contact": "hooke", "n": 2000})
    fit_global(table).to_json(root / "model.json")
    rep = report.build(root, root / "figs", [root / "model.json"])
    return root, rep


def test_table_i_recovers_phi_c(built: tuple[Path, dict]) -> None:
    _root, rep = built
    rows = {r["mu"]: r for r in rep["table_i"]}
    for mu in (0.5, 0.1):
        jf = rows[mu]["joint_fit"]
        assert jf["value"] == pytest.approx(model.interpolate_mu(mu, model.PHI_C_TABLE), abs=0.003)
        assert jf["stat"] > 0 and rows[mu]["points"] == 45
    assert rows[0.3] == {"mu": 0.3, "paper": 0.596, "note": "no data yet"}


def test_table_ii_and_checks(built: tuple[Path, dict]) -> None:
    _root, rep = built
    per_mu = rep["table_ii"]["per_mu"]
    assert per_mu["0.5"]["alpha_qs"]["value"] == pytest.approx(0.20, rel=0.15)
    assert per_mu["0.5"]["eta_s"]["value"] == pytest.approx(0.382, abs=0.02)
    assert "note" in per_mu["1"]
    avg = rep["table_ii"]["mu_independent"]["alpha_inert"]
    assert avg["mus"] == 2 and avg["value"] == pytest.approx(model.ALPHA_INERT, rel=0.2)
    fs = rep["checks"]["finite_size"]
    assert len(fs) == 2 and all(r["n"] == 1000 for r in fs)
    # The N = 1000 copy is the exact model 1 % up; the N = 2000 point carries 2 % noise.
    assert all(abs(r["dp_rel"] - 0.01) < 4 * 0.02 for r in fs)
    assert rep["cost"]["core_hours"] == pytest.approx((45 * 2 + 2 + 45) * 36.0 / 3600.0)


def test_outputs_written(built: tuple[Path, dict]) -> None:
    root, rep = built
    on_disk = json.loads((root / "report.json").read_text())
    assert on_disk["table_i"][3]["joint_fit"]["value"] == pytest.approx(rep["table_i"][3]["joint_fit"]["value"])
    md = (root / "report.md").read_text()
    assert "| 0.5 | 0.587 |" in md and "finite size" in md
    figs = rep["figures"]
    for name in (
        "fig1a_isochores_mu0.5",
        "fig1b_isochores_mu0.1",
        "fig6_hertz_collapse",
        "fig3_series_mu0.5",
        "fig3d_z_fluctuations_mu0.5",
        "misfit_map",
    ):
        assert Path(figs[name]).stat().st_size > 10_000
    assert len(list((root / "figs").glob("*.png"))) == len(figs)


def test_inhomogeneous_point_is_left_out_and_named(built: tuple[Path, dict]) -> None:
    root, rep = built
    (gone,) = rep["left_out_inhomogeneous"]
    assert (gone["phi"], gone["rate"], gone["mu"], gone["q6"]) == (0.65, 1e-5, 0.5, 0.45)
    assert "Left out of every fit and table: 1 point(s)" in (root / "report.md").read_text()
    # Its p, 40x below the flowing branch, would have pulled the fit; phi_c is still found.
    row = next(r for r in rep["table_i"] if r["mu"] == 0.5)
    assert row["joint_fit"]["value"] == pytest.approx(model.ModelParams.paper(0.5).phi_c, abs=0.003)


def test_rates_only_started_are_left_out() -> None:
    t = synthetic_table(mu=0.5, phis=[0.55, 0.57, 0.58, 0.59, 0.60], rates=[1e-3, 1e-4], noise=0.0, with_errors=False)
    started = t.select(~((t.rate == 1e-4) & (t.phi > 0.575)))  # 1e-4 has reached phi 0.57 only
    assert report.partial_rates(started) == [1e-4]
    assert report.partial_rates(t) == []
