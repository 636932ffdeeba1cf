"""``python -m jamrheo``: the ``jamrheo`` command line."""

from __future__ import annotations

import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line is still importing
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
