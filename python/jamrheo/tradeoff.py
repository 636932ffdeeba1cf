"""Speed against accuracy: the systematic error of p, tau, eta and Z against cost, knob by knob.

For a state point in each regime (:data:`REGIME_POINTS`) and each knob that trades cost for
accuracy (:data:`KNOBS`: the time step, the number of spheres, the stopping target, the
neighbour skin), a plan runs every value of the knob with the others at the paper's settings,
``seeds`` times, and compares the seed means with the most accurate value's (the reference).

Bias and noise are kept apart: a knob value's bias is the difference of two seed means, and
its uncertainty comes from the seed-to-seed scatter of both (not from one run's block error,
which near jamming undercounts it).  A bias is *resolved* when it exceeds twice its
uncertainty; otherwise the report gives the bound it puts on the bias instead.  Cost is the
median CPU seconds of a run.  Runs go through the sweep catalog, so a tradeoff study resumes
like any sweep.

``jamrheo tradeoff run`` plans and runs; ``jamrheo tradeoff report`` makes the table, the
Pareto fronts and the chart (error against CPU seconds, a panel per regime).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import DEFAULT_DISCARD_STRAIN, DEFAULT_MIN_STRAIN, LEGACY_DISCARD_STRAIN, RunControl, ShearConfig
from .sweep import Point

__all__ = ["REGIME_POINTS", "KNOBS", "REFERENCE", "plan", "Row", "analyse", "pareto", "plot", "QUICK"]

#: One state point per regime (Hookean, e = 0.7); the mu = 0 points are shifted by the
#: difference of the paper's phi_c (0.636 - 0.587).
REGIME_POINTS: dict[str, dict[str, float]] = {
    "mu0.5 inertial": {"phi": 0.50, "rate": 1e-3, "mu": 0.5},
    "mu0.5 near phi_c": {"phi": 0.587, "rate": 1e-3, "mu": 0.5},
    "mu0.5 quasi-static": {"phi": 0.62, "rate": 1e-4, "mu": 0.5},
    "mu0 inertial": {"phi": 0.549, "rate": 1e-3, "mu": 0.0},
    "mu0 near phi_c": {"phi": 0.636, "rate": 1e-3, "mu": 0.0},
    "mu0 quasi-static": {"phi": 0.669, "rate": 1e-4, "mu": 0.0},
    # Near phi_c at a tenth of the cost per strain: the time-step bias there, which 4 seeds at
    # 1e-3 leave at +-8 %, resolved with 8 seeds (an extra point, not one of the six).
    "mu0.5 near phi_c 1e-2": {"phi": 0.59, "rate": 1e-2, "mu": 0.5},
    # Deep in the quasi-static regime at a tenth of the cost per strain of 1e-4 (p_QS ~ 9 p_Int
    # by the paper's model): the time-step bias of dense flow (an extra point).
    "mu0.5 quasi-static 1e-3": {"phi": 0.64, "rate": 1e-3, "mu": 0.5},
}
#: Knob values, from the cheapest to the most accurate (the last is the reference).
KNOBS: dict[str, tuple[float, ...]] = {
    "dt_over_tc": (1 / 10, 1 / 20, 1 / 50, 1 / 100, 1 / 200),
    "n": (250, 500, 1000, 2000, 4000, 8000, 16000),
    "rel_err": (0.1, 0.05, 0.02, 0.01),
    "skin": (0.05, 0.1, 0.2, 0.4),
}
#: The value each knob is compared against (the most accurate one; skin changes cost only,
#: so its reference is the default).
REFERENCE = {"dt_over_tc": 1 / 200, "n": 16000, "rel_err": 0.01, "skin": 0.1}
#: Settings of every run besides the knob: the paper's (N = 2000, dt = t_c/50) and a fixed
#: strain, so that runs differ in the knob alone.
BASE = {"n": 2000, "dt_over_tc": 1 / 50, "skin": 0.1}
FIXED_STRAIN = 10.0
OBSERVABLES = ("p", "tau", "eta", "z")
#: A small study for the test suite and a first look (minutes).
QUICK = {
    "points": {"mu0.5 inertial": {"phi": 0.50, "rate": 1e-2, "mu": 0.5}},
    "knobs": {"dt_over_tc": (1 / 10, 1 / 50)},
    "reference": {"dt_over_tc": 1 / 50},
    "base": {"n": 250, "dt_over_tc": 1 / 50, "skin": 0.1},
    "strain": 3.0,
    "seeds": 2,
}


def plan(
    points: Mapping[str, Mapping[str, float]] | None = None,
    knobs: Mapping[str, Sequence[float]] | None = None,
    *,
    seeds: int = 4,
    base: Mapping[str, Any] | None = None,
    strain: float = FIXED_STRAIN,
) -> list[Point]:
    """The runs of a study: every knob value at every regime point, ``seeds`` times.

    Runs of the ``rel_err`` knob stop by the stopping rule (strain cap 4x ``strain``); all
    others run a fixed ``strain``.
    """
    points = REGIME_POINTS if points is None else points
    knobs = KNOBS if knobs is None else knobs
    base = BASE if base is None else base
    out: list[Point] = []
    for state in points.values():
        for knob, values in knobs.items():
            for v in values:
                for seed in range(1, seeds + 1):
                    cfg = {**base, **state, "seed": seed}
                    if knob == "rel_err":
                        # the default stopping rule, as a user gets it
                        ctl = RunControl(rel_err=float(v), max_strain=4 * strain)
                    else:
                        cfg[knob] = int(v) if knob == "n" else float(v)
                        # fixed-length runs keep the MSER cut alone (their records predate the floor;
                        # a common cut leaves every knob value the same start-up tail)
                        ctl = RunControl(
                            rel_err=0.5, max_strain=strain, min_strain=strain, discard_strain=LEGACY_DISCARD_STRAIN
                        )
                    out.append(Point(ShearConfig(**cfg), ctl))
    # the same run may serve several knobs (the base values); a sweep runs each key once
    seen: set[str] = set()
    return [p for p in out if not (p.key in seen or seen.add(p.key))]


@dataclass(frozen=True)
class Row:
    """One knob value at one regime point: its cost and its bias against the reference."""

    regime: str
    knob: str
    value: float
    reference: float
    seeds: int
    cpu_s: float
    #: Relative bias (value's seed mean / reference's - 1) and its one-sigma uncertainty.
    bias: dict[str, float]
    bias_err: dict[str, float]
    #: |bias| > 2 sigma.
    resolved: dict[str, bool]
    #: Median strain the runs took (what a stopping target costs in strain).
    strain: float = math.nan
    #: True when the study's reference value has no runs yet and the bias is against the measured
    #: value nearest to it (a study part-way through: the bias relative to that value, provisional).
    provisional: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _field(row: Mapping[str, Any], knob: str) -> float:
    if knob == "rel_err":
        return float(row["rel_err"])
    return float(row[knob])


def _seed_mean(vals: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(vals, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return math.nan, math.nan
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else math.nan


def _matches(row: Mapping[str, Any], state: Mapping[str, float]) -> bool:
    return all(math.isclose(float(row[k]), float(v), rel_tol=1e-9) for k, v in state.items())


def _runs_at(rows: Sequence[Mapping[str, Any]], knob: str, v: float, others: Mapping[str, Any]) -> list[Any]:
    """The runs of ``knob`` = ``v`` with every other knob at its base value."""
    sel = [
        r
        for r in rows
        if math.isclose(_field(r, knob), v, rel_tol=1e-9)
        and all(math.isclose(float(r[k]), float(x), rel_tol=1e-9) for k, x in others.items())
    ]
    if knob == "rel_err":  # stopped by the rule: today's (least strain, start-up floor); older runs are another rule
        rule = (DEFAULT_MIN_STRAIN, DEFAULT_DISCARD_STRAIN)
        return [
            r
            for r in sel
            if r["max_strain"] != r["min_strain"]
            and (float(r["min_strain"]), float(r.get("discard_strain") or 0.0)) == rule
        ]
    return [r for r in sel if r["max_strain"] == r["min_strain"]]


def analyse(
    rows: Iterable[Mapping[str, Any]],
    points: Mapping[str, Mapping[str, float]] | None = None,
    knobs: Mapping[str, Sequence[float]] | None = None,
    *,
    reference: Mapping[str, float] | None = None,
    base: Mapping[str, Any] | None = None,
) -> list[Row]:
    """Bias and cost per (regime, knob, value) from done catalog rows (``Catalog.rows()``).

    A knob's runs are those with every other knob at its base value.  Where the reference value
    has no runs yet (a study still running) the bias is taken against the value with two or more
    seeds nearest to it in ratio, and the rows say so (``Row.provisional``).
    """
    points = REGIME_POINTS if points is None else points
    knobs = KNOBS if knobs is None else knobs
    reference = REFERENCE if reference is None else reference
    base = BASE if base is None else base
    rows = [dict(r) for r in rows]
    for r in rows:
        if r.get("eta") is None or not math.isfinite(r.get("eta") or math.nan):
            r["eta"] = r["tau"] / r["p"] if r.get("p") else math.nan
    out: list[Row] = []
    for regime, state in points.items():
        mine = [r for r in rows if _matches(r, state)]
        for knob, values in knobs.items():
            others = {k: v for k, v in base.items() if k != knob}

            ref_value, provisional = float(reference[knob]), False
            ref_runs = _runs_at(mine, knob, ref_value, others)
            if not ref_runs:
                measured = [float(v) for v in values if len(_runs_at(mine, knob, v, others)) >= 2]
                if not measured:
                    continue
                ref_value = min(measured, key=lambda v: abs(math.log(v / reference[knob])))
                ref_runs, provisional = _runs_at(mine, knob, ref_value, others), True
            ref = {o: _seed_mean([r[o] for r in ref_runs]) for o in OBSERVABLES}
            for v in values:
                runs = _runs_at(mine, knob, v, others)
                if not runs:
                    continue
                bias, err, res = {}, {}, {}
                for o in OBSERVABLES:
                    m, se = _seed_mean([r[o] for r in runs])
                    m0, se0 = ref[o]
                    if math.isclose(v, ref_value, rel_tol=1e-9):
                        bias[o], err[o] = 0.0, 0.0
                    else:
                        bias[o] = m / m0 - 1.0
                        err[o] = math.hypot(se / m0, m * se0 / m0**2)
                    res[o] = bool(err[o] > 0 and abs(bias[o]) > 2 * err[o])
                cpu = float(np.median([r["cpu_s"] for r in runs if r.get("cpu_s") is not None] or [math.nan]))
                strain = float(np.median([r["strain"] for r in runs if r.get("strain") is not None] or [math.nan]))
                out.append(Row(regime, knob, float(v), ref_value, len(runs), cpu, bias, err, res, strain, provisional))
    return out


def pareto(costs: Sequence[float], errors: Sequence[float]) -> list[int]:
    """Indices of the points no other point beats in both cost and error, cheapest first."""
    order = sorted(
        (i for i in range(len(costs)) if math.isfinite(costs[i]) and math.isfinite(errors[i])),
        key=lambda i: (costs[i], errors[i]),
    )
    front, best = [], math.inf
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return front


def error_of(row: Row, obs: str = "p") -> float:
    """The error a knob value stands for: its |bias|, or where unresolved the 2-sigma bound."""
    b, e = abs(row.bias[obs]), row.bias_err[obs]
    return b if row.resolved[obs] else max(b, 2 * e) if math.isfinite(e) else b


def table_text(rows: Sequence[Row]) -> str:
    """A plain-text table of the study."""
    lines = [
        f"{'regime':20s} {'knob':11s} {'value':>9s} {'seeds':>5s} {'strain':>6s} {'cpu s':>8s}  "
        + "  ".join(f"{'bias ' + o:>16s}" for o in OBSERVABLES)
    ]
    for r in rows:
        cells = []
        for o in OBSERVABLES:
            b, e = r.bias[o], r.bias_err[o]
            mark = "*" if r.resolved[o] else " "
            cells.append(f"{100 * b:+7.2f}±{100 * e:5.2f}%{mark}" if math.isfinite(b) else f"{'n/a':>16s}")
        ref = " (ref)" if math.isclose(r.value, r.reference, rel_tol=1e-9) else ""
        ref += " (provisional ref)" if ref and r.provisional else ""
        lines.append(
            f"{r.regime:20s} {r.knob:11s} {r.value:9.4g} {r.seeds:5d} {r.strain:6.3g} {r.cpu_s:8.3g}  "
            + "  ".join(cells)
            + ref
        )
    lines.append("* resolved: |bias| > 2 sigma (sigma from the seed-to-seed scatter of both means)")
    if any(r.provisional for r in rows):
        lines.append(
            "provisional ref: the study's reference value has no runs yet; biases are against the nearest "
            "measured value, not a converged one"
        )
    return "\n".join(lines)


def plot(rows: Sequence[Row], path: str | Path, obs: str = "p") -> Path:
    """Error of ``obs`` against CPU seconds, a panel per regime, each knob a series, Pareto front marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    regimes = list(dict.fromkeys(r.regime for r in rows))
    ncol = min(3, max(1, len(regimes)))
    nrow = math.ceil(len(regimes) / ncol)
    fig = Figure(figsize=(4.2 * ncol, 3.4 * nrow))
    FigureCanvasAgg(fig)
    markers = dict(zip(KNOBS, "osD^", strict=False))
    for k, regime in enumerate(regimes):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        mine = [r for r in rows if r.regime == regime and not math.isclose(r.value, r.reference, rel_tol=1e-9)]
        for knob in dict.fromkeys(r.knob for r in mine):
            sel = [r for r in mine if r.knob == knob]
            x = [r.cpu_s for r in sel]
            y = [max(error_of(r, obs), 1e-5) for r in sel]
            filled = [r.resolved[obs] for r in sel]
            ax.scatter(
                x,
                y,
                marker=markers.get(knob, "o"),
                label=knob,
                facecolors=["C0" if f else "none" for f in filled],
                edgecolors="C0"
                if knob == "dt_over_tc"
                else "C1"
                if knob == "n"
                else "C2"
                if knob == "rel_err"
                else "C3",
            )
            for r, xi, yi in zip(sel, x, y, strict=True):
                ax.annotate(f"{r.value:.3g}", (xi, yi), fontsize=6, xytext=(2, 2), textcoords="offset points")
        front = pareto([r.cpu_s for r in mine], [error_of(r, obs) for r in mine])
        if front:
            ax.plot(
                [mine[i].cpu_s for i in front],
                [max(error_of(mine[i], obs), 1e-5) for i in front],
                "k--",
                lw=0.8,
                label="Pareto front",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU seconds per run")
        ax.set_ylabel(f"|relative bias of {obs}| (open: 2-sigma bound)")
        ax.set_title(regime, fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
