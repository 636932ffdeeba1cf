"""Speed against accuracy: bias against a reference from seed means, Pareto fronts, the quick study."""

from __future__ import annotations

import json
import math

import pytest

from jamrheo import tradeoff as t
from jamrheo.cli import main

STATE = {"phi": 0.5, "rate": 1e-2, "mu": 0.5}
BASE = {"n": 250, "dt_over_tc": 0.02, "skin": 0.1}


def _row(dt, seed, p, tau, z=4.0, cpu=1.0):
    return {
        "phi": 0.5,
        "rate": 1e-2,
        "mu": 0.5,
        "n": 250,
        "skin": 0.1,
        "dt_over_tc": dt,
        "seed": seed,
        "rel_err": 0.5,
        "max_strain": 3.0,
        "min_strain": 3.0,
        "p": p,
        "tau": tau,
        "eta": tau / p,
        "z": z,
        "cpu_s": cpu,
    }


def test_bias_is_the_difference_of_seed_means_with_the_seed_scatter_as_its_error():
    rows = [
        _row(0.02, 1, 1.00, 0.5),
        _row(0.02, 2, 1.02, 0.5),
        _row(0.1, 1, 1.10, 0.5, cpu=0.2),
        _row(0.1, 2, 1.12, 0.5, cpu=0.2),
        _row(0.05, 1, 9.0, 9.0),
    ]  # 0.05 is not a knob value here
    out = t.analyse(rows, {"s": STATE}, {"dt_over_tc": (0.1, 0.02)}, reference={"dt_over_tc": 0.02}, base=BASE)
    assert [(r.value, r.seeds) for r in out] == [(0.1, 2), (0.02, 2)]
    coarse, ref = out
    assert coarse.bias["p"] == pytest.approx(1.11 / 1.01 - 1)
    se = 0.01  # std (ddof 1) of two values 0.02 apart, over sqrt(2)
    assert coarse.bias_err["p"] == pytest.approx(math.hypot(se / 1.01, 1.11 * se / 1.01**2))
    assert coarse.resolved["p"] and not coarse.resolved["tau"] and coarse.bias["tau"] == 0.0
    assert ref.bias == {o: 0.0 for o in t.OBSERVABLES} and coarse.cpu_s == 0.2
    assert "(ref)" in t.table_text(out)


def test_a_study_whose_reference_has_not_run_is_read_against_the_nearest_value_and_says_so():
    rows = [
        _row(0.1, 1, 1.10, 0.5),
        _row(0.1, 2, 1.12, 0.5),
        _row(0.02, 1, 1.00, 0.5),
        _row(0.02, 2, 1.02, 0.5),
        _row(0.01, 1, 1.01, 0.5),  # one seed: not a reference
    ]
    knobs = {"dt_over_tc": (0.1, 0.02, 0.01, 0.005)}
    out = t.analyse(rows, {"s": STATE}, knobs, reference={"dt_over_tc": 0.005}, base=BASE)
    assert {r.reference for r in out} == {0.02} and all(r.provisional for r in out)
    coarse = next(r for r in out if r.value == 0.1)
    assert coarse.bias["p"] == pytest.approx(1.11 / 1.01 - 1)
    text = t.table_text(out)
    assert "(ref) (provisional ref)" in text and "has no runs yet" in text
    # once the reference has runs, it is used, and nothing is provisional
    rows += [_row(0.005, 1, 1.00, 0.5), _row(0.005, 2, 1.00, 0.5)]
    out = t.analyse(rows, {"s": STATE}, knobs, reference={"dt_over_tc": 0.005}, base=BASE)
    assert {r.reference for r in out} == {0.005} and not any(r.provisional for r in out)
    assert "provisional" not in t.table_text(out)


def test_the_stopping_knob_compares_runs_of_todays_rule_only():
    def stopped(target, seed, p, strain, rule):
        least, discard = rule
        r = _row(0.02, seed, p, 0.5 * p)
        r.update(rel_err=target, max_strain=40.0, min_strain=least, discard_strain=discard, strain=strain)
        return r

    now, old = (5.0, 2.0), (2.0, 0.0)
    rows = [stopped(0.01, s, 1.0, 30.0, now) for s in (1, 2)] + [stopped(0.1, s, 1.0, 5.0, now) for s in (1, 2)]
    rows += [stopped(0.1, s, 1.04, 2.5, old) for s in (1, 2)]  # another rule: not pooled with today's
    out = t.analyse(rows, {"s": STATE}, {"rel_err": (0.1, 0.01)}, reference={"rel_err": 0.01}, base=BASE)
    loose = next(r for r in out if r.value == 0.1)
    assert loose.seeds == 2 and loose.bias["p"] == pytest.approx(0.0) and loose.strain == 5.0
    header, first = t.table_text(out).splitlines()[:2]
    at = header.index("strain")  # fixed-width columns: the cell under the header
    assert first[at : at + len("strain")].strip() == "5"


def test_pareto_front_keeps_only_points_nothing_beats():
    costs = [1.0, 2.0, 3.0, 4.0, 0.5, math.nan]
    errors = [0.10, 0.05, 0.07, 0.01, 0.20, 0.0]
    assert t.pareto(costs, errors) == [4, 0, 1, 3]


def test_plan_runs_each_measurement_once_and_fixes_the_strain():
    pts = t.plan({"s": STATE}, {"dt_over_tc": (0.1, 0.02), "n": (250, 500)}, seeds=2, base=BASE, strain=3.0)
    # (dt 0.02, n 250) is the base of both knobs: its 2 runs serve both, so 8 - 2 = 6 distinct runs
    assert len(pts) == 6 and len({p.key for p in pts}) == 6
    assert all(p.control.max_strain == p.control.min_strain == 3.0 for p in pts)


def test_quick_study_end_to_end(tmp_path, capsys):
    cat = tmp_path / "t.sqlite"
    recs = tmp_path / "records"
    assert main(["tradeoff", "run", str(cat), "--quick", "--workers", "2", "--records", str(recs)]) == 0
    assert len(list(recs.glob("*.json.gz"))) == 4  # two dt values x two seeds, one record a run
    assert main(["tradeoff", "report", str(cat), "--quick", "--out", str(tmp_path), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    # The records alone rebuild the study: a fresh catalog reports the same numbers, and a run
    # on it has nothing left to do.
    fresh = tmp_path / "fresh.sqlite"
    assert main(["tradeoff", "report", str(fresh), "--quick", "--json", "--records", str(recs)]) == 0
    assert json.loads(capsys.readouterr().out) == rows
    assert main(["tradeoff", "run", str(fresh), "--quick", "--records", str(recs)]) == 0
    assert "0 runs recorded" in capsys.readouterr().err
    assert sorted(r["value"] for r in rows) == [0.02, 0.1] and all(r["seeds"] == 2 for r in rows)
    assert all(r["cpu_s"] > 0 for r in rows)
    assert (tmp_path / "tradeoff_p.png").stat().st_size > 1000
    assert "(ref)" in (tmp_path / "tradeoff.txt").read_text()
    assert main(["tradeoff", "report", str(cat), "--knobs", "dt"]) == 2
    assert main(["tradeoff", "run", str(tmp_path / "x.sqlite"), "--seeds", "1"]) == 2
