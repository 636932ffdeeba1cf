"""``python -m jamrheo``: the ``jamrheo`` command line."""

from __future__ import annotations

import sys

from . import _exit_if_ctrl_c

try:
    from .cli import main
except (KeyboardInterrupt, ImportError) as stop:  # Ctrl-C while the command line is still importing
    _exit_if_ctrl_c(stop)
    raise

sys.exit(main())
