"""``jamrheo tradeoff run|report``: speed against accuracy (:mod:`jamrheo.tradeoff`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from .common import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    p = sub.add_parser(
        "tradeoff",
        help="speed against accuracy: run a study, or report one",
        description="`run`: the runs of a study (every knob value at every regime point, several "
        "seeds) into a sweep catalog, resumable. `report`: the bias of p, tau, eta and Z against "
        "the reference value of each knob, with its cost, as a table and a chart.",
    )
    p.add_argument("action", choices=("run", "report"))
    p.add_argument("catalog", help="the study's catalog (.sqlite)")
    p.add_argument("--quick", action="store_true", help="the small study (one point, two dt, N = 250)")
    p.add_argument("--regimes", help="comma-separated regime names (default: all)")
    p.add_argument("--knobs", help="comma-separated knobs: dt_over_tc,n,rel_err,skin (default: all)")
    p.add_argument("--seeds", type=int, default=4, help="seeds per knob value (default 4)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--obs", default="p", choices=("p", "tau", "eta", "z"), help="observable of the chart")
    p.add_argument("--out", help="report: folder for the chart and the table")
    p.add_argument("--json", action="store_true", help="report: print JSON")
    p.add_argument(
        "--records",
        help="a folder of point records (one .json.gz a done run): imported into the catalog first, "
        "and `run` writes one for every run it finishes, so a study survives without its catalog",
    )
    p.set_defaults(func=_cmd)


def _study(args: argparse.Namespace) -> dict[str, Any]:
    from .. import tradeoff as t

    if args.quick:
        q = t.QUICK
        return {
            "points": q["points"],
            "knobs": q["knobs"],
            "reference": q["reference"],
            "base": q["base"],
            "strain": q["strain"],
            "seeds": q["seeds"],
        }
    points = dict(t.REGIME_POINTS)
    if args.regimes:
        want = [x.strip() for x in args.regimes.split(",")]
        bad = [w for w in want if w not in points]
        if bad:
            raise ValueError(f"invalid parameter `regimes` = {bad[0]!r}: one of {', '.join(points)}")
        points = {k: points[k] for k in want}
    knobs = dict(t.KNOBS)
    if args.knobs:
        want = [x.strip() for x in args.knobs.split(",")]
        bad = [w for w in want if w not in knobs]
        if bad:
            raise ValueError(f"invalid parameter `knobs` = {bad[0]!r}: one of {', '.join(knobs)}")
        knobs = {k: knobs[k] for k in want}
    if args.seeds < 2:
        raise ValueError(f"invalid parameter `seeds` = {args.seeds}: at least 2 (bias needs a seed scatter)")
    return {
        "points": points,
        "knobs": knobs,
        "reference": t.REFERENCE,
        "base": t.BASE,
        "strain": t.FIXED_STRAIN,
        "seeds": args.seeds,
    }


def _cmd(args: argparse.Namespace) -> int:
    from .. import JamrheoError
    from .. import tradeoff as t

    try:
        st = _study(args)
        from ..catalog import Catalog

        records = Path(args.records) if args.records else None
        if records is not None:
            from ..sweep.records import import_records

            if not records.is_dir() and not (args.action == "run" and records.parent.is_dir()):
                raise ValueError(f"invalid parameter `records` = {args.records!r}: folder does not exist")
            if not Path(args.catalog).parent.is_dir():
                raise ValueError(f"invalid parameter `catalog` = {args.catalog!r}: folder does not exist")
            if records.is_dir():
                with Catalog(args.catalog, create=True) as cat:
                    n = import_records(records, cat)
                if n:
                    print(f"imported {n} recorded runs into {args.catalog}", file=sys.stderr)
        if args.action == "run":
            from ..sweep import run_sweep

            pts = t.plan(st["points"], st["knobs"], seeds=st["seeds"], base=st["base"], strain=st["strain"])
            on_row = None
            if records is not None:
                from ..sweep.records import write_record

                reader = Catalog(args.catalog, create=True)

                def on_row(row: dict[str, Any]) -> None:
                    if row["status"] == "done":
                        write_record(records, row["key"], reader)

            try:
                rows = run_sweep(pts, args.catalog, workers=args.workers, on_row=on_row)
            finally:
                if records is not None:
                    reader.close()
            print(f"{len(rows)} runs recorded in {args.catalog} ({len(pts)} in the study)", file=sys.stderr)
            return EXIT_OK

        with Catalog(args.catalog) as cat:
            done = cat.rows("done")
        rows = t.analyse(done, st["points"], st["knobs"], reference=st["reference"], base=st["base"])
        if not rows:
            print(f"error: {args.catalog}: no finished runs of this study yet", file=sys.stderr)
            return EXIT_USAGE
        if args.out:
            out = Path(args.out)
            if not out.is_dir():
                raise ValueError(f"invalid parameter `out` = {args.out!r}: folder does not exist")
            t.plot(rows, out / f"tradeoff_{args.obs}.png", obs=args.obs)
            (out / "tradeoff.txt").write_text(t.table_text(rows) + "\n", encoding="utf-8")
            (out / "tradeoff.json").write_text(json.dumps([r.to_dict() for r in rows], indent=1), encoding="utf-8")
        if args.json:
            print_json([r.to_dict() for r in rows])
        else:
            print(t.table_text(rows))
        return EXIT_OK
    except (ValueError, JamrheoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted; rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
