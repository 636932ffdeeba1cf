"""Auto settings (jamrheo.auto): the plan's choices, its bookkeeping, and the tables' fits."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from jamrheo import InvalidParameterError, ShearConfig, ShearResult, auto, shear
from jamrheo.run import NotSteadyWarning

INERTIAL = {"phi": 0.525, "mu": 0.3, "rate": 1e-2}


def test_the_plan_meets_its_budget_and_looser_targets_cost_less() -> None:
    cfg = ShearConfig(**INERTIAL)
    costs = []
    for target in (0.02, 0.05, 0.1):
        p = auto.plan(cfg, target)
        assert p.honesty == pytest.approx(_tables_honesty(p), rel=1e-9)
        total = math.sqrt((p.stat_target * p.honesty) ** 2 + p.bias**2 + p.bias_err**2)
        assert total <= target * (1 + 1e-9)
        costs.append(p.cpu_s)
        assert p.control.min_strain == pytest.approx(min(p.strain, p.control.max_strain))
    assert costs[0] > costs[1] >= costs[2]


def _tables_honesty(p: auto.AutoPlan) -> float:
    """The honesty factor the package's tables give the plan's run: the trend's quantile at its N and
    predicted strain (floored at 1) where they carry one, else the constant."""
    from jamrheo.analysis.honesty import HonestyTrend

    tables = auto.load_tables()
    where = "near_phi_c" if p.near_phi_c else "away"
    if "honesty_trend" not in tables:
        return float(tables["honesty_near_phi_c" if p.near_phi_c else "honesty"])
    fits = [HonestyTrend.from_dict(f) for f in tables["honesty_trend"][where].values()]
    return max(1.0, *(f.upper(p.config.n, p.strain, auto.HONESTY_QUANTILE) for f in fits))


def test_outside_the_tables_the_knobs_keep_the_papers_values() -> None:
    p = auto.plan(ShearConfig(phi=0.60, mu=0.5, rate=1e-3, contact="hertz"), 0.02)
    assert (p.config.n, p.config.dt_over_tc) == (2000, 1 / 50)
    assert "hertz" in p.reasons["n"] and "hertz" in p.reasons["dt_over_tc"]
    assert math.isnan(p.bias)  # not measured: not claimed to be zero


def test_near_phi_c_the_stopping_target_is_tightened_by_the_measured_honesty_factor() -> None:
    p = auto.plan(ShearConfig(phi=0.59, mu=0.5, rate=1e-2), 0.05)
    assert p.near_phi_c
    h = _tables_honesty(p)
    assert h > 1 and p.honesty == pytest.approx(h, rel=1e-9) and p.stat_target < 0.05 / h * (1 + 1e-9)
    away = auto.plan(ShearConfig(**INERTIAL, n=p.config.n), 0.05, fixed={"n"})
    assert not away.near_phi_c and away.honesty < h


def test_given_knobs_are_kept() -> None:
    p = auto.plan(ShearConfig(**INERTIAL, n=700), 0.05, fixed={"n"})
    assert p.config.n == 700 and p.reasons["n"] == "given"
    with pytest.raises(InvalidParameterError) as e:
        auto.plan(ShearConfig(**INERTIAL), 0.05, fixed={"phi"})
    assert e.value.parameter == "fixed"


def test_a_target_no_measured_setting_reaches_is_refused() -> None:
    with pytest.raises(InvalidParameterError) as e:
        auto.plan(ShearConfig(phi=0.587, mu=0.5, rate=1e-3), 0.002)
    assert e.value.parameter == "rel_err" and e.value.value == "0.002"
    assert "least predicted bias" in e.value.reason and "ask for more" in e.value.reason
    # a given knob that carries no bias (the skin costs time only) did not tie auto's hands: still refused
    with pytest.raises(InvalidParameterError) as e:
        auto.plan(ShearConfig(phi=0.587, mu=0.5, rate=1e-3, skin=0.2), 0.002, fixed={"skin"})
    assert e.value.parameter == "rel_err"


def _floored(p: auto.AutoPlan) -> tuple[float, float]:
    """The plan's statistics share (stopping target x honesty) and its expected RMS error."""
    assert p.honesty == pytest.approx(_tables_honesty(p), rel=1e-9)
    stat = p.stat_target * p.honesty
    return stat, math.sqrt(stat**2 + p.bias**2 + p.bias_err**2)


def test_a_given_knob_whose_bias_eats_the_target_runs_with_the_statistics_share_floored() -> None:
    # the paper's step near phi_c at 1e-3: its measured bias (~3 %) exceeds a 2 % target; N is
    # auto's, and the least-biased one is taken
    cfg = ShearConfig(phi=0.59, mu=0.5, rate=1e-3, dt_over_tc=1 / 50)
    p = auto.plan(cfg, 0.02, fixed={"dt_over_tc"})
    each = {n: auto.plan(cfg.replace(n=n), 0.02, fixed={"n", "dt_over_tc"}) for n in auto.N_CANDIDATES}
    assert p.config.n == min(each, key=lambda n: each[n].bias ** 2 + each[n].bias_err ** 2)
    assert p.config.dt_over_tc == 1 / 50
    assert math.hypot(p.bias, p.bias_err) > math.sqrt(1 - auto.MIN_STAT_SHARE**2) * 0.02
    stat, rms = _floored(p)
    assert stat == pytest.approx(auto.MIN_STAT_SHARE * 0.02, rel=1e-12)
    assert rms > 0.02
    why = p.reasons["bias_budget"]
    assert "given dt_over_tc" in why and f"~{100 * rms:.2g} %, not 2 %" in why
    assert "bias_budget" in p.describe()
    # chosen freely at a target a measured step meets: no floor, no such reason
    free = auto.plan(ShearConfig(phi=0.59, mu=0.5, rate=1e-3), 0.1)
    assert "bias_budget" not in free.reasons and _floored(free)[1] <= 0.1 * (1 + 1e-9)


def test_with_one_knob_given_the_least_biased_value_of_the_other_is_taken() -> None:
    # inertial, t_c/10 given (~5 % step bias): no N leaves half of a 2 % target to statistics
    cfg = ShearConfig(**INERTIAL, dt_over_tc=0.1)
    p = auto.plan(cfg, 0.02, fixed={"dt_over_tc"})
    each = {n: auto.plan(cfg.replace(n=n), 0.02, fixed={"n", "dt_over_tc"}) for n in auto.N_CANDIDATES}
    least = min(each, key=lambda n: each[n].bias ** 2 + each[n].bias_err ** 2)
    assert p.config.n == least and (p.bias, p.bias_err) == (each[least].bias, each[least].bias_err)
    assert p.reasons["n"].startswith("least predicted bias")
    assert _floored(p)[0] == pytest.approx(auto.MIN_STAT_SHARE * 0.02, rel=1e-12)
    assert all("bias_budget" in q.reasons for q in each.values())


def test_the_bias_fit_recovers_a_known_coefficient() -> None:
    rng = np.random.default_rng(3)
    rows = []
    for dt in (0.1, 0.05, 0.02, 0.01, 0.005):
        for _seed in range(8):
            p = 2.0 * (1 + 0.4 * dt) * (1 + 0.01 * rng.standard_normal())
            rows.append({"dt_over_tc": dt, "p": p})
    fit = auto._fit_bias(auto._seed_means(rows, "dt_over_tc", "p"), lambda x: x)
    assert fit is not None
    assert abs(fit["c"] - 0.4) < 3 * fit["c_err"] and fit["c_err"] < 0.15


def test_shear_auto_records_its_plan_and_round_trips() -> None:
    res = shear(**INERTIAL, rel_err=0.1, settings="auto")
    assert res.auto is not None
    assert res.config.n == res.auto["config"]["n"]
    assert math.isclose(res.config.dt_over_tc, res.auto["config"]["dt_over_tc"])
    assert res.auto["target"] == 0.1
    back = ShearResult.from_json(res.to_json())
    assert back.auto == json.loads(json.dumps(res.to_dict()["auto"]))
    with warnings.catch_warnings():
        # a 6-strain cap at N = 400 may stop short of the stopping target; what is checked here is
        # that the given knobs are kept
        warnings.simplefilter("ignore", NotSteadyWarning)
        kept = shear(**INERTIAL, n=400, rel_err=0.1, max_strain=6.0, settings="auto")
    assert kept.config.n == 400 and kept.auto["control"]["max_strain"] == 6.0


def test_bad_settings_are_refused_by_name(tmp_path) -> None:
    with pytest.raises(InvalidParameterError) as e:
        shear(**INERTIAL, settings="fast")
    assert e.value.parameter == "settings"
    with pytest.raises(InvalidParameterError) as e:
        shear(resume=tmp_path / "none.ckpt", settings="auto")
    assert e.value.parameter == "settings"


def test_cli_auto_prints_and_records_the_choice() -> None:
    cmd = [sys.executable, "-m", "jamrheo", "run", "--auto", "--rel-err", "0.1", "--no-progress", "--json"]
    cmd += ["--phi", "0.525", "--mu", "0.3", "--rate", "1e-2", "--n", "400"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    rec = json.loads(out.stdout)
    assert rec["n"] == 400 and rec["auto"]["reasons"]["n"] == "given"


def test_sweep_auto_runs_each_point_with_its_plan(tmp_path) -> None:
    out = tmp_path / "runs.csv"
    cmd = [sys.executable, "-m", "jamrheo", "sweep", "--auto", "--rel-err", "0.1", "--no-progress"]
    cmd += ["--phi", "0.525", "--mu", "0.3", "--rate", "1e-2", "--seed", "1,2", "--out", str(out)]
    subprocess.run(cmd, capture_output=True, text=True, check=True)
    import csv

    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    want = auto.plan(ShearConfig(**INERTIAL), 0.1)
    assert len(rows) == 2
    assert {int(r["n"]) for r in rows} == {want.config.n}
    for r in rows:
        assert float(r["max_strain"]) == pytest.approx(want.control.max_strain)
        assert float(r["rel_err"]) == pytest.approx(want.control.rel_err)


def test_the_skin_follows_the_speed_table_and_a_given_skin_is_kept() -> None:
    tables = dict(auto.load_tables())
    rows = []
    for rate, dt in ((1e-3, 1 / 50), (1e-2, 1 / 10)):
        for skin in (0.1, 0.2, 0.3):
            fast = rate * dt > 1e-4 and skin == 0.3
            rows.append({"rate": rate, "dt_over_tc": dt, "skin": skin, "speed": 1.5e7 if fast else 1e7})
    tables["skin"] = rows
    near = ShearConfig(phi=0.59, mu=0.5, rate=1e-2)  # near phi_c at 1e-2: t_c/10 is chosen
    p = auto.plan(near, 0.05, tables=tables)
    assert p.config.dt_over_tc == pytest.approx(0.1) and p.config.skin == 0.3
    assert "speed table" in p.reasons["skin"]
    slow = auto.plan(ShearConfig(phi=0.62, mu=0.5, rate=1e-4), 0.05, tables=tables)
    assert slow.config.skin == 0.1
    kept = auto.plan(near.replace(skin=0.2), 0.05, tables=tables, fixed={"skin"})
    assert kept.config.skin == 0.2 and kept.reasons["skin"] == "given"


def _with_trend(r_ref: float, slope: float, spread: float) -> dict:
    """The package's tables with a honesty trend (the same law near phi_c and away, for p and tau)."""
    law = {"r_ref": r_ref, "slope": slope, "slope_err": 0.05, "spread": spread, "nll": 0.0, "groups": 20}
    tables = dict(auto.load_tables())
    tables["honesty_trend"] = {"quantile": 0.9} | {w: {"p": law, "tau": law} for w in ("near_phi_c", "away")}
    return tables


def test_with_a_honesty_trend_the_factor_is_its_quantile_at_the_planned_run() -> None:
    from jamrheo.analysis.honesty import HonestyTrend

    tables = _with_trend(1.4, -0.3, 0.2)
    law = HonestyTrend.from_dict(tables["honesty_trend"]["near_phi_c"]["p"])
    cfg = ShearConfig(phi=0.59, mu=0.5, rate=1e-2)
    for target in (0.02, 0.05):
        p = auto.plan(cfg, target, tables=tables)
        # self-consistent: the factor is the law's 90th percentile at the strain the plan predicts
        # for the stopping target that factor sets
        assert p.honesty == pytest.approx(max(1.0, law.upper(p.config.n, p.strain, 0.9)), rel=1e-6)
        share = math.sqrt(target**2 - p.bias**2 - p.bias_err**2)
        assert p.stat_target * p.honesty == pytest.approx(share, rel=1e-9)
        assert "particle-strains" in p.reasons["rel_err"]
    # fewer spheres, fewer particle-strains for the same target: a larger factor
    small = auto.plan(ShearConfig(phi=0.59, mu=0.5, rate=1e-2, n=500), 0.05, fixed={"n"}, tables=tables)
    large = auto.plan(ShearConfig(phi=0.59, mu=0.5, rate=1e-2, n=4000), 0.05, fixed={"n"}, tables=tables)
    assert small.honesty > large.honesty


def test_a_trend_below_one_does_not_loosen_the_target() -> None:
    p = auto.plan(ShearConfig(**INERTIAL), 0.05, tables=_with_trend(0.5, -0.3, 0.0))
    assert p.honesty == 1.0
    assert p.stat_target == pytest.approx(math.sqrt(0.05**2 - p.bias**2 - p.bias_err**2), rel=1e-9)


def test_the_tables_honesty_trend_is_fitted_near_phi_c_and_away_for_p_and_tau() -> None:
    rng = np.random.default_rng(5)
    groups = []
    for near in (True, False):
        for _ in range(12):
            n, strain = float(rng.choice([500, 2000])), float(rng.uniform(5, 40))
            r = (1.6 if near else 1.1) * (n * strain / 2e4) ** -0.3
            groups.append(
                {"near": near, "seeds": 8, "n": n, "strain": strain}
                | {o: r * r * rng.chisquare(7) / 7 for o in ("p", "tau")}
            )
    trend = auto.honesty_trend(groups)
    assert trend["near_phi_c"]["p"]["groups"] == trend["away"]["tau"]["groups"] == 12
    # the drawn law's slope comes back on each side
    for where in ("near_phi_c", "away"):
        fit = trend[where]["p"]
        assert abs(fit["slope"] + 0.3) < 3 * fit["slope_err"]
    assert trend["near_phi_c"]["p"]["r_ref"] > trend["away"]["p"]["r_ref"]
