"""Shared fixtures for the engine, driver and CLI tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

import jamrheo

#: A cheap frictional state: 200 spheres at phi = 0.55 (box ~5.7 d, above the
#: 3-cutoff minimum), sampled every 50 steps.
SMALL: dict[str, Any] = {"n": 200, "phi": 0.55, "shear_rate": 1e-2, "sample_interval": 50, "seed": 3}


@pytest.fixture
def make_sim() -> Callable[..., jamrheo.Simulation]:
    """``make_sim(**overrides)`` builds a small Simulation."""

    def make(**overrides: Any) -> jamrheo.Simulation:
        return jamrheo.Simulation(**{**SMALL, **overrides})

    return make
