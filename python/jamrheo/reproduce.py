"""The reproduction of Chialvo, Sun & Sundaresan (2012): its sweep, resumable over days.

``python -m jamrheo.reproduce --full [--workers 2] [--stage A]`` runs the
paper's state points (stages below, cheapest first) into the catalog
``bench/results/reproduction/runs.sqlite`` and writes every finished point as
a record ``bench/results/reproduction/points/<key>.json.gz`` (the result with
its series).  The records are what the repository keeps: they are small,
written once, and a fresh checkout rebuilds the catalog from them before it
runs anything, so the sweep resumes across machines and sessions.
``--save-inflight`` keeps the checkpoints of the points running at that
moment in ``bench/results/reproduction/inflight/``; the next ``--full`` puts
them back, so a long point resumes instead of starting over.

Stages (N = 2000, Hookean, e = 0.7 unless said; phi on a grid with spacing
0.005 within 0.02 of the paper's phi_c(mu), coarser outside, from 0.45 to
phi_c + 0.05):

* ``A``: mu = 0.5, 0, 0.1, 0.3, 1.0 at gamma_hat = 1e-1 ... 1e-3;
* ``B``: the same at 3.2e-4 and 1e-4 (strain caps 10 and 6);
* ``C``: finite size, N = 1000 and 4000 at mu = 0.5 and 0 near phi_c;
* ``D``: e = 0.5 and 0.9 at mu = 0, 0.1, 0.5 near phi_c, gamma_hat = 1e-4;
* ``E``: Hertzian contacts at mu = 0.5;
* ``F``: gamma_hat = 3.2e-5 near phi_c (strain cap 4), mu = 0.5, 0.1, 0, for Figs. 3-4;
* ``G``: A and B's points whose run stopped before 5 strains, again with the start-up floor
  (:func:`remeasured`); their new records supersede the old in every table.

Stages A-F keep the run control they were begun with (the MSER cut alone, least strain 2), so
the points already run keep their keys.

``--quick`` runs a small grid end to end (sweep, fit, phi_c, plots) in a
temporary folder in a few minutes; the test suite runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .catalog import Catalog
from .config import DEFAULT_DISCARD_STRAIN, DEFAULT_MIN_STRAIN, LEGACY_DISCARD_STRAIN, RunControl
from .sweep import Point, grid, run_sweep, work_folder
from .sweep.records import import_records, restore_inflight, save_inflight, write_record

__all__ = ["PAPER_PHI_C", "phi_grid", "stages", "import_records", "write_record", "main"]

#: Table I of the paper.
PAPER_PHI_C = {0.0: 0.636, 0.1: 0.613, 0.3: 0.596, 0.5: 0.587, 1.0: 0.581}
ROOT = Path("bench/results/reproduction")
HIGH_RATES = (1e-1, 3.2e-2, 1e-2, 3.2e-3, 1e-3)
#: Beside the records: the checkpoints of points that were running when they were saved.
INFLIGHT = "inflight"


def phi_grid(
    phi_c: float, *, fine: float = 0.005, near: float = 0.02, low: float = 0.45, above: float = 0.05
) -> list[float]:
    """Volume fractions resolving phi_c: ``fine`` spacing within ``near`` of it, coarser outside."""
    out = {round(phi_c + k * fine, 4) for k in range(-int(near / fine), int(near / fine) + 1)}
    x = low
    while x < phi_c - near - 1e-9:
        out.add(round(x, 4))
        x += 0.05 if x < phi_c - 0.1 else 0.03
    out.update({round(phi_c + near + 0.015, 4), round(phi_c + above, 4)})
    return sorted(out)


def _near(phi_c: float, half: float = 0.015, step: float = 0.005) -> list[float]:
    return [round(phi_c + k * step, 4) for k in range(-int(half / step), int(half / step) + 1)]


def stages() -> dict[str, list[Point]]:
    """The reproduction's points, stage by stage."""
    # Begun before RunControl.discard_strain existed: its records cut by MSER alone (legacy 0), so
    # the keys of the points already run stay theirs.  What that leaves in the means, per regime:
    # docs/reproduction.md ("The start-up tail").
    ctl = {"rel_err": 0.02, "min_strain": 2.0, "discard_strain": LEGACY_DISCARD_STRAIN}
    mus = (0.5, 0.0, 0.1, 0.3, 1.0)
    a: list[Point] = []
    b: list[Point] = []
    for mu in mus:
        phis = phi_grid(PAPER_PHI_C[mu])
        a += grid(phis, HIGH_RATES, mu=mu, n=2000, control=RunControl(max_strain=20.0, **ctl))
        b += grid(phis, [3.2e-4], mu=mu, n=2000, control=RunControl(max_strain=10.0, **ctl))
        b += grid(phis, [1e-4], mu=mu, n=2000, control=RunControl(max_strain=6.0, **ctl))
    c: list[Point] = []
    for mu in (0.5, 0.0):
        near = [round(PAPER_PHI_C[mu] + d, 4) for d in (-0.03, -0.01, 0.0, 0.01, 0.03)]
        c += grid(near, [1e-3, 1e-4], mu=mu, n=[1000, 4000], control=RunControl(max_strain=10.0, **ctl))
    d: list[Point] = []
    for mu in (0.0, 0.1, 0.5):
        d += grid(
            _near(PAPER_PHI_C[mu]), [1e-4], mu=mu, e=[0.5, 0.9], n=2000, control=RunControl(max_strain=6.0, **ctl)
        )
    e = grid(
        phi_grid(PAPER_PHI_C[0.5]),
        [1e-2, 1e-3, 1e-4],
        mu=0.5,
        contact="hertz",
        n=2000,
        control=RunControl(max_strain=10.0, **ctl),
    )
    f: list[Point] = []
    for mu in (0.5, 0.1, 0.0):
        f += grid(_near(PAPER_PHI_C[mu]), [3.2e-5], mu=mu, n=2000, control=RunControl(max_strain=4.0, **ctl))
    return {"A": a, "B": b, "C": c, "D": d, "E": e, "F": f}


#: Every stage, in the order a full run takes them (G is built from the records of A and B).
STAGE_NAMES = "ABCDEFG"
#: Stage G re-runs, with the start-up floor, the A/B points whose record stopped before this strain.
REMEASURE_BELOW = 5.0


def remeasured(done_strain: Mapping[str, float], base: Mapping[str, list[Point]]) -> list[Point]:
    """Stage G: stages A and B's points whose legacy run (MSER cut alone) stopped before
    :data:`REMEASURE_BELOW` strains, again with the default start-up floor and least strain (the
    same seed, so the same trajectory, measured over a later window).  Below gamma_hat 1e-3 only the
    inertial points (phi < phi_c - 0.02): there alone the campaign's own long runs show a tail the
    MSER cut keeps (docs/reproduction.md, "The start-up tail"), and the dense ones cost hours.

    ``done_strain`` maps the keys of done points to the strain they ran."""
    out = []
    for p in [*base["A"], *base["B"]]:
        strain = done_strain.get(p.key)
        if strain is None or strain >= REMEASURE_BELOW:
            continue
        c = p.config
        if c.rate < 1e-3 and c.phi >= PAPER_PHI_C[c.mu] - 0.02:
            continue
        ctl = dataclasses.replace(p.control, discard_strain=DEFAULT_DISCARD_STRAIN, min_strain=DEFAULT_MIN_STRAIN)
        out.append(Point(c, ctl))
    return out


def run_full(root: Path, stage_names: Iterable[str], workers: int) -> None:
    root.mkdir(parents=True, exist_ok=True)
    db = root / "runs.sqlite"
    records = root / "points"
    with Catalog(db, create=True) as cat:
        n = import_records(records, cat) if records.exists() else 0
    if n:
        print(f"imported {n} recorded points into {db}", file=sys.stderr)
    back = restore_inflight(root / INFLIGHT, work_folder(db), records)
    if back:
        print(f"resuming {len(back)} point(s) from their saved checkpoints", file=sys.stderr)
    all_stages = stages()
    if "G" in stage_names:
        with Catalog(db) as cat:
            cols = cat.columns("done")
        all_stages["G"] = remeasured(dict(zip(cols["key"], cols["strain"], strict=True)), all_stages)
    pts = [p for s in stage_names for p in all_stages[s]]
    reader = Catalog(db)

    def on_row(row: dict[str, Any]) -> None:
        if row["status"] == "done":
            write_record(records, row["key"], reader)
        print(
            f"[{row['status']}] phi={row['phi']} rate={row['rate']:g} mu={row['mu']} n={row['n']} "
            f"p={row['p']:.4g} strain={row['strain']:.3g} cpu={row['cpu_s'] or 0:.0f}s",
            file=sys.stderr,
            flush=True,
        )

    try:
        run_sweep(pts, db, workers=workers, on_row=on_row)
    finally:
        reader.close()


def run_quick(folder: Path) -> dict[str, Any]:
    """A small reproduction end to end: sweep, fit, phi_c, plots (minutes)."""
    from .analysis import fitting, phic, plots, table

    pts = grid(
        [0.52, 0.56, 0.58, 0.60, 0.62],
        [1e-2, 1e-3],
        mu=0.5,
        n=250,
        control=RunControl(rel_err=0.1, max_strain=3.0, min_strain=1.0),
    )
    db = folder / "quick.sqlite"
    run_sweep(pts, db, workers=2)
    t = table.load(db)
    try:
        fit: Any = fitting.fit(t)
        params = fit.model_params()
    except fitting.FitError as err:  # a small grid may not pin every constant: say so, go on
        fit, params = err, None
    pc = phic.compare(t)
    figs = plots.plot_all(t, folder / "figures", params=params)
    return {"points": len(t.phi), "fit": fit, "phic": pc, "figures": figs}


def _fit_notes(fit: Any) -> str:
    """What a fit determined, in its own words (or why it failed)."""
    if isinstance(fit, Exception):
        return str(fit)
    notes = fit.to_dict().get("notes") or []
    return "; ".join(notes) if notes else "every constant determined"


def _report(root: Path, figures: Path) -> int:
    from . import report

    db = root / "runs.sqlite"
    if not db.exists():  # a fresh checkout: the records are the data
        with Catalog(db, create=True) as cat:
            import_records(root / "points", cat)
    models = [Path("bench/results/model_fit.json"), Path("bench/results/model_fit_collapse.json")]
    rep = report.build(root, figures, models)
    print(report.markdown(rep))
    print(f"wrote {root / 'report.json'}, {root / 'report.md'} and figures in {figures}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m jamrheo.reproduce", description=__doc__.split("\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--full", action="store_true", help="the real sweep (resumable)")
    mode.add_argument("--quick", action="store_true", help="a small grid end to end, in a temporary folder")
    mode.add_argument(
        "--save-inflight",
        action="store_true",
        help="keep the checkpoints of the points running now beside the records (the next --full resumes them)",
    )
    mode.add_argument(
        "--report", action="store_true", help="Tables I-II and Figs. 1-8 from what has finished (jamrheo.report)"
    )
    ap.add_argument("--figures", default="docs/figures/reproduction", help="where --report draws its figures")
    ap.add_argument("--stage", default=STAGE_NAMES, help="stages to run, e.g. AB (default: all, in order)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--root", default=str(ROOT), help="where the catalog and the records live")
    args = ap.parse_args(argv)
    if args.quick:
        with tempfile.TemporaryDirectory() as tmp:
            out = run_quick(Path(tmp))
            print(
                f"quick reproduction: {out['points']} points, {len(out['figures'])} figures\n"
                f"fit: {_fit_notes(out['fit'])}\nphi_c: {out['phic']}",
                file=sys.stderr,
            )
        return 0
    if args.report:
        return _report(Path(args.root), Path(args.figures))
    if args.save_inflight:
        root = Path(args.root)
        saved = save_inflight(work_folder(root / "runs.sqlite"), root / INFLIGHT, root / "points")
        print(f"saved {len(saved)} running point(s) in {root / INFLIGHT}", file=sys.stderr)
        return 0
    bad = set(args.stage) - set(STAGE_NAMES)
    if bad:
        print(f"error: invalid parameter `stage` = {args.stage!r}: unknown stage(s) {sorted(bad)}", file=sys.stderr)
        return 2
    run_full(Path(args.root), list(args.stage), args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
