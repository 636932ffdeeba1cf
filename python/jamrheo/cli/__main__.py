"""``python -m jamrheo.cli``: the same as ``python -m jamrheo``."""

from __future__ import annotations

import sys

try:
    from . import main
except KeyboardInterrupt:  # Ctrl-C while the command line is still importing
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
