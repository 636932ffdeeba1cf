"""A table is one scene: catalogs and CSVs that mix contact laws, restitutions or sizes are refused
unless a selection leaves one (fitting Hookean and Hertzian points together would be meaningless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jamrheo.analysis.table import TableError, load, load_csv
from jamrheo.catalog import Catalog
from jamrheo.sweep.points import grid


def _catalog(tmp_path: Path) -> Path:
    pts = [
        *grid([0.58, 0.60], [1e-3], mu=0.5),
        *grid([0.58, 0.60, 0.62], [1e-3], mu=0.5, contact="hertz"),
        *grid([0.60], [1e-3], mu=0.5, e=0.9),
    ]
    db = tmp_path / "mixed.sqlite"
    with Catalog(db, create=True) as cat:
        cat.add(pts)
        for i, pt in enumerate(pts):
            cat.finish(pt.key, {"p": 0.01 * (i + 1), "p_err": 1e-4, "tau": 0.004, "tau_err": 4e-5})
    return db


def test_mixed_catalog_is_refused_naming_the_column(tmp_path: Path) -> None:
    db = _catalog(tmp_path)
    with pytest.raises(TableError) as info:
        load(db)
    assert info.value.column == "contact"
    assert "hertz (3 rows)" in str(info.value) and "hooke (3 rows)" in str(info.value)
    # Hooke alone still mixes e = 0.7 and 0.9.
    with pytest.raises(TableError) as info:
        load(db, where={"contact": "hooke"})
    assert info.value.column == "e"


def test_selection_keeps_one_scene(tmp_path: Path) -> None:
    db = _catalog(tmp_path)
    hertz = load(db, where={"contact": "hertz"})
    np.testing.assert_allclose(np.sort(hertz.phi), [0.58, 0.60, 0.62])
    hooke = load(db, where={"contact": "hooke", "e": 0.7})
    assert len(hooke) == 2
    one = load(db, where={"contact": "hooke", "e": 0.9})
    assert len(one) == 1 and one.phi[0] == pytest.approx(0.60)


def test_bad_selections_name_the_parameter(tmp_path: Path) -> None:
    db = _catalog(tmp_path)
    with pytest.raises(TableError) as info:
        load(db, where={"phi": 0.6})
    assert info.value.column == "phi"
    with pytest.raises(TableError) as info:
        load(db, where={"contact": "hertz", "e": 0.5})
    assert "no rows" in str(info.value)
    with pytest.raises(TableError) as info:
        load(db, where={"e": "high"})
    assert info.value.column == "e"


def test_csv_with_scene_columns_is_checked_too(tmp_path: Path) -> None:
    path = tmp_path / "mixed.csv"
    path.write_text(
        "phi,rate,mu,p,tau,contact,n\n"
        "0.58,1e-3,0.5,0.01,0.004,hooke,2000\n"
        "0.60,1e-3,0.5,0.02,0.008,hooke,1000\n"
        "0.62,1e-3,0.5,0.03,0.012,hooke,2000\n"
    )
    with pytest.raises(TableError) as info:
        load_csv(path)
    assert info.value.column == "n"
    t = load_csv(path, where={"n": 2000})
    np.testing.assert_allclose(t.phi, [0.58, 0.62])


def test_inhomogeneous_points_are_left_out_unless_kept(tmp_path: Path) -> None:
    """A banded or crystallised flow is another state: fits of homogeneous shear leave it out and say so."""
    csv = tmp_path / "t.csv"
    csv.write_text(
        "phi,rate,mu,p,tau,banding_index,clustering_index,q6\n"
        "0.60,1e-3,0.5,0.010,0.004,0.02,0.5,0.03\n"
        "0.62,1e-3,0.5,0.020,0.008,0.25,0.5,0.03\n"  # banded
        "0.64,1e-4,0.5,0.001,0.001,0.02,0.5,0.45\n"  # crystallised
        "0.50,1e-2,0.5,0.002,0.001,0.02,9.0,nan\n"  # clustered (Q6 not judged)
        "0.55,1e-2,0.5,0.003,0.001,nan,nan,nan\n"  # not judged at all: kept
    )
    with pytest.warns(UserWarning, match=r"left out 3 point\(s\).*phi=0.62 .*phi=0.64 .*phi=0.5 "):
        t = load_csv(csv)
    np.testing.assert_allclose(np.sort(t.phi), [0.55, 0.60])
    assert len(load_csv(csv, keep_inhomogeneous=True)) == 5
    one = tmp_path / "bad.csv"
    one.write_text("phi,rate,mu,p,tau,q6\n0.64,1e-4,0.5,0.001,0.001,0.45\n")
    with pytest.warns(UserWarning), pytest.raises(TableError, match="every selected point"):
        load_csv(one)


def test_the_runs_verdict_decides_where_it_is_kept(tmp_path: Path) -> None:
    """A banding index past 0.1 from one plastic burst is not a band if the run said so (its
    warnings hold the verdict); a verdict of inhomogeneous flow is honoured whatever the index."""
    csv = tmp_path / "t.csv"
    csv.write_text(
        "phi,rate,mu,p,tau,banding_index,q6,warnings\n"
        "0.62,1e-4,1.0,0.020,0.008,0.33,0.02,\n"
        "0.64,1e-4,0.0,0.001,0.001,0.05,0.45,flow not homogeneous: crystallisation: Q6 0.45 > 0.2\n"
    )
    with pytest.warns(UserWarning, match=r"left out 1 point\(s\).*phi=0.64 "):
        t = load_csv(csv)
    np.testing.assert_allclose(t.phi, [0.62])
