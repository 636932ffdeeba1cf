"""Strict JSON for results: non-finite numbers become null (JSON has no NaN)."""

from __future__ import annotations

import math
from typing import Any


def json_safe(x: Any) -> Any:
    """NaN/inf -> None, recursively through dicts, lists and tuples."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x
