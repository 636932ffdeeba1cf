"""Sweeps over state points (phi, shear rate, mu, e, contact model).

A sweep is a list of :class:`ShearConfig` overrides, run one :func:`jamrheo.shear`
each, written to a CSV row by row as results arrive, so an interrupted sweep
loses at most the points in flight and ``resume=True`` skips what is already in
the file. Points run in separate processes (``workers``), each single-threaded:
for a grid of state points that is the cheapest parallelism there is, and a
run's answer never depends on it.

The CSV carries the columns :mod:`jamrheo.table` reads (``phi, rate, mu, p, tau,
p_err, tau_err, z, p_std``) plus the rest of the measurement, so the analysis
(``jamrheo fit``, ``regimes``, ``phic``, ``plot``) works on it directly.
"""
from __future__ import annotations

import csv
import itertools
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from .config import ShearConfig, invalid_parameter

#: CSV columns, in order. ``p_std`` is the temporal standard deviation of p.
COLUMNS = (
    "phi", "rate", "mu", "e", "contact", "n", "seed",
    "p", "p_err", "tau", "tau_err", "eta", "eta_err", "z", "z_err", "p_std", "sigma_p_over_p",
    "inertial_number", "mean_overlap", "max_overlap", "ke_fluct",
    "strain", "transient_strain", "steps", "wall_s", "particle_steps_per_s",
    "converged", "banding_index", "clustering_index", "q6", "warnings",
)

#: Columns that identify a state point (for resuming).
KEY = ("phi", "rate", "mu", "e", "contact", "n", "seed")


def grid(phi: Iterable[float], rate: Iterable[float], *, mu: Iterable[float] = (0.5,),
         e: Iterable[float] = (0.7,), contact: Iterable[str] = ("hooke",),
         **common: Any) -> list[dict[str, Any]]:
    """Cartesian product of the axes as a list of :func:`shear` keyword sets.

    ``common`` (any :class:`ShearConfig` field, e.g. ``n=500``) goes into every
    point. Points are ordered cheapest first within each (mu, e, contact):
    high rates before low ones, since a strain costs 1/rate steps.
    """
    pts = []
    for c, m, ee, r, ph in itertools.product(contact, mu, e, sorted(rate, reverse=True), phi):
        pts.append({**common, "phi": float(ph), "rate": float(r), "mu": float(m),
                    "e": float(ee), "contact": str(c)})
    if not pts:
        raise invalid_parameter("grid", "empty", "every axis needs at least one value")
    return pts


def _key_of(cfg: ShearConfig) -> tuple[str, ...]:
    return tuple(_fmt(v) for v in (cfg.phi, cfg.rate, cfg.mu, _e_of(cfg), cfg.contact, cfg.n, cfg.seed))


def _e_of(cfg: ShearConfig) -> float:
    return math.nan if cfg.e is None else float(cfg.e)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def row_of(res: Any) -> dict[str, Any]:
    """One CSV row from a :class:`jamrheo.ShearResult`."""
    cfg = res.config
    return {
        "phi": cfg.phi, "rate": cfg.rate, "mu": cfg.mu, "e": _e_of(cfg), "contact": cfg.contact,
        "n": cfg.n, "seed": cfg.seed,
        "p": res.p, "p_err": res.p_err, "tau": res.tau, "tau_err": res.tau_err,
        "eta": res.eta, "eta_err": res.eta_err, "z": res.z, "z_err": res.z_err,
        "p_std": res.sigma_p_over_p * res.p, "sigma_p_over_p": res.sigma_p_over_p,
        "inertial_number": res.inertial_number, "mean_overlap": res.mean_overlap,
        "max_overlap": res.max_overlap, "ke_fluct": res.ke_fluct,
        "strain": res.strain, "transient_strain": res.transient_strain, "steps": res.steps,
        "wall_s": res.wall_s, "particle_steps_per_s": res.particle_steps_per_s,
        "converged": int(bool(res.converged)), "banding_index": res.banding_index,
        "clustering_index": res.clustering_index, "q6": res.q6,
        "warnings": " | ".join(res.warnings),
    }


def _run_one(kw: Mapping[str, Any], shear_kw: Mapping[str, Any]) -> dict[str, Any]:
    # Imported here so worker processes start clean; warnings stay in the
    # result (res.warnings) and do not escalate in the worker.
    import warnings

    from .run import shear

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = shear(**shear_kw, **kw)
    return row_of(res)


def done_keys(path: Path) -> set[tuple[str, ...]]:
    """Keys of the state points already in a sweep CSV."""
    if not path.exists():
        return set()
    with path.open(newline="") as fh:
        return {tuple(row[k] for k in KEY) for row in csv.DictReader(fh)}


def run_sweep(points: Sequence[Mapping[str, Any]], out: str | Path, *, workers: int = 1,
              resume: bool = True, on_row: Callable[[dict[str, Any]], None] | None = None,
              **shear_kw: Any) -> list[dict[str, Any]]:
    """Run every point, appending a CSV row per finished point to ``out``.

    ``shear_kw`` (``rel_err``, ``max_strain``, ...) go to every :func:`shear`.
    Returns the rows of this call. A point that fails (e.g. it blows up) is
    recorded with NaN results and its error in ``warnings``; the sweep goes on.
    """
    out = Path(out)
    if not isinstance(workers, int) or workers < 1:
        raise invalid_parameter("workers", workers, "must be a positive integer")
    cfgs = [ShearConfig(**{k: v for k, v in p.items()}) for p in points]  # validate all first
    todo = list(zip(points, cfgs))
    if resume:
        have = done_keys(out)
        todo = [(p, c) for p, c in todo if _key_of(c) not in have]
    new_file = not out.exists() or out.stat().st_size == 0
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    with out.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
            fh.flush()

        def emit(row: dict[str, Any]) -> None:
            writer.writerow(row)
            fh.flush()
            os.fsync(fh.fileno())
            rows.append(row)
            if on_row is not None:
                on_row(row)

        def failed(cfg: ShearConfig, err: BaseException) -> dict[str, Any]:
            row = {k: math.nan for k in COLUMNS}
            row.update({"phi": cfg.phi, "rate": cfg.rate, "mu": cfg.mu, "e": _e_of(cfg),
                        "contact": cfg.contact, "n": cfg.n, "seed": cfg.seed, "converged": 0,
                        "warnings": f"{type(err).__name__}: {err}"})
            return row

        if workers == 1:
            for p, c in todo:
                try:
                    emit(_run_one(p, shear_kw))
                except (KeyboardInterrupt, SystemExit):
                    raise
                except Exception as err:  # a failed point must not lose the sweep
                    emit(failed(c, err))
        else:
            import multiprocessing

            ctx = multiprocessing.get_context("spawn")  # no fork of a rayon-using process
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futs = {pool.submit(_run_one, p, shear_kw): c for p, c in todo}
                for fut in as_completed(futs):
                    try:
                        emit(fut.result())
                    except Exception as err:
                        emit(failed(futs[fut], err))
    return rows
