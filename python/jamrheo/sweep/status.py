"""How a sweep stands: points by status, core-hours spent and to go, the slowest points."""

from __future__ import annotations

import json
import math
import os
from typing import Any

from ..catalog import Catalog
from ..config import RunControl, ShearConfig
from .cost import CostModel
from .points import Point

__all__ = ["status"]


def status(path: str | os.PathLike[str], *, slowest: int = 5) -> dict[str, Any]:
    """A summary of the catalog at ``path`` (JSON-ready)."""
    with Catalog(path) as cat:
        rows = cat.rows(None)
        counts = cat.counts()
    done = [r for r in rows if r["status"] == "done"]
    model = CostModel.from_rows(done)
    spent = sum(r["cpu_s"] or 0.0 for r in rows if r["status"] in ("done", "failed"))
    to_go = 0.0
    for r in rows:
        if r["status"] in ("queued", "running"):
            pt = Point(ShearConfig.from_dict(json.loads(r["config"])), RunControl.from_dict(json.loads(r["control"])))
            to_go += model.core_s(pt)
    live = _sweep_is_running(path)
    slow = sorted((r for r in rows if r["cpu_s"] is not None), key=lambda r: -r["cpu_s"])[:slowest]
    return {
        "catalog": str(path),
        "counts": counts,
        # "running" rows of a catalog no sweep holds are points a killed sweep left in flight:
        # rerunning the sweep resumes them.
        "sweep_running": live,
        "total": len(rows),
        "core_hours_spent": spent / 3600.0,
        "core_hours_to_go": to_go / 3600.0,
        "cost_model": {
            "particle_steps_per_core_s": model.speed,
            "strain_fraction_of_cap": model.strain_fraction,
            "from_points": model.measured,
        },
        "slowest": [
            {
                "key": r["key"],
                "phi": r["phi"],
                "rate": r["rate"],
                "mu": r["mu"],
                "e": r["e"],
                "contact": r["contact"],
                "n": r["n"],
                "seed": r["seed"],
                "status": r["status"],
                "core_s": r["cpu_s"],
                "strain": None if r["strain"] is None or math.isnan(r["strain"]) else r["strain"],
            }
            for r in slow
        ],
        "failed": [
            {"key": r["key"], "phi": r["phi"], "rate": r["rate"], "mu": r["mu"], "error": r["error"]}
            for r in rows
            if r["status"] == "failed"
        ],
    }


def _sweep_is_running(path: str | os.PathLike[str]) -> bool:
    """Whether a sweep holds the catalog's lock now (see ``jamrheo.sweep._lock``)."""
    import fcntl
    from pathlib import Path

    lock = Path(path).with_name(Path(path).name + ".lock")
    if not lock.exists():
        return False
    fd = os.open(lock, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing releases a lock we took
    return False
