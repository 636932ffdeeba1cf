"""Loading, saving and validating state-point tables."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from jamrheo.analysis.table import StateTable, TableError, from_records, load_csv, save_csv
from jamrheo.testing import synthetic_table


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_csv_round_trip_keeps_all_columns(tmp_path: Path) -> None:
    t = synthetic_table(phis=[0.58, 0.6], rates=[1e-5, 1e-3], seed=3)
    back = load_csv(save_csv(t, tmp_path / "t.csv"))
    assert back.columns == t.columns == ("phi", "rate", "mu", "p", "tau", "p_err", "tau_err", "p_std")
    for c in t.columns:
        np.testing.assert_array_equal(getattr(back, c), getattr(t, c))
    assert back.z is None


def test_csv_columns_in_any_order_extra_ignored_and_missing_values(tmp_path: Path) -> None:
    path = _write(tmp_path / "a.csv", "tau,note,p,mu,rate,phi,z\n0.1,x,0.3,0.5,1e-4,0.6,\n0.2,y,0.5,0.5,1e-3,0.6,5.1\n")
    t = load_csv(path)
    np.testing.assert_array_equal(t.p, [0.3, 0.5])
    np.testing.assert_array_equal(t.eta, [0.1 / 0.3, 0.2 / 0.5])
    assert np.isnan(t.z[0]) and t.z[1] == 5.1
    assert not t.has("z")
    assert t.p_err is None and t.eta_err is None


@pytest.mark.parametrize(
    ("text", "column"),
    [
        ("phi,rate,mu,p\n0.6,1e-3,0.5,0.1\n", "tau"),
        ("phi,rate,mu,tau\n0.6,1e-3,0.5,0.1\n", "p"),
        ("phi,rate,mu,p,tau\n0.6,1e-3,0.5,abc,0.1\n", "p"),
        ("phi,rate,mu,p,tau\n0.6,,0.5,0.1,0.1\n", "rate"),
        ("phi,rate,mu,p,tau\n1.6,1e-3,0.5,0.1,0.1\n", "phi"),
        ("phi,rate,mu,p,tau\n0.6,1e-3,-0.5,0.1,0.1\n", "mu"),
        ("phi,rate,mu,p,tau\n0.6,1e-3,0.5,-0.1,0.1\n", "p"),
        ("phi,rate,mu,p,tau,p_err\n0.6,1e-3,0.5,0.1,0.1,-1\n", "p_err"),
    ],
)
def test_bad_csv_names_the_column(tmp_path: Path, text: str, column: str) -> None:
    with pytest.raises(TableError) as info:
        load_csv(_write(tmp_path / "bad.csv", text))
    assert info.value.column == column
    assert str(info.value).startswith(column)


def test_empty_and_header_only_files(tmp_path: Path) -> None:
    with pytest.raises(TableError, match="empty"):
        load_csv(_write(tmp_path / "e.csv", ""))
    with pytest.raises(TableError, match="no data rows"):
        load_csv(_write(tmp_path / "h.csv", "phi,rate,mu,p,tau\n"))
    with pytest.raises(TableError, match="cannot read"):
        load_csv(tmp_path / "missing.csv")


def test_from_records_dicts_and_objects() -> None:
    recs = [
        {"phi": 0.6, "rate": 1e-3, "mu": 0.5, "p": 0.01, "tau": 0.004, "p_err": 1e-4},
        {"phi": 0.6, "rate": 1e-2, "mu": 0.5, "p": 0.02, "tau": 0.008},
    ]
    t = from_records(recs)
    assert len(t) == 2 and t.p_err is not None and np.isnan(t.p_err[1])
    objs = [SimpleNamespace(**r) for r in recs]
    t2 = from_records(objs)
    np.testing.assert_array_equal(t2.tau, t.tau)
    np.testing.assert_allclose(t2.inertial_number, [1e-3 / np.sqrt(0.01), 1e-2 / np.sqrt(0.02)])
    with pytest.raises(TableError) as info:
        from_records([SimpleNamespace(phi=0.6, rate=1e-3, mu=0.5, p=0.01)])
    assert info.value.column == "tau"


def test_length_mismatch_and_grouping() -> None:
    with pytest.raises(TableError) as info:
        StateTable(phi=[0.6, 0.6], rate=[1e-3], mu=[0.5, 0.5], p=[1, 2], tau=[1, 2])
    assert info.value.column == "rate"
    t = StateTable(
        phi=[0.6, 0.58, 0.6, 0.6],
        rate=[1e-2, 1e-3, 1e-4, 1e-3],
        mu=[0.5, 0.5, 0.5, 0.1],
        p=[1, 2, 3, 4],
        tau=[1, 1, 1, 1],
    )
    groups = [(mu, phi, idx.tolist()) for mu, phi, idx in t.isochores()]
    assert groups == [(0.1, 0.6, [3]), (0.5, 0.58, [1]), (0.5, 0.6, [2, 0])]
    with pytest.raises(TableError) as info:
        t.for_mu(None)
    assert info.value.column == "mu"
    assert len(t.for_mu(0.5)) == 3
    with pytest.raises(TableError):
        t.for_mu(0.3)


def test_eta_err_column_from_csv_and_catalog(tmp_path: Path) -> None:
    """The measured eta_err (correlated p, tau) is a column; the uncorrelated combination stays available."""
    t = synthetic_table(phis=[0.58, 0.6], rates=[1e-5, 1e-3], seed=3)
    assert t.eta_err is None  # no column: not silently replaced by the combination
    comb = t.eta_err_uncorrelated
    assert comb is not None
    np.testing.assert_allclose(comb, t.eta * np.hypot(t.p_err / t.p, t.tau_err / t.tau))
    t2 = t.replace(eta_err=comb / 4)
    assert "eta_err" in t2.columns and t2.has("eta_err")
    back = load_csv(save_csv(t2, tmp_path / "e.csv"))
    np.testing.assert_array_equal(back.eta_err, t2.eta_err)
    assert back.select([0]).eta_err.size == 1
    with pytest.raises(TableError) as info:
        t.replace(eta_err=-comb)
    assert info.value.column == "eta_err"
    # a sweep catalog carries eta_err
    from jamrheo.analysis.table import load
    from jamrheo.catalog import Catalog
    from jamrheo.sweep.points import grid

    pts = list(grid([0.58, 0.6], [1e-3], mu=0.5))
    db = tmp_path / "c.sqlite"
    with Catalog(db, create=True) as cat:
        cat.add(pts)
        for i, pt in enumerate(pts):
            cat.finish(
                pt.key, {"p": 0.01 + i, "p_err": 1e-3, "tau": 0.004, "tau_err": 4e-4, "eta": 0.4, "eta_err": 1e-3}
            )
    ct = load(db)
    np.testing.assert_array_equal(ct.eta_err, [1e-3, 1e-3])
