"""jamrheo: DEM rheology of dense granular matter under homogeneous simple shear.

The engine (``dem-core``, Rust) runs soft frictional spheres in a Lees-Edwards
box as in Chialvo, Sun & Sundaresan, PRE 85, 021305 (2012); this package wraps
it (:class:`Simulation`), drives one state point to a measured steady state
(:func:`shear`; ``config``, ``run``, ``stats``, ``homogeneity``), runs grids of them
into a CSV (``sweep``) and analyses such tables (:mod:`jamrheo.analysis`: ``table``,
``model``, ``fitting``, ``phic``, ``regimes``, ``collapse``, ``plots``). The two halves
meet only at the results table. The command line is :mod:`jamrheo.cli`.

Exceptions (all raised by the engine are a :class:`JamrheoError`)::

    Exception
    └── JamrheoError
        ├── InvalidParameterError (also ValueError)  .parameter .value .reason
        ├── InvalidStateError     (also ValueError)  .parameter .reason
        ├── SimulationError                          .step .cause
        ├── CheckpointError
        ├── JamrheoIOError        (also OSError)
        └── EnginePanicError      (a bug in the engine; the Simulation is unusable)

Warnings emitted by :func:`shear` derive from :class:`JamrheoWarning` (a
``UserWarning``): :class:`OverlapWarning`, :class:`NotSteadyWarning`,
:class:`InhomogeneousWarning`, :class:`IntermittentWarning`.
"""

from __future__ import annotations

import os as _os
import sys as _sys


def _cli_start_up() -> bool:
    """Is this the ``jamrheo`` command starting (``jamrheo ...`` or ``python -m jamrheo``)?"""
    prog = _os.path.basename(_sys.argv[0]) if _sys.argv else ""
    return prog in ("jamrheo", "-m")


def _caused_by_ctrl_c(exc: BaseException) -> bool:
    """Did Ctrl-C cause this? Some C extensions (scipy's pocketfft) turn it into an ImportError."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _exit_if_ctrl_c(exc: BaseException) -> None:
    """Exit as interrupted (130, no traceback) if Ctrl-C caused ``exc``; else return (the caller re-raises)."""
    if _caused_by_ctrl_c(exc):
        print("interrupted", file=_sys.stderr)
        raise SystemExit(130) from None


try:
    from ._core import (
        CheckpointError,
        EnginePanicError,
        InvalidParameterError,
        InvalidStateError,
        JamrheoError,
        JamrheoIOError,
        Simulation,
        SimulationError,
        engine_version,
    )
    from ._core import __version__ as _core_version
    from .catalog import Catalog, CatalogError
    from .config import RunControl, ShearConfig
    from .run import (
        InhomogeneousWarning,
        IntermittentWarning,
        JamrheoWarning,
        NotSteadyWarning,
        OverlapWarning,
        Progress,
        ShearResult,
        shear,
    )
except (KeyboardInterrupt, ImportError) as _stop:
    # Ctrl-C while the command line imports numpy and scipy: exit as interrupted, without a traceback.
    if _cli_start_up():
        _exit_if_ctrl_c(_stop)
    raise

#: Version of the package (the wheel's version, compiled into the extension).
__version__: str = _core_version

__all__ = [
    "__version__",
    "engine_version",
    "Simulation",
    "ShearConfig",
    "ShearResult",
    "Progress",
    "shear",
    "RunControl",
    "Catalog",
    "CatalogError",
    "JamrheoError",
    "InvalidParameterError",
    "InvalidStateError",
    "SimulationError",
    "CheckpointError",
    "JamrheoIOError",
    "EnginePanicError",
    "JamrheoWarning",
    "OverlapWarning",
    "NotSteadyWarning",
    "InhomogeneousWarning",
    "IntermittentWarning",
]
