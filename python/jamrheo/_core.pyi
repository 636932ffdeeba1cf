"""Type stubs of the native extension ``jamrheo._core`` (crates/dem-py)."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from typing import Any, Final, Literal, TypedDict, TypeVar

import numpy as np
import numpy.typing as npt

__version__: Final[str]
#: Every keyword accepted by ``Simulation(**config)``, in engine order.
CONFIG_KEYS: Final[list[str]]

class SchemaField(TypedDict):
    """One entry of :data:`CONFIG_SCHEMA` (dem-core's ``config::FIELDS``)."""

    name: str
    kind: Literal["int", "float", "bool", "str", "optional float"]
    default: int | float | bool | str | None
    doc: str

#: The configuration schema: every keyword with its kind, default and doc, in engine order.
CONFIG_SCHEMA: Final[list[SchemaField]]

F64 = npt.NDArray[np.float64]

class EngineConfig(TypedDict, total=False):
    """Keyword arguments of :class:`Simulation` (the fields of dem-core's SimConfig).

    ``None`` for any key means the engine default.  Give at most one of
    ``restitution`` and ``gamma_n``.
    """

    n: int
    phi: float
    polydispersity: float
    diameter: float
    density: float
    contact: Literal["hooke", "hertz"]
    kn: float
    kt_over_kn: float
    restitution: float | None
    gamma_n: float | None
    gamma_t: float
    mu: float
    shear_rate: float
    dt_over_tc: float
    skin: float
    hertz_ref_overlap: float
    sample_interval: int
    max_overlap: float
    seed: int
    threads: int
    clamp_normal_force: bool

class MaterialDict(TypedDict):
    contact: str
    kn: float
    kt: float
    gamma_n: float
    gamma_t: float
    mu: float
    t_c: float
    dt: float
    restitution: float

class Samples(TypedDict):
    """Sampled observables, one row per sample (``M`` rows)."""

    step: npt.NDArray[np.uint64]
    time: F64
    strain: F64
    p: F64
    tau: F64
    z: F64
    n_contacts: npt.NDArray[np.uint64]
    mean_overlap: F64
    max_overlap: F64
    ke_fluct: F64
    ke_rot: F64
    dissipation: F64
    power_input: F64
    #: (M, 3, 3), Eq. 3 of the paper, compression positive.
    stress: F64
    kinetic_stress: F64

class Contacts(TypedDict):
    i: npt.NDArray[np.uint32]
    j: npt.NDArray[np.uint32]
    delta: F64
    normal: F64
    history: F64

class StageTimes(TypedDict):
    neighbors: float
    forces: float
    integrate: float
    observe: float

class Simulation:
    """A sheared periodic box of soft frictional spheres (flow x, gradient z).

    Long calls (construction, ``run``, ``run_strain``, checkpoint i/o) release
    the GIL; runs advance in chunks of ~5e5 particle-steps with a signal check
    in between, so Ctrl-C raises KeyboardInterrupt with the state at a step
    boundary.  Array getters return fresh copies.
    """

    def __init__(
        self,
        *,
        n: int = ...,
        phi: float = ...,
        polydispersity: float = ...,
        diameter: float = ...,
        density: float = ...,
        contact: Literal["hooke", "hertz"] = ...,
        kn: float = ...,
        kt_over_kn: float = ...,
        restitution: float | None = ...,
        gamma_n: float | None = ...,
        gamma_t: float = ...,
        mu: float = ...,
        shear_rate: float = ...,
        dt_over_tc: float = ...,
        skin: float = ...,
        hertz_ref_overlap: float = ...,
        sample_interval: int = ...,
        max_overlap: float = ...,
        seed: int = ...,
        threads: int = ...,
        clamp_normal_force: bool = ...,
    ) -> None: ...
    @staticmethod
    def from_state(
        box: npt.ArrayLike,
        positions: npt.ArrayLike,
        velocities: npt.ArrayLike,
        spins: npt.ArrayLike,
        diameters: npt.ArrayLike,
        *,
        offset: float | None = None,
        step: int | None = None,
        strain: float | None = None,
        forces: npt.ArrayLike | None = None,
        torques: npt.ArrayLike | None = None,
        histories: Mapping[str, npt.ArrayLike] | tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike] | None = None,
        **config: Any,
    ) -> Simulation: ...
    def run(self, steps: int) -> None: ...
    def run_strain(self, strain: float) -> int: ...
    def steps_for_strain(self, strain: float) -> int: ...
    def set_shear_rate(self, rate: float) -> None: ...
    @property
    def config(self) -> EngineConfig: ...
    @property
    def material(self) -> MaterialDict: ...
    @property
    def n(self) -> int: ...
    @property
    def positions(self) -> F64: ...
    @property
    def velocities(self) -> F64: ...
    @property
    def spins(self) -> F64: ...
    @property
    def forces(self) -> F64: ...
    @property
    def torques(self) -> F64: ...
    @property
    def diameters(self) -> F64: ...
    @property
    def masses(self) -> F64: ...
    @property
    def contacts(self) -> Contacts: ...
    @property
    def histories(self) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def samples(self) -> Samples: ...
    @property
    def n_samples(self) -> int: ...
    def take_samples(self) -> Samples: ...
    @property
    def box(self) -> F64: ...
    @property
    def offset(self) -> float: ...
    @property
    def shear_rate(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def t_c(self) -> float: ...
    @property
    def step(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def strain(self) -> float: ...
    @property
    def volume_fraction(self) -> float: ...
    @property
    def stage_times(self) -> StageTimes: ...
    @property
    def neighbor_rebuilds(self) -> int: ...
    @property
    def neighbor_pairs(self) -> int: ...
    def momentum(self) -> F64: ...
    def total_energy(self) -> float: ...
    def checkpoint_bytes(self) -> bytes: ...
    @staticmethod
    def from_checkpoint_bytes(data: bytes) -> Simulation: ...
    def save_checkpoint(self, path: str | os.PathLike[str]) -> None: ...
    @classmethod
    def load_checkpoint(cls, path: str | os.PathLike[str]) -> Simulation: ...
    def __reduce__(self) -> tuple[Any, tuple[bytes]]: ...

def validate_config(**config: Any) -> MaterialDict:
    """Validate keywords exactly as ``Simulation(**config)`` does (except the
    box size) and return the derived contact constants."""

def default_config() -> EngineConfig: ...
def engine_version() -> str: ...
def _panic_for_testing(message: str) -> None: ...

_T = TypeVar("_T")

def _with_dt_refusal_lifted(f: Callable[[], _T]) -> _T:
    """Bench and test only: call ``f`` with the two time-step refusals lifted (process-wide)."""

class JamrheoError(Exception): ...

class InvalidParameterError(JamrheoError, ValueError):
    parameter: str
    value: str
    reason: str

class InvalidStateError(JamrheoError, ValueError):
    parameter: str
    reason: str

class SimulationError(JamrheoError):
    step: int
    cause: str

class CheckpointError(JamrheoError): ...
class JamrheoIOError(JamrheoError, OSError): ...
class EnginePanicError(JamrheoError): ...
