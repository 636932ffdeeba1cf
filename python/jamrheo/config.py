"""One state point of a shear run: every engine parameter with the paper's defaults.

:class:`ShearConfig` is a frozen dataclass validated on construction.  The
domain checks are the engine's own (``_core.validate_config`` runs dem-core's
``SimConfig::validate`` and derives the contact constants), so Python and Rust
cannot disagree about what is valid; a bad value raises
:class:`~jamrheo.InvalidParameterError` whose ``.parameter`` is the field name
used here.  Two fields are named after the paper rather than the engine:

==============  ===================  =========================================
ShearConfig     engine (SimConfig)   meaning
==============  ===================  =========================================
``rate``        ``shear_rate``       imposed shear rate d v_x / d z
``e``           ``restitution``      normal coefficient of restitution
==============  ===================  =========================================

Units: with the defaults d = rho_s = k_n = 1, so the dimensionless shear rate
``gamma_hat = rate d / sqrt(k_n / (rho_s d))`` equals ``rate``.

The box-size check (the box must be at least 3 cutoffs wide, i.e. roughly
``n >= 60`` at phi = 0.6) needs the particles and happens when the
:class:`~jamrheo.Simulation` is built; it raises the same error class with
``parameter == "n"``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from . import _core
from ._core import InvalidParameterError

__all__ = ["ShearConfig", "RunControl", "ENGINE_NAMES", "invalid_parameter"]

#: ShearConfig field -> engine keyword, where they differ.
ENGINE_NAMES: dict[str, str] = {"rate": "shear_rate", "e": "restitution"}
_FIELD_NAMES: dict[str, str] = {v: k for k, v in ENGINE_NAMES.items()}

#: The paper's restitution coefficient, used when neither e nor gamma_n is given.
DEFAULT_RESTITUTION = 0.7


def invalid_parameter(parameter: str, value: Any, reason: str) -> InvalidParameterError:
    """An :class:`InvalidParameterError` worded like the engine's own."""
    err = InvalidParameterError(f"invalid parameter `{parameter}` = {value}: {reason}")
    err.parameter = parameter
    err.value = str(value)
    err.reason = reason
    return err


def _renamed(err: InvalidParameterError) -> InvalidParameterError:
    """The engine's error with the parameter spelled as a ShearConfig field."""
    name = _FIELD_NAMES.get(err.parameter, err.parameter)
    if name == err.parameter:
        return err
    return invalid_parameter(name, err.value, err.reason)


@dataclass(frozen=True)
class ShearConfig:
    """Parameters of one sheared state point (defaults: the paper's scene, Sec. II).

    ``e`` and ``gamma_n`` are two ways to set the normal damping; give at most
    one.  With neither, ``e = 0.7``.  ``sample_interval = None`` lets
    :func:`jamrheo.shear` choose about 200 samples per unit strain.  ``None`` for any
    other field means its default (as for the engine's keywords), and the default is what
    the field then holds; numpy scalars are stored as the Python numbers they stand for.
    """

    #: Number of spheres (paper: about 2000).
    n: int = 2000
    #: Solid volume fraction.
    phi: float = 0.60
    #: Interparticle friction coefficient.
    mu: float = 0.5
    #: Imposed shear rate (= gamma_hat with d = rho_s = k_n = 1).  A negative rate shears
    #: the other way: the same p, tau of the opposite sign (tau follows the rate's sign),
    #: and gamma_hat = |rate|.
    rate: float = 1e-3
    #: Normal force law: "hooke" (linear) or "hertz".
    contact: Literal["hooke", "hertz"] = "hooke"
    #: Normal restitution coefficient in (0, 1]; None when gamma_n is given.
    e: float | None = None
    #: Normal damping per unit effective mass, instead of e.
    gamma_n: float | None = None
    #: Tangential to normal stiffness (paper: 2/7).
    kt_over_kn: float = 2.0 / 7.0
    #: Tangential damping (paper: 0).
    gamma_t: float = 0.0
    #: Normal stiffness k_n.
    kn: float = 1.0
    #: Mean diameter d.
    diameter: float = 1.0
    #: Solid density rho_s.
    density: float = 1.0
    #: Relative half-width of the uniform diameter distribution (0 = monodisperse).
    polydispersity: float = 0.0
    #: Time step as a fraction of the binary collision time (paper: 1/50).
    dt_over_tc: float = 1.0 / 50.0
    #: Verlet skin, fraction of d.
    skin: float = 0.1
    #: Hertz only: overlap delta/d of the reference collision defining t_c and e.
    hertz_ref_overlap: float = 0.01
    #: Steps between samples; None = about 200 samples per unit strain.
    sample_interval: int | None = None
    #: A run stops with SimulationError when an overlap exceeds this fraction of d.
    max_overlap: float = 0.3
    #: Seed of the random initial packing.
    seed: int = 1
    #: Worker threads (0 = all cores); never changes the answer.
    threads: int = 1
    #: Drop the tensile part of the normal force (Eq. 1 and the paper do not clamp).
    clamp_normal_force: bool = False
    #: Derived contact constants (t_c, dt, gamma_n, ...), filled in by validation.
    material: Mapping[str, Any] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if not f.init:
                continue
            v = getattr(self, f.name)
            if v is None and f.default is not None and f.default is not dataclasses.MISSING:
                # None means "the default", as for the engine's keywords; record the value used.
                object.__setattr__(self, f.name, f.default)
            elif isinstance(v, np.generic):
                # numpy scalars as the Python numbers they stand for (JSON, catalogs, equality)
                object.__setattr__(self, f.name, v.item())
        if self.e is None and self.gamma_n is None:
            object.__setattr__(self, "e", DEFAULT_RESTITUTION)
        elif self.e is not None and self.gamma_n is not None:
            raise invalid_parameter("gamma_n", self.gamma_n, f"give either e (here {self.e}) or gamma_n, not both")
        if isinstance(self.contact, str):
            object.__setattr__(self, "contact", self.contact.lower())
        try:
            material = _core.validate_config(**self.engine_kwargs())
        except InvalidParameterError as err:
            raise _renamed(err) from None
        object.__setattr__(self, "material", material)

    # ----- conversions -----------------------------------------------------

    def engine_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :class:`jamrheo.Simulation`."""
        out = {}
        for f in dataclasses.fields(self):
            if f.init:
                out[ENGINE_NAMES.get(f.name, f.name)] = getattr(self, f.name)
        return out

    def to_dict(self) -> dict[str, Any]:
        """Every field (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ShearConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise TypeError."""
        return cls(**d)

    def replace(self, **changes: Any) -> ShearConfig:
        """A copy with some fields changed.  Setting ``gamma_n`` alone clears ``e``
        (and vice versa), so switching the damping form needs one keyword."""
        if "gamma_n" in changes and changes["gamma_n"] is not None and "e" not in changes:
            changes["e"] = None
        if "e" in changes and changes["e"] is not None and "gamma_n" not in changes:
            changes["gamma_n"] = None
        unknown = set(changes) - {f.name for f in dataclasses.fields(self) if f.init}
        if unknown:
            raise TypeError(f"ShearConfig has no parameter(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    # ----- derived quantities ---------------------------------------------

    @property
    def dt(self) -> float:
        """Time step."""
        return float(self.material["dt"])

    @property
    def t_c(self) -> float:
        """Binary collision time."""
        return float(self.material["t_c"])

    @property
    def gamma_hat(self) -> float:
        """Dimensionless shear rate ``rate d / sqrt(k_n / (rho_s d))`` (paper Sec. III)."""
        return abs(self.rate) * self.diameter / math.sqrt(self.kn / (self.density * self.diameter))

    def steps_per_strain(self) -> float:
        """Time steps per unit shear strain at this rate (inf at rate 0)."""
        return math.inf if self.rate == 0 else 1.0 / (abs(self.rate) * self.dt)


#: Defaults of the run control (see :class:`RunControl`).
DEFAULT_REL_ERR = 0.02
DEFAULT_MAX_STRAIN = 20.0
DEFAULT_MIN_STRAIN = 5.0
DEFAULT_CHUNK_STRAIN = 0.5
#: Start-up strain every run discards, whatever MSER finds (see :class:`RunControl`).
DEFAULT_DISCARD_STRAIN = 2.0
#: What ``discard_strain`` meant before it existed (MSER alone): a run control
#: written without the field means this, and a point's key leaves it out at this value.
LEGACY_DISCARD_STRAIN = 0.0


def _finite_positive(name: str, x: Any) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x) or x <= 0:
        raise invalid_parameter(name, x, "must be a positive finite number")
    return float(x)


@dataclass(frozen=True)
class RunControl:
    """How long :func:`jamrheo.shear` runs a state point: its stopping rule and caps.

    A run stops once ``strain >= min_strain`` and the relative standard errors
    of p and tau are both ``<= rel_err``, or at ``max_strain``, or (checked
    between chunks) at ``max_wall_s`` seconds.  Convergence is assessed every
    ``chunk_strain``.  Together with the :class:`ShearConfig` this fixes a
    run's answer (a wall cap only through where it stops), so a sweep counts
    it as part of a point's identity.

    The steady part starts at the later of MSER-5's transient cut and
    ``discard_strain`` (at most half the run): after a start from rest the
    stress of an inertial flow overshoots by 5-10 % and relaxes over 1-2
    strains, a tail MSER cannot tell from noise in one run (it cuts at
    0.4-0.8 strains), which read p 3-4 % high in runs stopped at 2.5 strains
    (docs/tradeoff.md, "The start-up tail").  ``0`` leaves the cut to MSER alone.
    """

    rel_err: float = DEFAULT_REL_ERR
    max_strain: float = DEFAULT_MAX_STRAIN
    min_strain: float = DEFAULT_MIN_STRAIN
    chunk_strain: float = DEFAULT_CHUNK_STRAIN
    max_wall_s: float | None = None
    discard_strain: float = DEFAULT_DISCARD_STRAIN

    def __post_init__(self) -> None:
        r = self.rel_err
        if isinstance(r, bool) or not isinstance(r, numbers.Real) or not 0 < r < 1:
            raise invalid_parameter("rel_err", r, "must lie in (0, 1)")
        object.__setattr__(self, "rel_err", float(r))
        for name in ("max_strain", "min_strain", "chunk_strain"):
            object.__setattr__(self, name, _finite_positive(name, getattr(self, name)))
        if self.max_wall_s is not None:
            object.__setattr__(self, "max_wall_s", _finite_positive("max_wall_s", self.max_wall_s))
        x = self.discard_strain
        if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x) or x < 0:
            raise invalid_parameter("discard_strain", x, "must be a finite strain >= 0")
        object.__setattr__(self, "discard_strain", float(x))

    @classmethod
    def of(cls, **kw: Any) -> RunControl:
        """A RunControl from keywords where ``None`` means the default."""
        return cls(**{k: v for k, v in kw.items() if v is not None})

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunControl:
        """Inverse of :meth:`to_dict`; unknown keys raise TypeError.

        A dict without ``discard_strain`` was written before the field existed
        and means :data:`LEGACY_DISCARD_STRAIN`."""
        return cls(**{"discard_strain": LEGACY_DISCARD_STRAIN, **d})
