"""``jamrheo sweep``, ``jamrheo sweep status`` and ``jamrheo export`` (:mod:`jamrheo.sweep`).

``jamrheo sweep [PLAN.toml] --out runs.sqlite``: the points of a plan, or of
the grid the flags give, into a catalog (``.sqlite``/``.db``) or a CSV file;
rerun the same command to resume.  ``jamrheo sweep status runs.sqlite`` says
how the sweep stands; ``jamrheo export runs.sqlite --out points.csv`` writes
its done points as a table (``.parquet`` with pyarrow).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, add_stopping_rule, print_json

__all__ = ["register"]

#: Grid flags: ShearConfig field -> (flag, parse one value).
_AXES = {"phi": float, "rate": float, "mu": float, "e": float, "contact": str, "n": int, "seed": int}
#: Further ShearConfig fields as single-valued flags.
_CONFIG = {
    "polydispersity": float,
    "dt_over_tc": float,
    "gamma_n": float,
    "kt_over_kn": float,
    "threads": int,
    "sample_interval": int,
}
_CONTROL = {
    "rel_err": "rel_err",
    "strain": "max_strain",
    "min_strain": "min_strain",
    "max_wall_s": "max_wall_s",
    "discard_strain": "discard_strain",
}


class _Usage(ValueError):
    pass


def _values(name: str, text: str, kind: type) -> list[Any]:
    parts = [x.strip() for x in text.split(",") if x.strip()]
    if not parts:
        raise _Usage(f"invalid parameter `{name}` = {text!r}: no values")
    try:
        return [kind(x) for x in parts]
    except ValueError:
        what = {float: "numbers", int: "integers"}.get(kind, "values")
        raise _Usage(f"invalid parameter `{name}` = {text!r}: expected comma-separated {what}") from None


def register(sub: Any) -> None:
    """Add ``sweep`` and ``export`` to an ``argparse`` subparsers object."""
    p = sub.add_parser(
        "sweep",
        help="run a plan or a grid of state points into a catalog or CSV (resumable); `sweep status FILE`",
        description="Run jamrheo.shear at every point of a plan file or of the grid the flags give. "
        "Finished points are recorded at once; rerunning the same command skips them and resumes points in "
        "flight from their checkpoints. `jamrheo sweep status FILE [--json]` reports a catalog.",
    )
    p.add_argument("args", nargs="*", metavar="PLAN", help="a TOML plan (see jamrheo.sweep.plan), or `status FILE`")
    g = p.add_argument_group("grid (without a plan; comma-separated values make axes)")
    g.add_argument("--phi", help="volume fractions")
    g.add_argument("--rate", help="shear rates")
    g.add_argument("--mu", help="friction coefficients (default 0.5)")
    g.add_argument("--e", help="restitution coefficients (default 0.7)")
    g.add_argument("--contact", help="contact laws: hooke,hertz (default hooke)")
    g.add_argument("--n", help="spheres per run (default 2000)")
    g.add_argument("--seed", help="seeds: several make replicates (default 1)")
    for name in _CONFIG:
        g.add_argument("--" + name.replace("_", "-"), dest=name, help=f"ShearConfig.{name} for every point")
    r = p.add_argument_group("run control (overrides the plan's)")
    add_stopping_rule(r, per_point=True)
    r.add_argument(
        "--auto",
        action="store_true",
        help="choose n, dt/t_c, the stopping target and the strain cap of every point for --rel-err at the "
        "least predicted cost (jamrheo run --auto; n, dt_over_tc, strain caps given or set away from their "
        "defaults are kept)",
    )
    s = p.add_argument_group("particles")
    s.add_argument("--snapshots", help="folder for extended-XYZ frames (one subfolder per point)")
    s.add_argument("--snapshot-every", dest="snapshot_every", type=float, help="strain between frames")
    x = p.add_argument_group("execution")
    x.add_argument("--out", help="catalog (.sqlite, .db) or CSV (.csv) file; its folder must exist")
    x.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    x.add_argument("--scheduler", help="a Dask scheduler, tcp://HOST:PORT, instead of local workers")
    x.add_argument("--retry-failed", dest="retry_failed", action="store_true", help="run failed points again")
    x.add_argument(
        "--checkpoint-every",
        dest="checkpoint_every_s",
        type=float,
        help="wall seconds between checkpoints of a point in flight (default 180)",
    )
    x.add_argument("--json", action="store_true", help="status: print JSON")
    prog = x.add_mutually_exclusive_group()
    prog.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="show a progress bar (default: when stderr is a terminal)",
    )
    prog.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(func=_cmd_sweep)

    e = sub.add_parser(
        "export",
        help="a catalog's done points as CSV or Parquet",
        description="Write the done points of a sweep catalog as a table: .csv (the columns "
        "of a CSV sweep) or .parquet (needs pyarrow).",
    )
    e.add_argument("catalog", help="the catalog (.sqlite, .db)")
    e.add_argument("--out", required=True, help="points.csv or points.parquet")
    e.add_argument("--all", action="store_true", help="every point, not only the done ones")
    e.set_defaults(func=_cmd_export)


def _points(args: argparse.Namespace) -> list[Any]:
    from ..sweep import Snapshots, grid
    from ..sweep.plan import load_plan

    flags = {k: getattr(args, k) for k in (*_AXES, *_CONFIG) if getattr(args, k) is not None}
    if args.args:
        if len(args.args) != 1:
            raise _Usage(f"invalid parameter `plan` = {' '.join(args.args)!r}: give one plan file")
        if flags:
            raise _Usage(f"invalid parameter `{sorted(flags)[0]}`: give a plan file or grid flags, not both")
        pts = load_plan(args.args[0])
    else:
        for need in ("phi", "rate"):
            if need not in flags:
                raise _Usage(f"invalid parameter `{need}`: required without a plan file")
        axes = {k: _values(k, flags.pop(k), kind) for k, kind in _AXES.items() if k in flags}
        common = {k: _values(k, v, _CONFIG[k])[0] for k, v in flags.items()}
        axes.setdefault("n", [2000])
        pts = grid(**axes, **common)
    if (args.snapshots is None) != (args.snapshot_every is None):
        raise _Usage("invalid parameter `snapshot_every`: give --snapshots and --snapshot-every together")
    if args.snapshots is not None:
        from pathlib import Path

        snap = Snapshots(str(Path(args.snapshots).resolve()), args.snapshot_every)
        pts = [type(p)(p.config, p.control, snap) for p in pts]
    return pts


class _Bar:
    """A tqdm bar over predicted core-seconds, so its ETA is the cost model's, scaled by the speed seen."""

    def __init__(self, out: str) -> None:
        self.out = out
        self.bar: Any = None
        self.model: Any = None
        self.cost: dict[str, float] = {}
        self.done = 0
        self.total = 0

    def start(self, todo: list[Any]) -> None:
        from tqdm import tqdm

        from ..catalog import Catalog, is_catalog_path
        from ..sweep.cost import CostModel

        rows: list[dict[str, Any]] = []
        if is_catalog_path(self.out):
            with Catalog(self.out) as cat:
                rows = cat.rows("done")
        self.model = CostModel.from_rows(rows)
        self.cost = {p.key: self.model.core_s(p) for p in todo}
        self.total = len(todo)
        self.bar = tqdm(
            total=sum(self.cost.values()),
            unit="core-s",
            unit_scale=True,
            file=sys.stderr,
            dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {postfix} [{elapsed}<{remaining}]",
        )
        self.bar.set_postfix_str(f"0/{self.total} points")

    def row(self, row: dict[str, Any]) -> None:
        if self.bar is None:
            return
        self.done += 1
        self.bar.update(self.cost.get(row["key"], 0.0))
        self.bar.set_postfix_str(f"{self.done}/{self.total} points, last {row['status']}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_sweep(args: argparse.Namespace) -> int:
    if args.args and args.args[0] == "status":
        return _cmd_status(args)
    from .. import JamrheoError
    from ..sweep import DEFAULT_CHECKPOINT_EVERY_S, run_sweep

    if args.out is None:
        print("error: invalid parameter `out`: required (a .sqlite, .db or .csv file)", file=sys.stderr)
        return EXIT_USAGE
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    bar = _Bar(args.out) if show else None
    control = {v: getattr(args, k) for k, v in _CONTROL.items() if getattr(args, k) is not None}
    seen = [0]

    def report(row: dict[str, Any]) -> None:
        seen[0] += 1
        if bar is not None:
            bar.row(row)
            return
        what = f"p={row['p']:.4g} tau={row['tau']:.4g}" if row["status"] == "done" else row["error"]
        print(
            f"[{seen[0]}] {row['status']} phi={row['phi']} rate={row['rate']} mu={row['mu']} n={row['n']} "
            f"seed={row['seed']}: {what}",
            file=sys.stderr,
            flush=True,
        )

    try:
        pts = _points(args)
        if args.auto:
            pts, control = _auto_points(pts, control, n_given=args.n is not None), {}
        rows = run_sweep(
            pts,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            retry_failed=args.retry_failed,
            checkpoint_every_s=(
                DEFAULT_CHECKPOINT_EVERY_S if args.checkpoint_every_s is None else args.checkpoint_every_s
            ),
            on_row=report,
            on_start=bar.start if bar is not None else None,
            **control,
        )
    except (ValueError, JamrheoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except ImportError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"interrupted; finished points are in {args.out}, rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if bar is not None:
            bar.close()
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"{len(rows)} points recorded in {args.out} ({failed} failed)", file=sys.stderr)
    return EXIT_OK


def _auto_points(pts: list[Any], control: dict[str, Any], *, n_given: bool) -> list[Any]:
    """Every point with its auto settings (``jamrheo.auto.plan``); the run-control flags go in first."""
    import dataclasses

    from ..auto import plan
    from ..config import RunControl, ShearConfig

    cfg0, ctl0 = ShearConfig(), RunControl()
    out = []
    for p in pts:
        ctl = dataclasses.replace(p.control, **control)
        fixed = {k for k in ("n", "dt_over_tc", "skin") if getattr(p.config, k) != getattr(cfg0, k)}
        fixed |= {"n"} if n_given else set()
        fixed |= {k for k in ("max_strain", "min_strain") if getattr(ctl, k) != getattr(ctl0, k)}
        chosen = plan(p.config, ctl.rel_err, fixed=fixed, control=ctl)
        out.append(type(p)(chosen.config, chosen.control, p.snapshots))
    return out


def _cmd_status(args: argparse.Namespace) -> int:
    from ..catalog import CatalogError
    from ..sweep.status import status

    if len(args.args) != 2:
        print("error: usage: jamrheo sweep status CATALOG [--json]", file=sys.stderr)
        return EXIT_USAGE
    try:
        st = status(args.args[1])
    except CatalogError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    if args.json:
        print_json(st)
        return EXIT_OK
    c = st["counts"]
    running = "running" if st["sweep_running"] else "left in flight by a stopped sweep (rerun it to resume)"
    print(
        f"{st['catalog']}: {st['total']} points: {c['done']} done, {c['failed']} failed, "
        f"{c['running']} {running}, {c['queued']} queued"
    )
    print(
        f"core-hours: {st['core_hours_spent']:.3g} spent, about {st['core_hours_to_go']:.3g} to go "
        f"(at {st['cost_model']['particle_steps_per_core_s']:.3g} particle-steps per core-second)"
    )
    if st["slowest"]:
        print("slowest points:")
        for r in st["slowest"]:
            print(
                f"  {r['core_s']:9.1f} core-s  phi={r['phi']} rate={r['rate']:g} mu={r['mu']} e={r['e']} "
                f"{r['contact']} n={r['n']} seed={r['seed']} ({r['status']})"
            )
    for r in st["failed"]:
        print(f"  failed: phi={r['phi']} rate={r['rate']:g} mu={r['mu']}: {r['error']}")
    return EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..catalog import Catalog, CatalogError
    from ..sweep.sinks import CSV_COLUMNS

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".parquet"):
        print(f"error: invalid parameter `out` = {args.out!r}: must end in .csv or .parquet", file=sys.stderr)
        return EXIT_USAGE
    if not out.parent.is_dir():
        print(f"error: invalid parameter `out` = {args.out!r}: folder {out.parent} does not exist", file=sys.stderr)
        return EXIT_USAGE
    try:
        with Catalog(args.catalog) as cat:
            cols = cat.columns(None if args.all else "done")
    except CatalogError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    names = [c for c in CSV_COLUMNS if c in cols] + [c for c in cols if c not in CSV_COLUMNS]
    if out.suffix.lower() == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            print("error: Parquet export needs pyarrow (pip install pyarrow)", file=sys.stderr)
            return EXIT_FAILED
        pq.write_table(pa.table({k: list(cols[k]) for k in names}), out)
    else:
        import csv

        with out.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            n = len(cols["key"])
            for i in range(n):
                w.writerow([_cell(k, cols[k][i]) for k in names])
    print(f"{len(cols['key'])} points written to {out}", file=sys.stderr)
    return EXIT_OK


def _cell(name: str, v: Any) -> str:
    from ..catalog import _INT

    if isinstance(v, float):
        if v != v:
            return ""
        return str(int(v)) if name in _INT and v.is_integer() else repr(v)
    return str(v)
