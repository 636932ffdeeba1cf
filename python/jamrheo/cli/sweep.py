"""``jamrheo sweep``: a grid of state points into a resumable CSV (:mod:`jamrheo.sweep`)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from .common import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = ["register"]


def _floats(name: str, text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"invalid parameter `{name}` = {text!r}: expected comma-separated numbers") from None
    if not vals:
        raise ValueError(f"invalid parameter `{name}` = {text!r}: no values")
    return vals


def register(sub: Any) -> None:
    """Add ``sweep`` to an ``argparse`` subparsers object."""
    p = sub.add_parser(
        "sweep",
        help="run a grid of state points into a CSV (resumable)",
        description="Run jamrheo.shear at every (phi, rate, mu, e, contact) of the grid; "
        "each finished point is appended to --out at once, and points already "
        "in --out are skipped, so an interrupted sweep resumes where it stopped.",
    )
    p.add_argument("--phi", required=True, help="volume fractions, comma-separated")
    p.add_argument("--rate", required=True, help="shear rates, comma-separated")
    p.add_argument("--mu", default="0.5", help="friction coefficients (default 0.5)")
    p.add_argument("--e", default="0.7", help="restitution coefficients (default 0.7)")
    p.add_argument("--contact", default="hooke", help="contact laws, comma-separated: hooke,hertz")
    p.add_argument("--n", type=int, default=2000, help="spheres per run (default 2000)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rel-err", dest="rel_err", type=float, default=0.02, help="target relative error of p and tau")
    p.add_argument("--strain", type=float, help="strain cap per point (default: shear()'s)")
    p.add_argument("--workers", type=int, default=1, help="points run in parallel, one process each")
    p.add_argument("--out", required=True, help="CSV file (appended to)")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .. import JamrheoError, sweep

    try:
        pts = sweep.grid(
            _floats("phi", args.phi),
            _floats("rate", args.rate),
            mu=_floats("mu", args.mu),
            e=_floats("e", args.e),
            contact=[c.strip() for c in args.contact.split(",")],
            n=args.n,
            seed=args.seed,
        )
        kw: dict[str, Any] = {"rel_err": args.rel_err}
        if args.strain is not None:
            kw["max_strain"] = args.strain
        done = [0]

        def report(row: dict[str, Any]) -> None:
            done[0] += 1
            print(
                f"[{done[0]}] phi={row['phi']} rate={row['rate']} mu={row['mu']}: p={row['p']:.4g} "
                f"tau={row['tau']:.4g} strain={row['strain']:.3g} {row['wall_s']:.1f}s",
                file=sys.stderr,
            )

        rows = sweep.run_sweep(pts, args.out, workers=args.workers, on_row=report, **kw)
    except (ValueError, JamrheoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted; finished points are in the CSV, rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"{len(rows)} points written to {args.out}", file=sys.stderr)
    return EXIT_OK
