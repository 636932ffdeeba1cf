"""Sweeps: CSV written point by point, resumable, readable by the analysis."""

from __future__ import annotations

import csv
import math

import pytest

import jamrheo
from jamrheo import sweep
from jamrheo.analysis import table

FAST = {"n": 200, "max_strain": 1.0, "min_strain": 0.5, "rel_err": 0.5}


def _points():
    return sweep.grid([0.50, 0.56], [2e-2], mu=[0.5], n=200, seed=3)


def test_grid_orders_and_validates():
    pts = sweep.grid([0.5, 0.6], [1e-3, 1e-2], mu=[0.0, 0.5], n=300)
    assert len(pts) == 8
    assert pts[0]["rate"] == 1e-2  # cheapest first
    assert all(p["n"] == 300 for p in pts)
    with pytest.raises(jamrheo.InvalidParameterError):
        sweep.run_sweep([{"phi": 0.9}], "unused.csv")


def test_sweep_writes_a_table_the_analysis_reads_and_resumes(tmp_path):
    out = tmp_path / "s.csv"
    kw = {k: v for k, v in FAST.items() if k != "n"}
    rows = sweep.run_sweep(_points(), out, **kw)
    assert len(rows) == 2
    t = table.load_csv(out)
    assert len(t.phi) == 2
    assert (t.p > 0).all() and (t.tau > 0).all()
    # Denser is stiffer at the same rate.
    assert t.p[t.phi.argmax()] > t.p[t.phi.argmin()]
    # A second call finds both points done and runs nothing.
    assert sweep.run_sweep(_points(), out, **kw) == []
    with out.open() as fh:
        assert len(list(csv.DictReader(fh))) == 2


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = sweep._run_one

    def flaky(kw, shear_kw):
        if kw["phi"] == 0.50:
            raise jamrheo.SimulationError("boom")
        return real(kw, shear_kw)

    monkeypatch.setattr(sweep, "_run_one", flaky)
    out = tmp_path / "s.csv"
    kw = {k: v for k, v in FAST.items() if k != "n"}
    rows = sweep.run_sweep(_points(), out, **kw)
    bad = [r for r in rows if r["phi"] == 0.50][0]
    assert math.isnan(bad["p"]) and "SimulationError" in bad["warnings"]
    good = [r for r in rows if r["phi"] == 0.56][0]
    assert good["p"] > 0


def test_worker_processes_give_the_same_numbers(tmp_path):
    kw = {k: v for k, v in FAST.items() if k != "n"}
    serial = sweep.run_sweep(_points(), tmp_path / "a.csv", **kw)
    parallel = sweep.run_sweep(_points(), tmp_path / "b.csv", workers=2, **kw)
    by = lambda rows: {r["phi"]: (r["p"], r["tau"], r["steps"]) for r in rows}  # noqa: E731
    assert by(serial) == by(parallel)


def test_cli_sweep_writes_csv_and_names_bad_parameters(tmp_path, capsys):
    from jamrheo.cli import main

    out = tmp_path / "cli.csv"
    code = main(
        [
            "sweep",
            "--phi",
            "0.5",
            "--rate",
            "2e-2",
            "--n",
            "200",
            "--rel-err",
            "0.5",
            "--strain",
            "1",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert len(table.load_csv(out).phi) == 1
    assert main(["sweep", "--phi", "0.9", "--rate", "1e-2", "--out", str(out)]) == 2
    assert "phi" in capsys.readouterr().err.splitlines()[-1]
    assert main(["sweep", "--phi", "a,b", "--rate", "1e-2", "--out", str(out)]) == 2
