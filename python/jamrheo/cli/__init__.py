"""The ``jamrheo`` command line.

``jamrheo run``       shear one state point to steady state (:func:`jamrheo.shear`)
``jamrheo sweep``     a grid of state points into a resumable CSV (:mod:`jamrheo.sweep`)
``jamrheo tradeoff``  speed against accuracy (:mod:`jamrheo.tradeoff`)
``jamrheo version``   package and engine versions
``jamrheo model|fit|regimes|plot|phic``   analysis of tables (:mod:`jamrheo.analysis`)

One module per group of subcommands (``run``, ``sweep``, ``analysis``), each with
``register(subparsers)``; ``common`` holds what they share.

Exit codes (:mod:`jamrheo.cli.common`): 0 success; 1 the run failed (blew up,
engine error); 2 bad arguments or data (argparse's own message, or one line
naming the parameter: ``error: invalid parameter `phi` = 0.9: must lie in
(0, 0.74)`` from ``run`` and ``sweep``, ``jamrheo fit: tau: ...`` from the
analysis subcommands); 130 interrupted.
Progress goes to stderr, only when stderr is a terminal or with
``--progress``; warnings are printed to stderr as ``warning: ...`` lines and
listed under ``"warnings"`` in the JSON output.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from . import analysis, run, sweep, tradeoff
from .common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = ["main", "build_parser"]


def _cmd_version(args: argparse.Namespace) -> int:
    from .. import __version__, engine_version

    if args.json:
        print(json.dumps({"jamrheo": __version__, "dem_core": engine_version()}))
    else:
        print(f"jamrheo {__version__} (dem-core {engine_version()})")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="jamrheo",
        description="DEM rheology of sheared soft frictional spheres "
        "(Chialvo, Sun & Sundaresan, PRE 85, 021305, 2012).",
    )
    parser.add_argument("--version", action="version", version=f"jamrheo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="command")
    run.register(sub)
    sweep.register(sub)
    v = sub.add_parser("version", help="package and engine versions")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=_cmd_version)
    analysis.register(sub)
    tradeoff.register(sub)
    return parser


def _negative_values(argv: Sequence[str]) -> list[str]:
    """``--phi -inf`` as ``--phi=-inf``: argparse takes a token like ``-inf`` or
    ``-1e-2`` for an option, so join a negative number to the long option before it."""
    out: list[str] = []
    for tok in argv:
        prev = out[-1] if out else ""
        if tok.startswith("-") and prev.startswith("--") and "=" not in prev and prev != "--":
            try:
                float(tok)
            except ValueError:
                pass
            else:
                out[-1] = f"{prev}={tok}"
                continue
        out.append(tok)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jamrheo`` script; returns the exit code."""
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(_negative_values(sys.argv[1:] if argv is None else list(argv)))
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
            return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
        if getattr(args, "func", None) is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        return int(args.func(args))
    except KeyboardInterrupt:  # Ctrl-C outside a command's own handling (start-up, imports)
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader went away (`jamrheo ... | head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush does not fail too
        return EXIT_FAILED
