"""The start-up floor of the transient cut (RunControl.discard_strain): what it does, and that
records, keys, checkpoints and catalogs made before it keep their meaning."""

from __future__ import annotations

import hashlib
import json
import sqlite3
import warnings

import numpy as np
import pytest
from scipy.signal import lfilter

from jamrheo import InvalidParameterError, NotSteadyWarning, RunControl, ShearConfig, shear, sweep
from jamrheo._json import json_safe
from jamrheo.catalog import Catalog
from jamrheo.stats import assess


def _tailed(seed: int, n: int = 2000, amp: float = 0.15, decay: float = 150.0) -> np.ndarray:
    """AR(1) noise (tau ~ 5 samples, 12 % per sample) on 1, plus a decaying start-up excess."""
    rng = np.random.default_rng(seed)
    noise = lfilter([1.0], [1.0, -0.8], rng.normal(0.0, 0.12 * np.sqrt(1 - 0.8**2), n))
    t = np.arange(n)
    return 1.0 + noise + amp * np.exp(-t / decay)


def test_a_floor_removes_a_tail_mser_leaves_in() -> None:
    # A tail of 15 % decaying over 150 samples (the inertial flows' ~0.7 strain at 200 samples a
    # strain) under 12 % noise: MSER keeps much of it; the floor at 400 samples leaves 1 % of it.
    plain, floored = [], []
    for seed in range(40):
        x = _tailed(seed)
        plain.append(assess({"p": x}, keys=("p",), ratio=None)["p"].mean - 1.0)
        floored.append(assess({"p": x}, keys=("p",), ratio=None, min_start=400)["p"].mean - 1.0)
    plain, floored = np.array(plain), np.array(floored)
    se = floored.std(ddof=1) / np.sqrt(floored.size)
    assert plain.mean() > 4 * se  # MSER alone leaves a resolved part of the tail (it cuts near 40 samples)
    diff = plain - floored  # paired: the same noise, so the difference is the tail's part alone
    assert diff.mean() > 5 * diff.std(ddof=1) / np.sqrt(diff.size)
    assert abs(floored.mean()) < 3 * se  # what the floor leaves (0.15 x 150 e^-400/150 / 1600 = 0.1 %)


def test_the_floor_takes_at_most_half_the_series_and_refuses_bad_values() -> None:
    x = _tailed(1, n=1000)
    assert assess({"p": x}, keys=("p",), ratio=None, min_start=300).start >= 300
    assert assess({"p": x}, keys=("p",), ratio=None, min_start=10_000).start == 500
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="min_start"):
            assess({"p": x}, keys=("p",), ratio=None, min_start=bad)


def test_discard_strain_is_checked_by_name() -> None:
    for bad in (-0.5, float("nan"), float("inf"), "2", True):
        with pytest.raises(InvalidParameterError) as e:
            RunControl(discard_strain=bad)
        assert e.value.parameter == "discard_strain"
    assert RunControl(discard_strain=0).discard_strain == 0.0


def test_controls_and_keys_written_before_the_field_keep_their_meaning() -> None:
    old = {"rel_err": 0.02, "max_strain": 6.0, "min_strain": 2.0, "chunk_strain": 0.5, "max_wall_s": None}
    assert RunControl.from_dict(old).discard_strain == 0.0  # MSER alone, as it was run
    cfg = ShearConfig(phi=0.55, rate=1e-3, n=300)
    legacy = sweep.Point(cfg, RunControl(**old, discard_strain=0.0))
    ident = {k: v for k, v in cfg.to_dict().items() if k != "threads"}
    text = json.dumps(json_safe({"config": ident, "control": old}), sort_keys=True)
    assert legacy.key == hashlib.sha256(text.encode()).hexdigest()[:32]  # the key the point had
    assert sweep.Point(cfg, RunControl(**old)).key != legacy.key  # the floor is another measurement


def test_a_run_leaves_out_its_discard_strain_and_zero_gives_mser_alone() -> None:
    kw = dict(phi=0.5, rate=1e-2, n=200, seed=2, rel_err=0.5, max_strain=4.0, min_strain=4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)  # 200 spheres, 4 strains: short of 20 samples
        floored = shear(**kw)
        plain = shear(**kw, discard_strain=0.0)
    assert floored.transient_strain >= 2.0
    assert plain.transient_strain < 2.0  # here MSER cuts earlier than the floor
    # the same trajectory (a seed fixes it): only the window differs
    np.testing.assert_array_equal(floored.series["p"], plain.series["p"])
    window = floored.series["strain"] >= floored.transient_strain
    assert floored.p == pytest.approx(floored.series["p"][window].mean(), rel=1e-12)


def test_a_catalog_made_before_the_column_gains_it_and_its_rows_read_as_legacy(tmp_path) -> None:
    path = tmp_path / "old.sqlite"
    pts = sweep.grid(0.5, [2e-2], mu=0.5, n=200, seed=3, rel_err=0.5, max_strain=1.0, min_strain=0.5)
    Catalog(path, create=True).close()
    with Catalog(path) as cat:
        cat.add(pts)
    db = sqlite3.connect(path)
    db.execute("ALTER TABLE points DROP COLUMN discard_strain")  # as a catalog of the older schema
    old_control = {k: v for k, v in pts[0].control.to_dict().items() if k != "discard_strain"}
    db.execute("UPDATE points SET control = ?", (json.dumps(old_control),))
    db.commit()
    db.close()
    with Catalog(path) as cat:
        assert "discard_strain" in cat._column_names()
        _, ctl = cat.config_of(pts[0].key)
        assert ctl.discard_strain == 0.0
        assert cat.add(sweep.grid(0.5, [2e-2], mu=0.5, n=200, seed=4)) == 1  # new rows fit the new schema


def test_a_remeasured_point_supersedes_its_legacy_record_in_tables(tmp_path) -> None:
    from jamrheo.analysis.table import SkippedPointsWarning, drop_superseded

    cols = {
        "phi": np.array([0.55, 0.55, 0.56]),
        "rate": np.array([1e-2, 1e-2, 1e-2]),
        "mu": np.array([0.5, 0.5, 0.5]),
        "seed": np.array([1.0, 1.0, 1.0]),
        "contact": np.array(["hooke"] * 3, dtype=object),
        "discard_strain": np.array([0.0, 2.0, np.nan]),
        "sample_interval": np.array([np.nan, np.nan, np.nan]),  # an empty column: NaN in each row
        "p": np.array([1.04, 1.00, 2.0]),
    }
    with pytest.warns(SkippedPointsWarning, match="1 point"):
        kept = drop_superseded(cols, "test")
    assert kept["p"].tolist() == [1.00, 2.0]  # the legacy twin goes; a point without a twin stays
    cols["seed"] = np.array([1.0, 2.0, 1.0])  # another seed is another measurement: both stay
    assert drop_superseded(cols, "test")["p"].size == 3


def test_stage_g_takes_the_short_legacy_runs_with_the_floor() -> None:
    from jamrheo import reproduce

    base = reproduce.stages()
    a = base["A"][0]
    dense_slow = next(p for p in base["B"] if p.config.phi > reproduce.PAPER_PHI_C[p.config.mu])
    thin_slow = next(p for p in base["B"] if p.config.phi < reproduce.PAPER_PHI_C[p.config.mu] - 0.05)
    long_one = base["A"][1]
    done = {a.key: 2.5, dense_slow.key: 2.0, thin_slow.key: 3.0, long_one.key: 12.0}
    g = reproduce.remeasured(done, base)
    assert [p.config for p in g] == [a.config, thin_slow.config]
    for p in g:
        assert p.control.discard_strain == 2.0 and p.control.min_strain == 5.0
    assert g[0].control.max_strain == a.control.max_strain and g[0].key != a.key


def test_a_series_too_short_for_mser_keeps_every_sample() -> None:
    x = _tailed(3, n=12)
    v = assess({"p": x}, keys=("p",), ratio=None, min_start=10)
    assert v.start == 0 and np.isfinite(v["p"].se)


def test_a_run_stops_at_its_least_strain_not_a_chunk_later() -> None:
    # A dilute flow converges at once to 50 %; chunks of 0.5 strain are each rounded down to whole
    # steps, and four of them fell 2 steps short of the least strain's count: the run used to go on
    # to 2.5 strains.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)
        r = shear(phi=0.3, mu=0.5, rate=1e-2, n=500, rel_err=0.5, min_strain=2.0, max_strain=4.0, discard_strain=0.0)
    assert r.converged
    assert r.strain == pytest.approx(2.0, abs=1e-3)


def test_the_floor_counts_strain_of_either_sign() -> None:
    kw = dict(phi=0.3, mu=0.5, n=300, rel_err=0.5, min_strain=5.0, max_strain=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)
        up, down = shear(rate=1e-2, **kw), shear(rate=-1e-2, **kw)
    assert up.transient_strain >= 2.0 and abs(down.transient_strain) >= 2.0
    assert abs(down.transient_strain) == pytest.approx(up.transient_strain, abs=0.05)
