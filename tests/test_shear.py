"""The steady-state driver: configuration, measurement, warnings, and Bagnold scaling."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import jamrheo
from jamrheo import (
    InhomogeneousWarning,
    InvalidParameterError,
    NotSteadyWarning,
    OverlapWarning,
    ShearConfig,
    ShearResult,
    runstate,
    shear,
)
from jamrheo import run as run_mod

#: A cheap inertial state point: 300 spheres at phi = 0.5, rate 1e-2 (~1.5k steps per unit strain).
QUICK = {"n": 300, "phi": 0.5, "rate": 1e-2, "seed": 2}


# -- configuration -------------------------------------------------------------------------


def test_config_defaults_are_the_papers() -> None:
    c = ShearConfig()
    assert (c.n, c.phi, c.mu, c.rate, c.e, c.gamma_n, c.contact) == (2000, 0.60, 0.5, 1e-3, 0.7, None, "hooke")
    assert (c.kt_over_kn, c.gamma_t, c.dt_over_tc) == (2 / 7, 0.0, 1 / 50)
    assert c.gamma_hat == 1e-3
    assert c.dt == pytest.approx(c.t_c / 50)
    assert c.steps_per_strain() == pytest.approx(30_907, rel=1e-3)
    kw = c.engine_kwargs()
    assert kw["shear_rate"] == 1e-3 and kw["restitution"] == 0.7 and "rate" not in kw
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.phi = 0.5  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"phi": 0.9}, "phi"),
        ({"mu": -1.0}, "mu"),
        ({"e": 0.0}, "e"),
        ({"e": 1.5}, "e"),
        ({"kn": 0.0}, "kn"),
        ({"density": -1.0}, "density"),
        ({"dt_over_tc": 0.5}, "dt_over_tc"),
        ({"rate": math.inf}, "rate"),
        ({"contact": "rubber"}, "contact"),
        ({"e": 0.5, "gamma_n": 0.1}, "gamma_n"),
        ({"polydispersity": 0.9}, "polydispersity"),
    ],
)
def test_config_validation_names_the_field(kwargs: dict, parameter: str) -> None:
    with pytest.raises(InvalidParameterError) as e:
        ShearConfig(**kwargs)
    assert e.value.parameter == parameter and f"`{parameter}`" in str(e.value)


def test_config_replace_and_round_trip() -> None:
    c = ShearConfig(phi=0.58, contact="Hertz")
    assert c.contact == "hertz"
    g = c.replace(gamma_n=0.2)
    assert (g.e, g.gamma_n) == (None, 0.2)
    assert g.replace(e=0.9).gamma_n is None
    assert ShearConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    with pytest.raises(TypeError):
        c.replace(temperature=1.0)


def test_box_too_small_is_reported_as_n() -> None:
    with pytest.raises(InvalidParameterError) as e:
        shear(n=10)
    assert e.value.parameter == "n"


def test_driver_arguments_are_checked() -> None:
    with pytest.raises(InvalidParameterError, match="rel_err"):
        shear(rel_err=0.0)
    with pytest.raises(InvalidParameterError, match="max_strain"):
        shear(max_strain=-1.0)
    with pytest.raises(InvalidParameterError, match="rate"):
        shear(rate=0.0)


# -- one quick run ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick() -> tuple[ShearResult, list]:
    seen: list = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotSteadyWarning)  # a deliberately short run
        res = shear(rel_err=0.05, max_strain=4.0, progress=seen.append, **QUICK)
    return res, seen


def test_result_is_a_consistent_measurement(quick) -> None:
    r, seen = quick
    c = r.config
    assert (c.n, c.phi, c.rate) == (300, 0.5, 1e-2)
    assert r.stress.shape == (3, 3) and r.stress_err.shape == (3, 3)
    assert r.p == pytest.approx(np.trace(r.stress) / 3, rel=1e-9)
    assert r.tau == pytest.approx(-(r.stress[0, 2] + r.stress[2, 0]) / 2, rel=1e-9)
    assert r.eta == pytest.approx(r.tau / r.p, rel=1e-12)
    assert 0 < r.p_err < r.p and 0 < r.tau_err < r.tau and 0 < r.eta_err < r.eta
    assert r.inertial_number == pytest.approx(1e-2 / math.sqrt(r.p))
    assert r.gamma_hat == 1e-2
    assert 0 < r.z < 3 and 0 < r.mean_overlap < r.max_overlap_seen < 0.07 and r.sigma_p_over_p > 0
    s = r.series
    assert set(s) == {"strain", "p", "tau", "z"} and len({a.size for a in s.values()}) == 1
    assert r.strain - 1e-2 * c.dt * r.sample_interval <= s["strain"][-1] <= r.strain
    assert 0 <= r.transient_strain < r.strain
    assert r.n_steady == np.count_nonzero(s["strain"] >= r.transient_strain)
    assert r.steps == round(r.strain / (1e-2 * c.dt)) and r.wall_s > 0 and r.particle_steps_per_s > 0
    assert r.sample_interval == int(c.steps_per_strain() // run_mod.SAMPLES_PER_STRAIN)
    assert r.homogeneous and r.banding_index < 0.1 and r.clustering_index < 4 and r.q6 < 0.2
    assert r.engine_version == jamrheo.engine_version()
    # progress after every chunk, ending at the result
    assert [p.strain for p in seen] == sorted(p.strain for p in seen) and seen[-1].steps == r.steps
    assert seen[-1].fraction == pytest.approx(min(1.0, r.strain / 4.0), abs=1e-3)
    assert seen[0].fraction == pytest.approx(0.5 / 4.0, rel=1e-3)


def test_result_json_round_trip(quick, tmp_path: Path) -> None:
    r, _ = quick
    text = r.to_json()
    json.loads(text)  # strict JSON
    back = ShearResult.from_json(text)
    assert back.config == r.config and back.p == r.p and back.reasons == r.reasons
    assert np.array_equal(back.stress, r.stress) and np.array_equal(back.series["p"], r.series["p"])
    flat = r.summary()
    for k in (
        "phi",
        "mu",
        "rate",
        "n",
        "contact",
        "p",
        "p_err",
        "tau",
        "tau_err",
        "eta",
        "z",
        "inertial_number",
        "mean_overlap",
        "strain",
        "steps",
        "wall_s",
        "particle_steps_per_s",
    ):
        assert k in flat, k
    assert "series" not in flat


def test_stops_at_the_first_converged_check_after_min_strain() -> None:
    seen: list = []
    r = shear(rel_err=0.5, min_strain=1.0, max_strain=10.0, progress=seen.append, **QUICK)
    assert r.converged and r.reasons == () and r.strain < 10.0
    ok = [p.converged and p.strain >= 1.0 - 1e-6 for p in seen]
    assert ok[-1] and not any(ok[:-1])  # stopped at the first chance, not later
    assert seen[-1].strain == pytest.approx(r.strain)


def test_not_steady_warns() -> None:
    with pytest.warns(NotSteadyWarning, match="no steady state"):
        r = shear(rel_err=1e-4, max_strain=0.6, **QUICK)
    assert not r.converged and r.reasons and r.warnings
    assert r.strain == pytest.approx(0.6, abs=1e-3)


def test_overlap_and_inhomogeneity_warnings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(run_mod, "MAX_MEAN_OVERLAP", 1e-6)
    real = run_mod.homogeneity.check_homogeneity
    monkeypatch.setattr(run_mod.homogeneity, "check_homogeneity", lambda *a, **k: real(*a, q6_warn=0.0, **k))
    with pytest.warns(OverlapWarning, match="overlap"), pytest.warns(InhomogeneousWarning, match="Q6"):
        r = shear(rel_err=0.5, max_strain=10.0, **QUICK)
    assert not r.homogeneous and len(r.warnings) == 2
    assert all(issubclass(c, jamrheo.JamrheoWarning) for c in (OverlapWarning, InhomogeneousWarning, NotSteadyWarning))


def test_an_intermittent_run_says_so_and_gives_the_mean_without_the_transient_cut(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # The threshold lowered so that an ordinary run crosses it: the message and its figures are
    # what is checked here (which runs reach sigma_p/p >= 1: docs/stability.md).
    monkeypatch.setattr(run_mod, "INTERMITTENT_SIGMA", 0.0)
    with pytest.warns(jamrheo.IntermittentWarning, match="intermittent stress") as rec:
        r = shear(rel_err=0.5, max_strain=6.0, discard_strain=0.5, **QUICK)
    assert issubclass(jamrheo.IntermittentWarning, jamrheo.JamrheoWarning)
    (msg,) = [str(w.message) for w in rec if issubclass(w.category, jamrheo.IntermittentWarning)]
    assert msg in r.warnings and f"sigma_p/p = {r.sigma_p_over_p:.3g}" in msg
    floor = run_mod.discard_floor(r.series["strain"], 0.5)
    assert f"from strain {r.series['strain'][floor]:.3g}: {np.mean(r.series['p'][floor:]):.4g})" in msg
    assert f"cut at strain {r.transient_strain:.3g}" in msg


def test_interrupt_saves_the_checkpoint(tmp_path: Path) -> None:
    def stop(_: object) -> None:
        raise KeyboardInterrupt

    path = tmp_path / "cut.ckpt"
    with pytest.raises(KeyboardInterrupt):
        shear(progress=stop, checkpoint=path, **QUICK)
    state, sim = runstate.load(path)
    assert sim.strain == pytest.approx(0.5, abs=1e-3) and sim.n == 300
    assert state.config["phi"] == QUICK["phi"] and state.steps == sim.step - state.step0


def _same_result(a: jamrheo.ShearResult, b: jamrheo.ShearResult) -> None:
    assert (a.p, a.tau, a.eta, a.z, a.steps, a.strain, a.converged) == (
        b.p,
        b.tau,
        b.eta,
        b.z,
        b.steps,
        b.strain,
        b.converged,
    )
    assert (a.banding_index, a.clustering_index, a.q6) == (b.banding_index, b.clustering_index, b.q6)
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k])


@pytest.mark.filterwarnings("ignore::jamrheo.NotSteadyWarning")
def test_resume_after_interrupts_mid_chunk_is_bitwise(tmp_path: Path) -> None:
    """Interrupted at random moments (inside chunks too) and resumed, a run gives the same bits."""
    import random
    import signal

    kw = {
        "n": 400,
        "phi": 0.55,
        "rate": 1e-2,
        "seed": 5,
        "rel_err": 0.05,
        "max_strain": 3.0,
        "min_strain": 1.0,
        "chunk_strain": 0.25,
    }
    ref = shear(**kw)
    path = tmp_path / "run.ckpt"

    def alarm(*_: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, alarm)
    rng = random.Random(7)
    interrupts, res = 0, None
    try:
        while res is None:
            signal.setitimer(signal.ITIMER_REAL, rng.uniform(0.02, 0.4))
            try:
                first = not path.exists()
                res = (
                    shear(checkpoint=path, checkpoint_every_s=0.0, **kw)
                    if first
                    else shear(checkpoint=path, checkpoint_every_s=0.0, resume=path)
                )
            except KeyboardInterrupt:
                interrupts += 1
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            assert interrupts < 200
    finally:
        signal.signal(signal.SIGALRM, old)
    assert interrupts >= 2
    _same_result(ref, res)
    # A resume that was itself interrupted before it saved leaves no count behind.
    assert ref.resumed == 0 and 1 <= res.resumed <= interrupts


@pytest.mark.filterwarnings("ignore::jamrheo.NotSteadyWarning")
def test_resume_refuses_another_state_point(tmp_path: Path) -> None:
    path = tmp_path / "run.ckpt"
    shear(checkpoint=path, rel_err=0.5, max_strain=0.5, min_strain=0.5, **QUICK)
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        shear(resume=path, phi=0.51)
    assert err.value.parameter == "phi"
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        shear(resume=path, rel_err=0.1)
    assert err.value.parameter == "rel_err"
    damaged = tmp_path / "bad.ckpt"
    damaged.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(jamrheo.CheckpointError, match="truncated|checksum|short"):
        shear(resume=damaged)


# -- physics: Bagnold scaling in the inertial regime (paper Fig. 1, phi = 0.50) ---------------


def test_bagnold_scaling_p_goes_as_rate_squared() -> None:
    rates = np.array([1e-3, 3e-3, 1e-2])
    p, p_err = [], []
    for rate in rates:
        with warnings.catch_warnings():
            # a point that misses 3 % by the cap still counts, with its larger error bar
            warnings.simplefilter("ignore", NotSteadyWarning)
            r = shear(n=500, phi=0.50, mu=0.5, rate=float(rate), rel_err=0.03, max_strain=20.0, seed=1)
        assert r.homogeneous and r.mean_overlap < 0.01 and r.inertial_number > 0.1
        p.append(r.p)
        p_err.append(r.p_err)
    x, y = np.log(rates), np.log(p)
    w = (np.asarray(p) / np.asarray(p_err)) ** 2  # 1 / var(ln p)
    sw, sx, sy = w.sum(), (w * x).sum(), (w * y).sum()
    sxx, sxy = (w * x * x).sum(), (w * x * y).sum()
    slope = (sw * sxy - sx * sy) / (sw * sxx - sx * sx)
    slope_err = math.sqrt(sw / (sw * sxx - sx * sx))
    # One ~10-strain run per rate: its blocking error (~3 %) undercounts the seed-to-seed
    # scatter of p at n = 500 (~5 % at rate 1e-2), so the floor is 3 sigma of a 5 %
    # error at each end of the decade: 3 * sqrt(2) * 0.05 / ln(10) ~ 0.1.
    assert abs(slope - 2.0) < max(3.0 * slope_err, 0.1), (slope, slope_err)
    assert abs(slope - 2.0) < 0.2


def test_shear_config_refuses_a_box_too_small_for_the_cutoff():
    # Caught when the configuration is built, before any particle exists.
    with pytest.raises(jamrheo.InvalidParameterError) as err:
        jamrheo.ShearConfig(n=10)
    assert err.value.parameter == "n"
    assert "box too small" in str(err.value)
