"""``python -m jamrheo``: the ``jamrheo`` command line."""

from __future__ import annotations

import sys

from . import _caused_by_ctrl_c

try:
    from .cli import main
except (KeyboardInterrupt, ImportError) as stop:  # Ctrl-C while the command line is still importing
    if not _caused_by_ctrl_c(stop):
        raise
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
