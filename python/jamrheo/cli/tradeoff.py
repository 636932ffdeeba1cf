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
    p.add_argument("--regimes", help="comma-separated regime names (default: all six)")
    p.add_argument("--knobs", help="comma-separated knobs: dt_over_tc,n,rel_err,skin (default: all)")
    p.add_argument("--seeds", type=int, default=4, help="seeds per knob value (default 4)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--obs", default="p", choices=("p", "tau", "eta", "z"), help="observable of the chart")
    p.add_argument("--out", help="report: folder for the chart and the table")
    p.add_argument("--json", action="store_true", help="report: print JSON")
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
        if args.action == "run":
            from ..sweep import run_sweep

            pts = t.plan(st["points"], st["knobs"], seeds=st["seeds"], base=st["base"], strain=st["strain"])
            rows = run_sweep(pts, args.catalog, workers=args.workers)
            print(f"{len(rows)} runs recorded in {args.catalog} ({len(pts)} in the study)", file=sys.stderr)
            return EXIT_OK
        from ..catalog import Catalog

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
