"""What every subcommand of the ``jamrheo`` command line shares: exit codes and JSON output."""

from __future__ import annotations

import json
from typing import Any

from .._json import json_safe

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED", "print_json"]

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
