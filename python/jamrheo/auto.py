"""Auto settings: the cheapest N, time step and run length that meet an error target.

``shear(..., settings="auto")`` and ``jamrheo run --auto`` hand the choice of the number of
spheres, dt / t_c, the stopping target and the strain cap to :func:`plan`, which works from
measured tables (:data:`TABLES_PATH`, built by :func:`build_tables` from saved runs):

* **bias** of p and tau from the time step and from finite size, each a fitted coefficient with
  its uncertainty (``b_dt = c_dt * dt/t_c``, ``b_N = c_N / N``), from the tradeoff study's runs
  (``bench/results/tradeoff/points``);
* **noise**: how fast a run's relative error falls with strain (``err = A / sqrt(steady strain)``
  at N = 2000, scaling as ``1 / sqrt(N)``) and how long the transient lasts, per regime, from the
  reproduction campaign's runs (``bench/results/reproduction/points``);
* **honesty**: a run's stated (blocking) error undercounts the seed-to-seed scatter of its mean,
  by a factor pooled over the tradeoff study's fixed-length runs (4 seeds a setting), and by more
  near phi_c (the error-honesty study, docs/stability.md); the stopping target is divided by it.
  Tables that carry ``honesty_trend`` (fitted to groups of sequentially stopped auto runs,
  :mod:`jamrheo.analysis.honesty`) replace the constant by the 90th percentile of the ratio
  between groups at the planned run's particle-strains, N x strain (short runs undercount more),
  never below 1; the factor and the stopping target it sets are solved together.
  And a run may not stop before the strain the noise table predicts for its target: the
  sequential rule otherwise accepts the first stretch whose error estimate happens to dip low
  (checked in docs/tradeoff.md: without this floor, short auto runs missed their target).

The target is on the root-mean-square error of the answer: with a bias estimate b +- s_b the
expected squared error is ``rel_err_stat^2 + b^2 + s_b^2``, so the stopping rule is given
``rel_err_stat = sqrt(target^2 - b^2 - s_b^2)``.  Among the candidate (N, dt) whose bias leaves at
least MIN_STAT_SHARE of the target to the statistics the plan takes the one of least predicted
cost; if none does, the plan is refused, unless a knob the caller gave carries measured bias: then
the least-biased candidate runs with the statistics given that share and the plan says the target
will be missed.  Run length is left to the stopping rule, with a strain cap at twice the
90th-percentile prediction.  Outside the tables' domain (another contact law or restitution
than measured, a regime whose knob was not measured) the knob keeps the paper's value and the plan
says why.  Within a regime the measured point nearest in rate stands for the state point (the plan
names it): that is a step in rate, checked at 3.2e-3-1e-2 (docs/tradeoff.md), not below 1e-3.
Explicit settings win: a knob the caller gives is not chosen.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .analysis.honesty import HonestyGroup, HonestyTrend, fit_trend, variance_ratio
from .config import DEFAULT_MAX_STRAIN, DEFAULT_MIN_STRAIN, RunControl, ShearConfig, invalid_parameter

__all__ = ["TABLES_PATH", "AutoPlan", "plan", "describe", "load_tables", "build_tables", "regime_of"]

#: The measured tables the package ships (rebuild with ``python bench/auto_tables.py``).
TABLES_PATH = Path(__file__).with_name("data") / "auto_tables.json"
#: Candidate values; dt only inside the range the bias was measured over.
DT_CANDIDATES = (1 / 10, 1 / 15, 1 / 20, 1 / 30, 1 / 40, 1 / 50, 1 / 70, 1 / 100)
N_CANDIDATES = (500, 1000, 2000, 4000, 8000)
#: The paper's settings: what a knob keeps where no table covers it.
PAPER = {"n": 2000, "dt_over_tc": 1 / 50}
#: The range of dt / t_c the time-step bias was measured over (the study's 1/10 ... 1/200).
DT_RANGE = (1 / 100, 1 / 10)
#: Distance to phi_c (paper's Table I, interpolated in mu) inside which a point counts as near it.
NEAR_PHI_C = 0.015
#: The least share of the target left to the statistics (a bias eating more is not worth its cost).
MIN_STAT_SHARE = 0.5
#: The error amplitude of a state point: from this many nearest campaign runs, the distance in
#: (mu, phi - phi_c, log10 gamma_hat) measured in these units.
NOISE_NEIGHBOURS = 8
NOISE_SCALES = (0.2, 0.01, 0.5)
#: Strain cap: this many times the 90th-percentile predicted strain, within these bounds.
CAP_FACTOR = 2.0
CAP_BOUNDS = (4.0, 2 * DEFAULT_MAX_STRAIN)
#: The quantile of the ratio of seed scatter to stated error between groups that a honesty trend
#: gives the stopping target (a bound on the groups, not their mean); the tables record it and the
#: plan reads it from them.
HONESTY_QUANTILE = 0.9
#: The forms fitted to a knob's bias, ``b = c x**k`` for each power k: a time step's error may be
#: first order (contact onsets fall between steps) or second (velocity Verlet on smooth forces), so
#: both are fitted and their difference counts as model-form uncertainty; finite size as 1/N.
BIAS_FORMS: dict[str, tuple[int, ...]] = {"dt_over_tc": (1, 2), "n": (-1,)}
#: Knobs a caller may fix; every other auto choice is still made.
KNOB_NAMES = ("n", "dt_over_tc", "skin", "max_strain", "min_strain")
#: A skin other than the default is chosen only if the speed table has it this much faster (the
#: table's repeats scatter by ~10 % on a shared machine: twice that).
SKIN_GAIN = 1.2
DEFAULT_SKIN = 0.1


# --------------------------------------------------------------------------
# regimes


def regime_of(phi: float, rate: float, mu: float, contact: str = "hooke") -> tuple[str, bool]:
    """The paper model's regime at a state point and whether it is within NEAR_PHI_C of phi_c."""
    from .analysis import model

    m = min(max(float(mu), 0.0), 1.0)  # the model's tables span mu in [0, 1]
    params = model.ModelParams.paper(m, contact)  # type: ignore[arg-type]
    reg = str(model.regime(phi, abs(rate), params=params))
    return reg, abs(phi - params.phi_c) <= NEAR_PHI_C


def _regime_key(reg: str, near: bool) -> str:
    return "near phi_c" if near else reg


# --------------------------------------------------------------------------
# building the tables from saved runs


def _seed_means(rows: Sequence[Mapping[str, Any]], key: str, obs: str) -> dict[float, tuple[float, float, int]]:
    """Mean, standard error (seed scatter) and count of ``obs`` per value of ``key``."""
    groups: dict[float, list[float]] = {}
    for r in rows:
        v = r.get(obs)
        if v is not None and math.isfinite(v):
            groups.setdefault(float(r[key]), []).append(abs(float(v)))
    out = {}
    for x, vals in groups.items():
        if len(vals) >= 2:
            a = np.asarray(vals)
            out[x] = (float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)), a.size)
    return out


def _fit_bias(means: Mapping[float, tuple[float, float, int]], f: Any) -> dict[str, Any] | None:
    """Weighted least squares of ``y = y0 (1 + c f(x))`` (linear in y0 and y0 c): c and its error
    (None with fewer than three values of x)."""
    xs = sorted(means)
    y = np.array([means[x][0] for x in xs])
    s = np.array([means[x][1] for x in xs])
    if len(xs) < 3 or not np.all(s > 0):
        return None
    A = np.column_stack([np.ones(len(xs)), [f(x) for x in xs]]) / s[:, None]
    coef, *_ = np.linalg.lstsq(A, y / s, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    y0, slope = coef
    c = slope / y0
    # delta method for c = slope / y0
    g = np.array([-slope / y0**2, 1.0 / y0])
    c_err = float(math.sqrt(g @ cov @ g))
    resid = y / s - A @ coef
    dof = len(xs) - 2
    return {
        "c": float(c),
        "c_err": c_err,
        "chi2_red": float(resid @ resid / dof) if dof > 0 else math.nan,
        "points": len(xs),
        "range": [min(xs), max(xs)],
    }


def _tradeoff_bias(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Fitted dt and N bias coefficients per measured regime point of a tradeoff study."""
    from .tradeoff import BASE, FIXED_STRAIN, REGIME_POINTS

    fixed = [r for r in rows if r.get("max_strain") == r.get("min_strain") == FIXED_STRAIN]
    out: dict[str, Any] = {}
    for name, state in REGIME_POINTS.items():
        mine = [r for r in fixed if all(math.isclose(float(r[k]), v, rel_tol=1e-9) for k, v in state.items())]
        if not mine:
            continue
        reg, near = regime_of(state["phi"], state["rate"], state["mu"])
        entry: dict[str, Any] = {"state": dict(state), "regime": _regime_key(reg, near)}
        for knob, power in BIAS_FORMS.items():
            others = {k: v for k, v in BASE.items() if k != knob}
            sel = [r for r in mine if all(math.isclose(float(r[k]), v, rel_tol=1e-9) for k, v in others.items())]
            fits: dict[str, dict[str, Any]] = {}
            for obs in ("p", "tau"):
                means = _seed_means(sel, knob, obs)
                for k in power:
                    fit = _fit_bias(means, lambda x, k=k: x**k)
                    if fit is not None:
                        fits.setdefault(obs, {})[str(k)] = fit
            if fits:
                entry[knob] = fits
        out[name] = entry
    return out


def _noise(rows: Sequence[Mapping[str, Any]]) -> list[list[float]]:
    """Per Hookean campaign run: [mu, phi - phi_c(mu), log10 gamma_hat, A, transient strain], where
    A = err x sqrt(steady strain x N / 2000) (the worse of p and tau) is the error a run of unit
    steady strain at N = 2000 would state."""
    from .analysis import model
    from .sweep.records import identity, superseded

    gone = superseded([identity(r) for r in rows], [r.get("discard_strain") for r in rows])
    out = []
    for r, replaced in zip(rows, gone, strict=True):
        if replaced or r.get("contact") != "hooke" or not r.get("p") or not r.get("tau"):
            continue
        steady = float(r["strain"]) - float(r["transient_strain"])
        errs = [float(r["p_err"]) / abs(float(r["p"])), float(r["tau_err"]) / abs(float(r["tau"]))]
        if steady <= 0 or not all(math.isfinite(e) for e in errs):
            continue
        mu = float(r["mu"])
        dphi = float(r["phi"]) - model.ModelParams.paper(min(max(mu, 0.0), 1.0)).phi_c
        a = max(errs) * math.sqrt(steady * float(r["n"]) / 2000.0)
        out.append([mu, round(dphi, 6), round(math.log10(abs(float(r["rate"]))), 6), a, float(r["transient_strain"])])
    out.sort()
    return out


def _local_noise(noise: Sequence[Sequence[float]], cfg: ShearConfig) -> dict[str, float]:
    """Median and 90th percentile of A and of the transient over the NOISE_NEIGHBOURS campaign runs
    nearest the state point (distance in units of NOISE_SCALES)."""
    from .analysis import model

    mu = min(max(cfg.mu, 0.0), 1.0)
    here = np.array([mu, cfg.phi - model.ModelParams.paper(mu).phi_c, math.log10(cfg.gamma_hat)])
    data = np.asarray(noise, dtype=float)
    d2 = (((data[:, :3] - here) / np.asarray(NOISE_SCALES)) ** 2).sum(axis=1)
    near = data[np.argsort(d2)[:NOISE_NEIGHBOURS]]
    return {
        "a50": float(np.median(near[:, 3])),
        "a90": float(np.percentile(near[:, 3], 90)),
        "transient50": float(np.median(near[:, 4])),
        "transient90": float(np.percentile(near[:, 4], 90)),
        "distance": float(math.sqrt(np.sort(d2)[:NOISE_NEIGHBOURS][-1])),
    }


def pooled_honesty(rows: Sequence[Mapping[str, Any]]) -> float:
    """sqrt of the mean, over groups of equal fixed-length runs (3+ seeds) and over p and tau, of
    seed variance / mean squared stated error: how much a stated error undercounts the scatter."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        if r.get("max_strain") != r.get("min_strain"):
            continue
        key = tuple(r[k] for k in ("phi", "mu", "rate", "n", "dt_over_tc", "skin", "e", "contact"))
        groups.setdefault(key, []).append(r)
    ratios = [
        variance_ratio([abs(float(r[obs])) for r in rs], [float(r[f"{obs}_err"]) for r in rs])
        for rs in groups.values()
        if len(rs) >= 3
        for obs in ("p", "tau")
    ]
    if not ratios:
        raise ValueError("no group of fixed-length runs with 3 or more seeds to pool")
    return float(math.sqrt(np.mean(ratios)))


def honesty_trend(groups: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The trend of the honesty ratio with a run's particle-strains (:func:`jamrheo.analysis.honesty.fit_trend`),
    fitted near phi_c and away from it, for p and tau apart (the plan takes the larger)."""
    out: dict[str, Any] = {"quantile": HONESTY_QUANTILE}
    for where, near in (("near_phi_c", True), ("away", False)):
        sel = [g for g in groups if bool(g["near"]) == near]
        out[where] = {
            obs: fit_trend(
                [HonestyGroup(float(g[obs]), int(g["seeds"]), float(g["n"]), float(g["strain"])) for g in sel]
            ).to_dict()
            for obs in ("p", "tau")
        }
    return out


def build_tables(
    tradeoff_rows: Sequence[Mapping[str, Any]],
    campaign_rows: Sequence[Mapping[str, Any]],
    *,
    honesty_near_phi_c: float,
    speed: float,
    honesty: float | None = None,
    sources: Mapping[str, str] | None = None,
    skin_speed: Sequence[Mapping[str, Any]] = (),
    honesty_groups: Sequence[Mapping[str, Any]] = (),
) -> dict[str, Any]:
    """The tables :func:`plan` works from.

    ``honesty_near_phi_c`` is the measured ratio of seed scatter to stated error near phi_c,
    ``honesty`` the same elsewhere (default: pooled from ``tradeoff_rows``, :func:`pooled_honesty`),
    ``speed`` the engine's particle-steps per core-second (for the predicted cost only).
    ``honesty_groups`` (each with ``near``, ``seeds``, ``n``, ``strain`` and the var / err^2 ratios
    ``p`` and ``tau`` of sequentially stopped runs) adds ``honesty_trend``, which then replaces
    the two constants in the plan (:func:`honesty_trend`).
    """
    if honesty is None:
        honesty = pooled_honesty(tradeoff_rows)
    trend = honesty_trend(honesty_groups) if honesty_groups else None
    return ({"honesty_trend": trend} if trend else {}) | {
        "version": 1,
        "domain": {"contact": "hooke", "e": [0.6, 0.8], "mu": [0.0, 1.0]},
        "bias": _tradeoff_bias(tradeoff_rows),
        "noise": _noise(campaign_rows),
        "honesty": float(honesty),
        "honesty_near_phi_c": float(honesty_near_phi_c),
        "speed": float(speed),
        "skin": [dict(r) for r in skin_speed],
        "sources": dict(sources or {}),
    }


def load_tables(path: str | Path | None = None) -> dict[str, Any]:
    """The measured tables (the package's unless ``path`` is given)."""
    with open(TABLES_PATH if path is None else path, encoding="utf-8") as fh:
        return json.load(fh)


# --------------------------------------------------------------------------
# the plan


@dataclass(frozen=True)
class AutoPlan:
    """What auto chose for a state point, why, and what it predicts."""

    config: ShearConfig
    control: RunControl
    regime: str
    near_phi_c: bool
    target: float
    #: Relative error the stopping rule is given (after the bias budget and the honesty factor).
    stat_target: float
    #: The honesty factor the statistics' share was divided by to give ``stat_target``.
    honesty: float
    #: Predicted relative bias (dt and finite size; the worse of p and tau) and its uncertainty.
    bias: float
    bias_err: float
    #: Predicted strain (median), strain cap and CPU seconds (median) of the run.
    strain: float
    cpu_s: float
    #: Knob -> why it has the value it has.
    reasons: Mapping[str, str]

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["config"] = {k: d["config"].to_dict()[k] for k in ("n", "dt_over_tc", "skin", "sample_interval")}
        d["control"] = self.control.to_dict()
        d["reasons"] = dict(self.reasons)
        return d

    def describe(self) -> str:
        return describe(self.to_dict())


def describe(plan: Mapping[str, Any]) -> str:
    """A few lines saying what an auto plan (:meth:`AutoPlan.to_dict`, as a result records it) chose and why."""
    c, ctl = plan["config"], plan["control"]
    near = ", near phi_c" if plan["near_phi_c"] else ""
    bias, err = plan["bias"], plan["bias_err"]
    known = bias is not None and math.isfinite(bias)
    lines = [
        f"auto settings for a {plan['target']:.3g} answer ({plan['regime']}{near}):",
        f"  n = {c['n']}, dt/t_c = 1/{1 / c['dt_over_tc']:.3g}"
        + (f", skin {c['skin']:g}" if "skin" in c else "")
        + f", stopping at {plan['stat_target']:.3g} relative error, "
        f"strain cap {ctl['max_strain']:.3g}",
        (f"  predicted bias {100 * bias:+.2f} +- {100 * err:.2f} %, " if known else "  bias not measured here, ")
        + f"strain ~{plan['strain']:.3g}, ~{plan['cpu_s']:.3g} CPU s",
    ]
    lines += [f"  {k}: {v}" for k, v in plan["reasons"].items()]
    return "\n".join(lines)


def _skin(tables: Mapping[str, Any], config: ShearConfig, dt: float, given: bool) -> tuple[float, float]:
    """The skin for time step ``dt`` and the engine speed it predicts (particle-steps per CPU second).

    From the speed table's row nearest in the strain a step takes (rate x dt/t_c): the fastest
    skin if it beats the default by SKIN_GAIN, else the default; the speed is the table's at that
    row relative to its row at the paper's step, times the campaign's measured speed.
    """
    rows = tables.get("skin") or []
    if not rows:
        return config.skin if given else DEFAULT_SKIN, float(tables["speed"])
    x = math.log10(abs(config.rate) * dt)
    near = min({(r["rate"], r["dt_over_tc"]) for r in rows}, key=lambda k: abs(math.log10(k[0] * k[1]) - x))
    here = {r["skin"]: r for r in rows if (r["rate"], r["dt_over_tc"]) == near}
    ref = [r for r in rows if r["skin"] == DEFAULT_SKIN and math.isclose(r["rate"] * r["dt_over_tc"], 1e-3 / 50)]
    scale = float(tables["speed"]) / ref[0]["speed"] if ref else float(tables["speed"]) / here[DEFAULT_SKIN]["speed"]
    if given:
        pick = min(here, key=lambda s: abs(s - config.skin))
        return config.skin, here[pick]["speed"] * scale
    best = max(here, key=lambda s: here[s]["speed"])
    skin = best if here[best]["speed"] >= SKIN_GAIN * here[DEFAULT_SKIN]["speed"] else DEFAULT_SKIN
    return skin, here[skin]["speed"] * scale


def _in_domain(cfg: ShearConfig, tables: Mapping[str, Any]) -> str:
    """'' if the tables cover the scene, else why not."""
    dom = tables["domain"]
    if cfg.contact != dom["contact"]:
        return f"the tables were measured for {dom['contact']} contacts, not {cfg.contact}"
    if cfg.e is None or not dom["e"][0] <= cfg.e <= dom["e"][1]:
        return f"the tables were measured for e in [{dom['e'][0]}, {dom['e'][1]}]"
    if not dom["mu"][0] <= cfg.mu <= dom["mu"][1]:
        return f"the tables were measured for mu in [{dom['mu'][0]}, {dom['mu'][1]}]"
    if cfg.polydispersity != 0 or not math.isclose(cfg.kt_over_kn, 2 / 7) or cfg.gamma_t != 0:
        return "the tables were measured for the paper's monodisperse spheres with k_t/k_n = 2/7, gamma_t = 0"
    return ""


def _knob_bias(
    tables: Mapping[str, Any], knob: str, regime: str, x: float, rate: float
) -> tuple[float, float, str] | None:
    """Predicted relative bias of ``knob`` = ``x`` in ``regime`` at shear rate ``rate`` and its
    uncertainty, or None if the regime has no table for the knob.

    Of the regime's points measured at one friction, the one nearest in log rate stands for the
    state point (near phi_c the time-step bias at t_c/10 is +13 % at 1e-3 and +0.1 % at 1e-2:
    rate matters, so points at other rates are not pooled).  Each form of :data:`BIAS_FORMS`
    predicts ``c x**k`` +- its fit error; the prediction is their mean, its uncertainty the
    largest error and half their spread in quadrature.  Across frictions (mu = 0 and 0.5: the
    time-step bias differs even in sign) and over p and tau the worst (largest b^2 + s^2) is taken.
    """
    nearest: dict[float, tuple[float, str, Mapping[str, Any]]] = {}
    for name, entry in tables["bias"].items():
        if entry["regime"] != regime or knob not in entry:
            continue
        mu = float(entry["state"]["mu"])
        d = abs(math.log10(float(entry["state"]["rate"])) - math.log10(abs(rate)))
        if mu not in nearest or d < nearest[mu][0]:
            nearest[mu] = (d, name, entry[knob])
    worst: tuple[float, float, str] | None = None
    for _, name, fits in nearest.values():
        for obs, forms in fits.items():
            preds = [(f["c"] * x ** int(k), f["c_err"] * x ** int(k)) for k, f in forms.items()]
            if not preds:
                continue
            b = float(np.mean([v for v, _ in preds]))
            spread = max(v for v, _ in preds) - min(v for v, _ in preds)
            sb = math.hypot(max(e for _, e in preds), spread / 2)
            if worst is None or b * b + sb * sb > worst[0] ** 2 + worst[1] ** 2:
                worst = (b, sb, f"{name}, {obs}")
    return worst


@dataclass(frozen=True)
class _Scene:
    """What every candidate of one plan shares: the state point, what the tables say about it, and
    which knobs the caller set."""

    config: ShearConfig
    tables: Mapping[str, Any]
    fixed: frozenset[str]
    #: The paper model's regime, whether near phi_c, and the key of the bias tables' regime.
    regime: str
    near: bool
    key: str
    #: '' if the tables cover the scene, else why not (:func:`_in_domain`).
    outside: str
    #: The noise amplitude and transient here (:func:`_local_noise`).
    noise: Mapping[str, float]
    #: How much a stated error undercounts the seed scatter here (the tables' constant) ...
    honesty: float
    #: ... or, where the tables carry a trend, its fits for p and tau and the quantile of the ratio
    #: between groups the tables were built (and validated) with (:func:`_honesty_at`).
    trend: tuple[HonestyTrend, ...]
    quantile: float
    #: The least strain of any run (the caller's if fixed).
    min_strain: float
    #: Start-up strain the run leaves out whatever MSER finds (RunControl.discard_strain).
    discard: float


@dataclass(frozen=True)
class _Candidate:
    """One (N, dt) the plan may take and what it predicts for it (:func:`_predict`)."""

    config: ShearConfig
    #: Predicted relative bias, its uncertainty, and a line per measured knob saying where from.
    bias: float
    bias_err: float
    sources: tuple[str, ...]
    #: Whether the bias leaves at least MIN_STAT_SHARE of the target to the statistics.
    share_ok: bool
    #: The honesty factor, the stopping rule's target (the statistics' share over that factor),
    #: the median and 90th-percentile strain, and the median CPU seconds.
    honesty: float
    run_target: float
    strain50: float
    strain90: float
    cost: float


def _check_args(rel_err: float, fixed: Iterable[str]) -> frozenset[str]:
    """``fixed`` as a set, after refusing a target outside (0, 1) or a knob auto does not choose:
    typed errors naming the parameter, before any table is read."""
    if isinstance(rel_err, bool) or not isinstance(rel_err, (int, float)) or not 0 < rel_err < 1:
        raise invalid_parameter("rel_err", rel_err, "must lie in (0, 1)")
    fixed = frozenset(fixed)
    bad = fixed - set(KNOB_NAMES)
    if bad:
        raise invalid_parameter("fixed", sorted(bad), f"auto chooses only {', '.join(KNOB_NAMES)}")
    return fixed


def _scene(config: ShearConfig, fixed: frozenset[str], ctl0: RunControl, tables: Mapping[str, Any]) -> _Scene:
    """Look up once what does not depend on the candidate: regime, domain, noise and honesty."""
    reg, near = regime_of(config.phi, config.rate, config.mu, config.contact)
    return _Scene(
        config=config,
        tables=tables,
        fixed=fixed,
        regime=reg,
        near=near,
        key=_regime_key(reg, near),
        outside=_in_domain(config, tables),
        noise=_local_noise(tables["noise"], config),
        honesty=float(tables["honesty_near_phi_c"] if near else tables["honesty"]),
        trend=tuple(
            HonestyTrend.from_dict(f)
            for f in tables.get("honesty_trend", {}).get("near_phi_c" if near else "away", {}).values()
        ),
        quantile=float(tables.get("honesty_trend", {}).get("quantile", HONESTY_QUANTILE)),
        min_strain=ctl0.min_strain if "min_strain" in fixed else DEFAULT_MIN_STRAIN,
        discard=ctl0.discard_strain,
    )


def _measured(scene: _Scene, knob: str) -> bool:
    """Whether the tables hold a bias for ``knob`` here (whether one exists does not depend on the
    knob's value): only a measured bias can be traded against cost, or be blamed for a missed target."""
    return not scene.outside and _knob_bias(scene.tables, knob, scene.key, PAPER[knob], scene.config.rate) is not None


def _knob_values(scene: _Scene, knob: str, values: Sequence[float], table: str, reasons: dict[str, str]) -> list[float]:
    """The values to try for ``knob``: the caller's (explicit settings win), the paper's where no
    table measures its bias (nothing to trade against cost: the validated default), else ``values``.
    Records why in ``reasons`` for the first two."""
    if knob in scene.fixed:
        reasons[knob] = "given"
        return [getattr(scene.config, knob)]
    if not _measured(scene, knob):
        reasons[knob] = f"the paper's: {scene.outside or f'no {table} table for the {scene.key} regime'}"
        return [PAPER[knob]]
    return list(values)


def _bias(scene: _Scene, n: int, dt: float) -> tuple[float, float, tuple[str, ...]]:
    """Predicted relative bias of (n, dt), its uncertainty and its sources: the knobs' measured
    biases add (both shift the mean the same way a run sees it), their fit errors add in quadrature
    (separate fits); a knob without a table adds nothing, and with no table at all the plan reports
    the bias as unknown rather than zero."""
    b, var, src = 0.0, 0.0, []
    for knob, x in (("dt_over_tc", dt), ("n", n)):
        got = None if scene.outside else _knob_bias(scene.tables, knob, scene.key, x, scene.config.rate)
        if got is not None:
            b += got[0]
            var += got[1] ** 2
            src.append(f"{knob} {100 * got[0]:+.2f} +- {100 * got[1]:.2f} % ({got[2]})")
    return b, math.sqrt(var), tuple(src)


def _stat_share(rel_err: float, b: float, sb: float) -> tuple[float, bool]:
    """The error left to the statistics by a bias b +- sb, and whether it is at least MIN_STAT_SHARE
    of the target.

    The target is on the RMS error, ``rel_err^2 = stat^2 + b^2 + sb^2``.  A bias leaving less than
    the share would buy its cheaper step or smaller N with a run 1/share^2 times longer, so the
    share is also a floor: below it the statistics get MIN_STAT_SHARE of the target (used only
    where :func:`_choose` falls back on such a candidate).
    """
    left = rel_err**2 - b**2 - sb**2
    floor = (MIN_STAT_SHARE * rel_err) ** 2
    return math.sqrt(max(left, floor)), left >= floor


def _strains(scene: _Scene, n: int, run_target: float) -> tuple[float, float]:
    """Median and 90th-percentile strain of a run stopping at ``run_target``: the cut plus
    the steady strain the noise table's amplitude needs (``err = A / sqrt(steady strain)`` at
    N = 2000, scaling as 1/sqrt(N)), never less than the least strain."""
    noise = scene.noise
    steady50 = (noise["a50"] / run_target) ** 2 * 2000.0 / n
    steady90 = (noise["a90"] / run_target) ** 2 * 2000.0 / n
    # the table's transients are MSER cuts; the run also leaves out at least ``discard``
    strain50 = max(scene.min_strain, max(noise["transient50"], scene.discard) + steady50)
    strain90 = max(scene.min_strain, max(noise["transient90"], scene.discard) + steady90)
    return strain50, strain90


def _honesty_at(scene: _Scene, n: int, stat: float) -> float:
    """The honesty factor h of a run of ``n`` spheres whose statistics may take ``stat``: the tables'
    constant, or with a trend the larger of p's and tau's ``scene.quantile`` at the strain the run
    needs to stop at stat / h (floored at 1: a stated error is never trusted beyond itself).  The
    shorter the run, the larger h, so T h(T) grows with the stopping target T and T h(T) = stat
    has one root, found by bisection in ln T."""
    if not scene.trend:
        return scene.honesty

    def h(target: float) -> float:
        strain = _strains(scene, n, target)[0]
        return max(1.0, *(f.upper(n, strain, scene.quantile) for f in scene.trend))

    lo, hi = math.log(stat) - 12.0, math.log(stat)  # T h(T) < stat at e^-12 stat (h is bounded there)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if math.exp(mid) * h(math.exp(mid)) < stat:
            lo = mid
        else:
            hi = mid
    return h(math.exp(hi))  # the factor at the root (exactly 1 where the floor holds)


def _predict(scene: _Scene, n: int, dt: float, rel_err: float) -> _Candidate | None:
    """What running (n, dt) predicts: bias, stopping target (the statistics' share over the honesty
    factor), skin, strain and CPU seconds; None if the engine refuses the setting (box too small,
    dt past stability), which is then simply not a candidate."""
    b, sb, src = _bias(scene, n, dt)
    stat, share_ok = _stat_share(rel_err, b, sb)
    honesty = _honesty_at(scene, n, stat)
    run_target = stat / honesty
    skin, speed = _skin(scene.tables, scene.config, dt, "skin" in scene.fixed)
    try:
        cfg = scene.config.replace(n=n, dt_over_tc=dt, skin=skin)
    except Exception:  # noqa: BLE001 -- a candidate the engine refuses (box too small, dt past stability)
        return None
    strain50, strain90 = _strains(scene, n, run_target)
    cost = n * strain50 * cfg.steps_per_strain() / speed  # CPU seconds
    return _Candidate(cfg, b, sb, src, share_ok, honesty, run_target, strain50, strain90, cost)


def _choose(scene: _Scene, cands: Sequence[_Candidate], rel_err: float) -> tuple[_Candidate, bool]:
    """The candidate to run, and whether it had the statistics' share floored.

    The rule: of the candidates whose bias leaves at least MIN_STAT_SHARE of the target to the
    statistics, the cheapest.  If none does, what happens depends on who set the knobs whose bias
    is measured.  If auto chose them all, no setting it may choose reaches the target: a typed
    error naming ``rel_err`` (ask for a looser one) instead of a run predicted to miss it.  If
    the caller gave one (explicit settings win, and auto could not use it to reach the target),
    the least-biased candidate runs with the statistics given MIN_STAT_SHARE of the target, and
    the plan says so (:func:`_plan_reasons`).  The number of candidates plays no part: a single
    one (both knobs given, or one given and the other unmeasured) follows the same rule.
    """
    preferred = [c for c in cands if c.share_ok]
    if preferred:
        return min(preferred, key=lambda c: c.cost), False
    if not cands:
        raise invalid_parameter(
            "rel_err", rel_err, "no measured setting reaches this target: the engine refuses every one"
        )
    least = min(cands, key=lambda c: (c.bias**2 + c.bias_err**2, c.cost))
    if any(k in scene.fixed and _measured(scene, k) for k in ("dt_over_tc", "n")):
        return least, True
    raise invalid_parameter(
        "rel_err",
        rel_err,
        f"no measured setting reaches this target: the least predicted bias, {100 * least.bias:+.2f} +- "
        f"{100 * least.bias_err:.2f} % (n = {least.config.n}, dt/t_c = 1/{1 / least.config.dt_over_tc:.3g}), "
        f"leaves less than {MIN_STAT_SHARE:g} of it to statistics; ask for more",
    )


def _plan_reasons(
    scene: _Scene, best: _Candidate, floored: bool, rel_err: float, reasons: dict[str, str]
) -> tuple[float, float]:
    """Add why the chosen (N, dt), skin, bias and stopping target are what they are to ``reasons``;
    return the bias and its error as the plan states them (NaN where nothing was measured: an
    unknown bias is not claimed to be zero)."""
    free = "least predicted bias: no measured value leaves enough of the target to statistics"
    for knob in ("dt_over_tc", "n"):
        reasons.setdefault(knob, free if floored else "least predicted cost within the target")
    cfg = best.config
    if "skin" in scene.fixed:
        reasons["skin"] = "given"
    elif cfg.skin != DEFAULT_SKIN:
        reasons["skin"] = (
            f"the fastest in the measured speed table at {abs(cfg.rate) * cfg.dt_over_tc:.2g} strain a step"
        )
    b, sb = best.bias, best.bias_err
    if best.sources:
        reasons["bias"] = "; ".join(best.sources)
    else:  # nothing measured: the bias of the paper's settings is not known here
        b = sb = math.nan
    if floored:
        given = " and ".join(k for k in ("dt_over_tc", "n") if k in scene.fixed and _measured(scene, k))
        stat = MIN_STAT_SHARE * rel_err
        rms = math.sqrt(stat**2 + best.bias**2 + best.bias_err**2)
        reasons["bias_budget"] = (
            f"the bias ({100 * math.hypot(best.bias, best.bias_err):.2g} % with its uncertainty; given {given}) "
            f"leaves less than {MIN_STAT_SHARE:g} of the target to statistics: they get {MIN_STAT_SHARE:g} of it, "
            f"and the expected error is ~{100 * rms:.2g} %, not {100 * rel_err:.3g} %"
        )
    where = "near phi_c " if scene.near else ""
    if scene.trend:
        reasons["rel_err"] = (
            f"stopping target divided by {best.honesty:.3g}: {where}the {100 * scene.quantile:g}th percentile "
            f"of how far a stated error undercounts the seed scatter, at this run's {best.config.n} x "
            f"{best.strain50:.3g} particle-strains"
        )
    else:
        reasons["rel_err"] = (
            f"stopping target divided by {best.honesty:.3g}: "
            f"{where}a run's stated error undercounts the seed scatter by that"
        )
    return b, sb


def _strain_limits(scene: _Scene, ctl0: RunControl, best: _Candidate, reasons: dict[str, str]) -> tuple[float, float]:
    """The strain cap and the least strain, with why in ``reasons``.  The cap (CAP_FACTOR x the
    90th-percentile prediction, within CAP_BOUNDS) stops a run the noise table misjudged; the least
    strain is the median prediction, because the sequential rule otherwise accepts the first stretch
    whose error estimate happens to dip low.  A warning if the median is beyond the cap."""
    if "max_strain" in scene.fixed:
        cap = ctl0.max_strain
        reasons["max_strain"] = "given"
    else:
        cap = min(max(CAP_FACTOR * best.strain90, CAP_BOUNDS[0]), CAP_BOUNDS[1])
        reasons["max_strain"] = (
            f"{CAP_FACTOR:g} x the 90th-percentile strain predicted from the {NOISE_NEIGHBOURS} nearest campaign runs"
        )
    if best.strain50 > cap:
        reasons["warning"] = (
            f"the measured noise predicts ~{best.strain50:.3g} strains for this target, beyond the cap: "
            "expect converged=False, or ask for a looser target"
        )
    if "min_strain" in scene.fixed:
        least = ctl0.min_strain
        reasons["min_strain"] = "given"
    else:  # no stopping before the predicted strain: an early dip of the error estimate is luck
        least = best.strain50
        reasons["min_strain"] = "the median strain the noise table predicts for this target"
    return cap, min(least, cap)


def plan(
    config: ShearConfig,
    rel_err: float = 0.02,
    *,
    fixed: Iterable[str] = (),
    control: RunControl | None = None,
    tables: Mapping[str, Any] | None = None,
) -> AutoPlan:
    """The cheapest settings for ``config``'s state point that meet ``rel_err`` (RMS, bias included).

    ``fixed`` names knobs (:data:`KNOB_NAMES`) the caller set: they keep ``config``'s /
    ``control``'s values.  ``control`` supplies chunk and wall caps (and any fixed strain knob).
    If no measured setting leaves MIN_STAT_SHARE of the target to statistics, the plan is refused
    (:class:`InvalidParameterError` on ``rel_err``) unless a knob the caller gave carries the
    measured bias: then the least-biased setting runs and its reasons say the target is missed
    (:func:`_choose`).
    """
    fixed = _check_args(rel_err, fixed)
    ctl0 = control if control is not None else RunControl()
    scene = _scene(config, fixed, ctl0, load_tables() if tables is None else tables)
    reasons: dict[str, str] = {}
    dt_values = [x for x in DT_CANDIDATES if DT_RANGE[0] <= x <= DT_RANGE[1]]
    dts = _knob_values(scene, "dt_over_tc", dt_values, "time-step", reasons)
    ns = [int(n) for n in _knob_values(scene, "n", N_CANDIDATES, "finite-size", reasons)]
    cands = [c for n in ns for dt in dts if (c := _predict(scene, n, dt, rel_err)) is not None]
    best, floored = _choose(scene, cands, rel_err)
    b, sb = _plan_reasons(scene, best, floored, rel_err, reasons)
    cap, least = _strain_limits(scene, ctl0, best, reasons)
    ctl = dataclasses.replace(ctl0, rel_err=best.run_target, max_strain=cap, min_strain=least)
    return AutoPlan(
        config=best.config,
        control=ctl,
        regime=scene.regime,
        near_phi_c=scene.near,
        target=float(rel_err),
        stat_target=best.run_target,
        honesty=best.honesty,
        bias=b,
        bias_err=sb,
        strain=best.strain50,
        cpu_s=best.cost,
        reasons=reasons,
    )
