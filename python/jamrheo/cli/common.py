"""What every subcommand of the ``jamrheo`` command line shares: exit codes and JSON output."""

from __future__ import annotations

import json
from typing import Any

from .. import config as _config
from .._json import json_safe

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED", "print_json", "add_stopping_rule"]

#: Success (a run that missed its error target but finished is a success: it warns).
EXIT_OK = 0
#: The run failed: it blew up, or the engine or the file system refused.
EXIT_FAILED = 1
#: Bad arguments or data: argparse's own message, or one line naming the parameter.
EXIT_USAGE = 2
#: Interrupted (Ctrl-C), as a shell reports SIGINT.
EXIT_INTERRUPTED = 130


def print_json(obj: Any) -> None:
    """Print ``obj`` as strict, indented JSON (non-finite numbers become null)."""
    print(json.dumps(json_safe(obj), indent=2, allow_nan=False))


def add_stopping_rule(group: Any, *, per_point: bool) -> None:
    """The stopping-rule flags that ``run`` and ``sweep`` share (one definition, so that their names and the
    defaults their help prints, taken from :class:`jamrheo.RunControl`, cannot drift apart)."""
    each = " per point" if per_point else ""
    group.add_argument(
        "--rel-err",
        dest="rel_err",
        type=float,
        help=f"target relative standard error of p and tau (default {_config.DEFAULT_REL_ERR:g})",
    )
    group.add_argument("--strain", type=float, help=f"strain cap{each} (default {_config.DEFAULT_MAX_STRAIN:g})")
    group.add_argument(
        "--min-strain",
        dest="min_strain",
        type=float,
        help=f"least strain before a run may stop (default {_config.DEFAULT_MIN_STRAIN:g})",
    )
    group.add_argument(
        "--discard-strain",
        dest="discard_strain",
        type=float,
        help=f"start-up strain always left out of the means (default {_config.DEFAULT_DISCARD_STRAIN:g}; "
        "0: the MSER cut alone)",
    )
    group.add_argument("--max-wall", dest="max_wall_s", type=float, help=f"wall-time cap{each}, seconds")
