"""``python -m jamrheo.cli``: the same as ``python -m jamrheo``."""

from __future__ import annotations

import sys

from . import main

sys.exit(main())
