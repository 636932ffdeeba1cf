"""Run one state point to steady state and measure it: :func:`shear`.

Procedure
---------
1. Build a :class:`~jamrheo.Simulation` from a :class:`~jamrheo.ShearConfig`
   (random packing at phi, linear streaming profile).  Unless the config fixes
   ``sample_interval``, sample about :data:`SAMPLES_PER_STRAIN` times per unit
   strain (every 154 steps at rate 1e-3, every 15 at 1e-2).
2. Shear in chunks of ``chunk_strain`` (default 0.5).  After each chunk,
   :func:`jamrheo.stats.assess` looks at the whole p(t) and tau(t) series:
   MSER-5 finds the end of the start-up transient from the data, blocking
   gives the standard errors of the steady part, and the verdict requires
   enough effective samples for those errors to be trusted.
3. Stop as soon as ``strain >= min_strain`` and the relative standard errors
   of p and tau are both <= ``rel_err`` (default 2 %) and neither p nor the
   fluctuation kinetic energy trends over the steady part
   (:func:`jamrheo.stats.drift_test`), or at ``max_strain`` (then
   :class:`NotSteadyWarning`).  So no run does more work than its answer
   needs, and a flow that keeps heating (e -> 1 without friction: no steady
   state exists) is never reported as converged: its result has
   ``steady=False`` and a reason ``"no steady state: p grows by ..."``.  A
   flow heating past the softness bound (mean overlap above
   :data:`MAX_MEAN_OVERLAP` while p grows) stops there.  One whose largest
   overlap reaches the engine's ``max_overlap`` first (e = 1, mu = 0) ends
   with the engine's :class:`~jamrheo.SimulationError`, noted "heating
   without bound", and what was measured rides on it as ``err.partial``.
4. Measure the steady part (everything after the common transient cut) and
   check the flow for density clustering and crystallisation in the final
   state (:func:`jamrheo.homogeneity.check_homogeneity`) and for shear banding
   in the velocity profiles of the last few chunk ends of the steady part: a
   band must persist over them (:func:`jamrheo.homogeneity.persistent_banding`).

Cost and default caps
---------------------
A unit of strain is 1 / (rate dt) steps (~31 000 at rate 1e-3 with the default
dt = t_c/50) and a step costs in proportion to N, so a run costs ~ N / rate per
unit strain.  The stopping rule, not the cap, normally ends a run: the paper's
default point (phi = 0.60, mu = 0.5, rate = 1e-3) meets 2 % after a strain of
about 8, and the default cap :data:`DEFAULT_MAX_STRAIN` = 20 is the backstop
for a point that never settles.  Lower rates cost proportionally more per unit
strain, so pass a smaller ``max_strain`` (or ``max_wall_s``) there.
:data:`DEFAULT_MIN_STRAIN` = 5 keeps the sequential stopping rule from
accepting an early lucky stretch, and :data:`DEFAULT_DISCARD_STRAIN` = 2 keeps
the start-up tail out of the means: together they leave at least three strains
of steady flow, where a 1.5-strain window read p 3-4 % high and scattered 3x
its stated error (docs/tradeoff.md, "The start-up tail").

Warnings
--------
All derive from :class:`JamrheoWarning` (a ``UserWarning``) and are also listed
in :attr:`ShearResult.warnings`:

* :class:`OverlapWarning` -- mean overlap delta/d above 0.07, outside the
  range where the paper trusts the soft-sphere model (Sec. II: "we ensure
  that the average overlap is small (i.e. delta/d ~ pd/k <~ 0.07)");
  ``ShearResult.too_soft`` says the same.
* :class:`NotSteadyWarning` -- the error target was not met within the cap.
* :class:`InhomogeneousWarning` -- banding, clustering or Q6 above its
  threshold in the final snapshot (see :mod:`jamrheo.homogeneity`).
* :class:`IntermittentWarning` -- sigma_p/p of the steady part at or above
  :data:`INTERMITTENT_SIGMA`: the flow switches between jammed and flowing
  episodes (next to phi_c at slow rates), so one run's mean is one draw.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import numbers
import os
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, homogeneity, runstate, stats
from ._core import CheckpointError, SimulationError
from ._json import json_safe
from .config import (
    DEFAULT_CHUNK_STRAIN,
    DEFAULT_DISCARD_STRAIN,
    DEFAULT_MAX_STRAIN,
    DEFAULT_MIN_STRAIN,
    RunControl,
    ShearConfig,
    invalid_parameter,
)

__all__ = [
    "JamrheoWarning",
    "OverlapWarning",
    "NotSteadyWarning",
    "InhomogeneousWarning",
    "Progress",
    "ShearResult",
    "shear",
    "SAMPLES_PER_STRAIN",
    "DEFAULT_MAX_STRAIN",
    "DEFAULT_DISCARD_STRAIN",
    "DEFAULT_MIN_STRAIN",
    "DEFAULT_CHUNK_STRAIN",
    "MAX_MEAN_OVERLAP",
]

#: Target number of samples per unit strain when the config does not fix it.
SAMPLES_PER_STRAIN = 200
#: Largest mean overlap delta/d the paper considers valid (Sec. II).
MAX_MEAN_OVERLAP = 0.07
#: Chunk-end snapshots whose velocity profiles the banding check averages (and compares).
HOMOGENEITY_SNAPSHOTS = 8
#: Series tested for a trend over the steady part: a flow that heats without
#: bound shows it in both (see :func:`jamrheo.stats.drift_test`).
DRIFT_KEYS = ("p", "ke_fluct")
#: sigma_p/p at or above which a run is called intermittent.  In the reproduction's 792 runs
#: 11 reach it, all within 0.01 of phi_c at 1e-4 or 3.2e-5, where seeds scatter by factors
#: and the MSER cut can take a jammed episode for the start-up; the highest of the others is
#: 0.93 (next to phi_c too), and runs farther than 0.01 from phi_c stay at or below 0.70
#: (docs/stability.md, "Near phi_c").
INTERMITTENT_SIGMA = 1.0


class JamrheoWarning(UserWarning):
    """Base class of the warnings of a shear run."""


class OverlapWarning(JamrheoWarning):
    """Mean overlap delta/d above MAX_MEAN_OVERLAP: particles too soft for the model."""


class NotSteadyWarning(JamrheoWarning):
    """No converged steady state within the strain cap."""


class InhomogeneousWarning(JamrheoWarning):
    """Shear banding, density clustering or crystallisation in the final state."""


class IntermittentWarning(JamrheoWarning):
    """sigma_p/p >= INTERMITTENT_SIGMA: jammed and flowing episodes; one run's mean is one draw."""


@dataclass(frozen=True)
class Progress:
    """Passed to the ``progress`` callback after each chunk."""

    strain: float
    max_strain: float
    steps: int
    wall_s: float
    #: Current steady-state estimates (NaN before the first assessment).
    p: float
    p_rel_err: float
    tau: float
    tau_rel_err: float
    transient_strain: float
    converged: bool

    @property
    def fraction(self) -> float:
        """Fraction of the strain cap done."""
        return min(1.0, self.strain / self.max_strain) if self.max_strain > 0 else 1.0


#: Series kept in the result (Fig. 3 of the paper: p(t) and Z(t)).
SERIES_KEYS = ("strain", "p", "tau", "z")


@dataclass(frozen=True, eq=False)
class ShearResult:
    """Steady-state measurement of one state point.

    Means are over the steady part (samples after the transient cut); each
    ``*_err`` is the blocking standard error of that mean (``eta_err`` by the
    delta method including the tau-p correlation).
    """

    config: ShearConfig
    #: Mean stress tensor (3x3, Eq. 3, compression positive) and its errors.
    stress: np.ndarray
    stress_err: np.ndarray
    p: float
    p_err: float
    tau: float
    tau_err: float
    eta: float
    eta_err: float
    #: Coordination number 2 N_c / N.
    z: float
    z_err: float
    #: I = rate d / sqrt(p / rho_s).
    inertial_number: float
    inertial_number_err: float
    #: rate d / sqrt(k_n / (rho_s d)).
    gamma_hat: float
    #: Temporal std of p over the steady part, over its mean (Fig. 3b).
    sigma_p_over_p: float
    mean_overlap: float
    mean_overlap_err: float
    #: Largest overlap delta/d seen in the steady part (the configured stop
    #: threshold is ``config.max_overlap``).
    max_overlap_seen: float
    #: Fluctuation kinetic energy per particle.
    ke_fluct: float
    ke_fluct_err: float
    #: Integrated autocorrelation times of p and tau, in units of strain.
    p_tau_int_strain: float
    tau_tau_int_strain: float
    #: Time series (strain, p, tau, z) of the whole run, transient included.
    series: Mapping[str, np.ndarray] = field(repr=False)
    #: Strain at which the steady part starts (transient cut, from the data).
    transient_strain: float
    #: Samples in the steady part.
    n_steady: int
    converged: bool
    #: Why the error target was not met (empty when converged).
    reasons: tuple[str, ...]
    #: Total strain, steps and wall time of the run.
    strain: float
    steps: int
    wall_s: float
    #: CPU seconds of the process (all threads) over every session of the run.
    cpu_s: float
    particle_steps_per_s: float
    sample_interval: int
    stage_times: Mapping[str, float]
    neighbor_rebuilds: int
    #: Homogeneity: banding, the index of the mean velocity profile over the last
    #: HOMOGENEITY_SNAPSHOTS chunk ends of the steady part (the warning also needs the band to
    #: persist over them); the rest from the final state.
    banding_index: float
    clustering_index: float
    q6: float
    q6_local: float
    homogeneous: bool
    #: Messages of every warning emitted.
    warnings: tuple[str, ...]
    engine_version: str
    #: False when p or the fluctuation kinetic energy trends significantly over
    #: the steady part (no steady state in the run: the flow heats or cools);
    #: None for a record written before the test existed.
    steady: bool | None = None
    #: Fitted relative change of p and of ke_fluct per unit strain over the
    #: steady part (slope / mean), and the slopes in standard errors.
    p_drift: float = math.nan
    p_drift_z: float = math.nan
    ke_drift: float = math.nan
    ke_drift_z: float = math.nan
    #: Mean overlap above MAX_MEAN_OVERLAP: outside the paper's validity bound
    #: (an OverlapWarning was emitted).
    too_soft: bool = False
    #: With ``settings="auto"``: what was chosen, why, and the predicted bias and cost
    #: (:meth:`jamrheo.auto.AutoPlan.to_dict`); None otherwise.
    auto: Mapping[str, Any] | None = None
    #: How many times the run was resumed from a checkpoint (0: it ran in one go). Resuming
    #: never changes the answer; this says only that it happened.
    resumed: int = 0

    # ----- serialisation ---------------------------------------------------

    def summary(self) -> dict[str, Any]:
        """Flat dict of the configuration and every scalar result (no series)."""
        out: dict[str, Any] = dict(self.config.to_dict())
        for f in dataclasses.fields(self):
            if f.name in ("config", "series", "stress", "stress_err", "stage_times"):
                continue
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        out["stress"] = np.asarray(self.stress).tolist()
        out["stress_err"] = np.asarray(self.stress_err).tolist()
        out["stage_times"] = dict(self.stage_times)
        return out

    def to_dict(self) -> dict[str, Any]:
        """Everything, JSON-ready (arrays as lists, config as a dict)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "config":
                v = self.config.to_dict()
            elif f.name == "series":
                v = {k: np.asarray(a).tolist() for k, a in self.series.items()}
            elif isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, Mapping):
                v = dict(v)
            out[f.name] = v
        return out

    def to_json(self, **kwargs: Any) -> str:
        """Strict JSON text of :meth:`to_dict` (non-finite numbers as null)."""
        return json.dumps(json_safe(self.to_dict()), allow_nan=False, **kwargs)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ShearResult:
        # null stands for a non-finite number (see to_json)
        kw = {k: (math.nan if v is None else v) for k, v in d.items()}
        if "max_overlap" in kw and "max_overlap_seen" not in kw:  # written before the rename
            kw["max_overlap_seen"] = kw.pop("max_overlap")
        kw["config"] = ShearConfig.from_dict(kw["config"])
        kw["stress"] = np.asarray(kw["stress"], dtype=float)
        kw["stress_err"] = np.asarray(kw["stress_err"], dtype=float)
        kw["series"] = {
            k: np.asarray([math.nan if x is None else x for x in v], dtype=float) for k, v in kw["series"].items()
        }
        kw["reasons"] = tuple(kw["reasons"])
        kw["warnings"] = tuple(kw["warnings"])
        if "steady" in kw and isinstance(kw["steady"], float):  # null: never tested
            kw["steady"] = None
        if "too_soft" not in kw:  # written before the field: it follows from the mean overlap
            kw["too_soft"] = bool(kw["mean_overlap"] > MAX_MEAN_OVERLAP)
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> ShearResult:
        return cls.from_dict(json.loads(text))


# --------------------------------------------------------------------------
# the driver


#: Most steps a run may take: 2^53, beyond which step counts (and strains
#: computed from them) are no longer exact (the engine refuses more too).
MAX_STEPS = 2**53


def _real(x: Any) -> bool:
    """A real number as numpy users pass them (not bool)."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _check_countable(cfg: ShearConfig, ctl: RunControl) -> None:
    """Refuse a run whose strain cap needs more steps than can be counted, naming the rate."""
    steps = ctl.max_strain * cfg.steps_per_strain()
    if not steps <= MAX_STEPS:
        raise invalid_parameter(
            "rate",
            cfg.rate,
            f"too slow to shear: strain {ctl.max_strain:g} would take {steps:.3g} steps, more than 2^53 can count "
            "(raise the rate or lower --strain/max_strain)",
        )


def _destination_problem(path: Path) -> str | None:
    """Why a file cannot be written at ``path`` (None if it looks writable)."""
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        return "is a folder"
    if not parent.is_dir():
        return f"folder {str(parent)!r} does not exist"
    if path.exists() and not os.access(path, os.W_OK):
        return "file is not writable"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"folder {str(parent)!r} is not writable"
    return None


def check_writable_file(name: str, path: str | Path) -> None:
    """Refuse, before any work, a destination file that cannot be written (``name`` is the parameter)."""
    why = _destination_problem(Path(path))
    if why is not None:
        raise invalid_parameter(name, path, f"cannot write there: {why}")


def check_writable_dir(name: str, path: str | Path) -> None:
    """Refuse, before any work, a destination folder that does not exist or cannot be written."""
    p = Path(path)
    if not p.is_dir():
        raise invalid_parameter(name, path, "folder does not exist")
    if not os.access(p, os.W_OK | os.X_OK):
        raise invalid_parameter(name, path, "folder is not writable")


def _auto_interval(cfg: ShearConfig) -> int:
    return max(1, int(cfg.steps_per_strain() // SAMPLES_PER_STRAIN))


def discard_floor(strain: np.ndarray, discard: float) -> int:
    """Index of the first sample at or past ``discard`` strain from the start (``RunControl.discard_strain``;
    |strain|: a negative rate shears to negative strain); 0 for no floor."""
    return int(np.searchsorted(np.abs(strain), discard)) if discard > 0 else 0


def _assess(samples: Mapping[str, np.ndarray], rel_err: float, extra: bool, discard: float) -> stats.SteadyState:
    series = {"p": samples["p"], "tau": samples["tau"], "ke_fluct": samples["ke_fluct"]}
    floor = discard_floor(samples["strain"], discard)
    if extra:
        series.update(z=samples["z"], mean_overlap=samples["mean_overlap"])
        s = samples["stress"]
        for a in range(3):
            for b in range(3):
                series[f"s{a}{b}"] = s[:, a, b]
    return stats.assess(series, rel_err_target=rel_err, drift_keys=DRIFT_KEYS, min_start=floor)


def _runaway(v: stats.SteadyState | None, samples: Mapping[str, np.ndarray]) -> str:
    """Why a heating run should stop now ('' if it should not): p grows without a
    steady state and the mean overlap of the last tenth of the steady part is past
    the softness bound, so that whatever follows is outside the model's validity.

    (The largest overlap is no guide: at gamma_hat = 0.1 single collisions reach
    half the engine's max_overlap in flows that do settle.)
    """
    if v is None or not (v["p"].drift is not None and v["p"].drift.rising):
        return ""
    k = max(1, (samples["p"].size - v.start) // 10)
    mean_ov = float(samples["mean_overlap"][-k:].mean())
    if mean_ov > MAX_MEAN_OVERLAP:
        return f"stopped early: p still grows and the mean overlap {mean_ov:.3g} d is past the {MAX_MEAN_OVERLAP} bound"
    return ""


def shear(
    config: ShearConfig | None = None,
    *,
    rel_err: float | None = None,
    max_strain: float | None = None,
    min_strain: float | None = None,
    chunk_strain: float | None = None,
    max_wall_s: float | None = None,
    discard_strain: float | None = None,
    progress: Callable[[Progress], None] | None = None,
    checkpoint: str | Path | None = None,
    checkpoint_every_s: float | None = None,
    resume: str | Path | None = None,
    control: RunControl | None = None,
    snapshots: str | Path | None = None,
    snapshot_every: float | None = None,
    settings: str | None = None,
    **overrides: Any,
) -> ShearResult:
    """Shear one state point until p and tau are known to ``rel_err`` and measure it.

    Parameters
    ----------
    config
        The state point; ``None`` means the paper's default scene.  Keyword
        ``overrides`` (any :class:`ShearConfig` field, e.g. ``phi=0.58``)
        are applied on top.
    rel_err
        Target relative standard error of p and tau (default 2 %).
    max_strain, min_strain, chunk_strain
        Strain cap (default 20), minimum strain before stopping (default 5,
        at most the cap) and strain between two convergence checks (0.5).
    discard_strain
        Start-up strain always left out of the means (default 2; at most
        half the run); the MSER-5 cut may leave out more.  ``0`` trusts MSER
        alone, as runs did before this knob (see :class:`RunControl`).
    max_wall_s
        Optional wall-time cap (seconds, over every session of the run),
        checked between chunks.
    control
        All of the above as one :class:`RunControl` (the keywords, where
        given, override it).
    progress
        Called with a :class:`Progress` after every chunk.
    checkpoint
        If given, a run checkpoint (:mod:`jamrheo.runstate`) is written there
        at the end, when interrupted, and every ``checkpoint_every_s`` seconds
        of wall time (at a chunk end) if that is given.
    resume
        Continue the run saved in this run checkpoint.  The state point and
        the run control come from the file (giving different ones is an
        error, except ``max_wall_s`` and ``threads``); the result is bit for
        bit the one the run would have given uninterrupted.
    snapshots, snapshot_every
        Write an extended-XYZ frame (:mod:`jamrheo.snapshots`) into the
        folder ``snapshots`` at every multiple of ``snapshot_every`` strain
        (strain 0 included).  Frames never change the trajectory.
    settings
        ``"auto"``: choose N, dt / t_c, the stopping target and the strain cap so that bias plus
        statistical error meets ``rel_err`` at the least predicted cost, from measured tables
        (:mod:`jamrheo.auto`); the plan is recorded in :attr:`ShearResult.auto`.  A knob given
        as a keyword (``n=...``, ``dt_over_tc=...``, ``skin=...``, ``max_strain``, ``min_strain``) or set in
        ``config`` / ``control`` to other than its default is kept.  ``None`` or ``"paper"``:
        the given settings, the paper's by default.

    Raises :class:`~jamrheo.InvalidParameterError` for a bad parameter,
    :class:`~jamrheo.SimulationError` if the run blows up, and lets
    ``KeyboardInterrupt`` through (the checkpoint, if any, saved first).
    """
    explicit = {
        k: v
        for k, v in (
            ("rel_err", rel_err),
            ("max_strain", max_strain),
            ("min_strain", min_strain),
            ("chunk_strain", chunk_strain),
            ("max_wall_s", max_wall_s),
            ("discard_strain", discard_strain),
        )
        if v is not None
    }
    if checkpoint_every_s is not None and not (
        _real(checkpoint_every_s) and math.isfinite(checkpoint_every_s) and checkpoint_every_s >= 0
    ):
        raise invalid_parameter("checkpoint_every_s", checkpoint_every_s, "must be a finite number >= 0")
    if (snapshots is None) != (snapshot_every is None):
        raise invalid_parameter(
            "snapshot_every" if snapshots is not None else "snapshots",
            snapshot_every if snapshots is not None else snapshots,
            "give both snapshots (a folder) and snapshot_every (a strain), or neither",
        )
    if snapshots is not None:
        if not (_real(snapshot_every) and math.isfinite(snapshot_every) and snapshot_every > 0):
            raise invalid_parameter("snapshot_every", snapshot_every, "must be a positive finite strain")
        check_writable_dir("snapshots", snapshots)
    if checkpoint is not None:
        check_writable_file("checkpoint", checkpoint)
    if settings not in (None, "paper", "auto"):
        raise invalid_parameter("settings", settings, "must be 'auto' or 'paper'")
    if settings == "auto" and resume is not None:
        raise invalid_parameter("settings", settings, "a resumed run keeps its checkpoint's settings; drop settings")
    plan: Any = None
    t0, c0 = time.perf_counter(), time.process_time()
    if resume is not None:
        state, sim = runstate.load(resume)
        cfg, ctl = _resumed_point(state, config, overrides, control, explicit)
        state.resumed += 1  # threads: the checkpoint's (the count never changes the answer)
    else:
        cfg = config if config is not None else ShearConfig()
        if overrides:
            cfg = cfg.replace(**overrides)
        base = control.to_dict() if control is not None else {}
        ctl = RunControl(**{**base, **explicit})
        if cfg.rate == 0:
            raise invalid_parameter("rate", cfg.rate, "shear() needs a non-zero shear rate")
        if settings == "auto":
            from . import auto

            plan = auto.plan(cfg, ctl.rel_err, fixed=_given_knobs(config, control, overrides, explicit), control=ctl)
            cfg, ctl = plan.config, plan.control
        _check_countable(cfg, ctl)
        kwargs = cfg.engine_kwargs()
        interval = cfg.sample_interval if cfg.sample_interval is not None else _auto_interval(cfg)
        kwargs["sample_interval"] = interval
        sim = _core.Simulation(**kwargs)
        state = runstate.RunState(
            config=cfg.to_dict(),
            control=ctl.to_dict(),
            step0=sim.step,
            steps=0,
            interval=interval,
            wall_s=0.0,
            cpu_s=0.0,
        )
    if snapshots is not None and sim.steps_for_strain(snapshot_every) < 1:
        raise invalid_parameter("snapshot_every", snapshot_every, "is less than one time step of strain")
    cap = ctl.max_strain
    least = min(ctl.min_strain, cap)
    wall_cap = math.inf if ctl.max_wall_s is None else ctl.max_wall_s
    wall0, cpu0 = state.wall_s, state.cpu_s

    def clocks() -> tuple[float, float]:
        return wall0 + time.perf_counter() - t0, cpu0 + time.process_time() - c0

    def measure(steps: int, stopped: str = "") -> ShearResult:
        """What the run has measured so far (its samples and the chunk ends kept)."""
        wall, cpu = clocks()
        return _measure(
            cfg,
            sim,
            ctl.rel_err,
            steps,
            wall,
            cpu,
            state.interval,
            list(chunk_ends),
            stopped,
            discard=ctl.discard_strain,
        )

    def save() -> None:
        state.wall_s, state.cpu_s = clocks()
        runstate.save(checkpoint, state, sim)

    # Work in whole steps: a strain cap that is not a multiple of the chunk
    # must still end, and end exactly at the cap.
    cap_steps = max(1, sim.steps_for_strain(cap))
    least_steps = sim.steps_for_strain(least)
    chunk_steps = max(1, sim.steps_for_strain(ctl.chunk_strain))

    def past_least() -> bool:
        # A chunk is its strain's steps rounded down, so k chunks may fall up to k steps short of
        # the least strain's count: without the allowance a run whose least strain is a multiple
        # of the chunk would run one chunk more than it asked for.
        return state.steps + state.steps // chunk_steps >= least_steps

    chunk_ends: collections.deque[tuple[int, np.ndarray, np.ndarray]] = collections.deque(
        state.snapshots, maxlen=HOMOGENEITY_SNAPSHOTS
    )
    verdict: stats.SteadyState | None = None
    stopped = ""
    last_save = time.perf_counter()
    try:
        while state.steps < cap_steps:
            k = min(chunk_steps, cap_steps - state.steps)
            if cap_steps - state.steps - k < chunk_steps // 4:  # no sliver of a last chunk
                k = cap_steps - state.steps
            # After a resume the engine may stand inside this chunk (an
            # interrupted run saves mid-chunk): finish the same chunk.
            todo = state.steps + k - (sim.step - state.step0)
            if todo < 0:
                raise CheckpointError("run checkpoint is inconsistent: the engine is past the chunk schedule")
            try:
                if snapshots is not None:
                    _run_with_frames(sim, state, todo, snapshots, snapshot_every)
                elif todo:
                    sim.run(todo)
            except SimulationError as err:
                if verdict is not None and "p" in verdict.drifting and verdict["p"].drift.rising:
                    # e -> 1 without friction: nothing settles the heating, and the largest
                    # overlap reaches the engine's limit.  Say so, and let what was
                    # measured ride on the error (``err.partial``), never as a result.
                    err.add_note(f"before it, the flow was heating without bound: {verdict.reasons[0]}")
                    try:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            err.partial = measure(  # type: ignore[attr-defined]
                                sim.step - state.step0, "ended by the engine's overlap limit while heating"
                            )
                    except Exception:  # noqa: BLE001 -- nothing measurable: the note stands alone
                        pass
                raise
            state.steps += k
            chunk_ends.append((sim.step, sim.positions[:, 2], sim.velocities[:, 0]))
            state.snapshots = list(chunk_ends)
            samples = sim.samples
            if samples["p"].size >= 2:
                verdict = _assess(samples, ctl.rel_err, extra=False, discard=ctl.discard_strain)
            wall, _ = clocks()
            if progress is not None:
                progress(_progress(sim.strain, cap, state.steps, wall, verdict, samples))
            if verdict is not None and verdict.converged and past_least():
                break
            stopped = _runaway(verdict, samples) if past_least() else ""
            if stopped:  # heating past the model's validity: nothing to wait for
                break
            if wall >= wall_cap:
                break
            if (
                checkpoint is not None
                and checkpoint_every_s is not None
                and time.perf_counter() - last_save >= checkpoint_every_s
            ):
                save()
                last_save = time.perf_counter()
    except KeyboardInterrupt as stop:
        if checkpoint is not None:
            save()
        # What was measured so far rides on the interrupt (``stop.partial``), never as a result.
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                stop.partial = measure(state.steps)  # type: ignore[attr-defined]
        except Exception:  # noqa: BLE001 -- too little measured yet: nothing to offer
            pass
        raise
    if checkpoint is not None:
        save()
    res = measure(state.steps, stopped)
    extra: dict[str, Any] = {"resumed": state.resumed}
    if plan is not None:
        extra["auto"] = json_safe(plan.to_dict())
    return dataclasses.replace(res, **extra)


def _given_knobs(
    config: ShearConfig | None, control: RunControl | None, overrides: Mapping[str, Any], explicit: Mapping[str, Any]
) -> set[str]:
    """The knobs auto settings must keep: given as keywords, or set away from their defaults."""
    defaults, ctl_defaults = ShearConfig(), RunControl()
    given = {k for k in ("n", "dt_over_tc", "skin") if k in overrides}
    if config is not None:
        given |= {k for k in ("n", "dt_over_tc", "skin") if getattr(config, k) != getattr(defaults, k)}
    given |= {k for k in ("max_strain", "min_strain") if k in explicit}
    if control is not None:
        given |= {k for k in ("max_strain", "min_strain") if getattr(control, k) != getattr(ctl_defaults, k)}
    return given


def _run_with_frames(
    sim: _core.Simulation, state: runstate.RunState, todo: int, folder: str | Path, every: float
) -> None:
    """Advance ``todo`` steps, stopping to write a frame at each multiple of ``every`` strain."""
    from .snapshots import write_frame

    now = sim.step - state.step0
    end = now + todo
    index = max(0, int(now * abs(sim.shear_rate) * sim.dt / every) - 1)
    while True:
        at = sim.steps_for_strain(index * every)
        if at > end:
            break
        if at >= now:
            if at > now:
                sim.run(at - now)
                now = at
            write_frame(folder, index, sim)
        index += 1
    if end > now:
        sim.run(end - now)


def _resumed_point(
    state: runstate.RunState,
    config: ShearConfig | None,
    overrides: Mapping[str, Any],
    control: RunControl | None,
    explicit: Mapping[str, Any],
) -> tuple[ShearConfig, RunControl]:
    """The checkpoint's state point and run control; refuses a different one given alongside."""
    cfg = ShearConfig.from_dict(state.config)
    ctl = RunControl.from_dict(state.control)
    asked_cfg = config.to_dict() if config is not None else {}
    asked_cfg.update(overrides)
    asked_ctl = control.to_dict() if control is not None else {}
    asked_ctl.update(explicit)
    have_ctl = ctl.to_dict()  # a checkpoint written before a control field existed holds its legacy value
    for name, have, want in [(k, state.config.get(k), v) for k, v in asked_cfg.items()] + [
        (k, have_ctl.get(k), v) for k, v in asked_ctl.items()
    ]:
        if name in ("threads", "max_wall_s"):
            continue
        if name not in state.config and name not in have_ctl:
            raise invalid_parameter(name, want, "not a parameter of a shear run")
        if have != want:
            raise invalid_parameter(
                name,
                want,
                f"the run in the resume checkpoint has {name} = {have}; "
                "a resumed run keeps its state point and run control",
            )
    if "max_wall_s" in asked_ctl:
        ctl = dataclasses.replace(ctl, max_wall_s=asked_ctl["max_wall_s"])
    return cfg, ctl


def _progress(
    strain: float, cap: float, steps: int, wall: float, v: stats.SteadyState | None, samples: Mapping[str, np.ndarray]
) -> Progress:
    nan = math.nan
    if v is None:
        return Progress(strain, cap, steps, wall, nan, nan, nan, nan, nan, False)
    return Progress(
        strain,
        cap,
        steps,
        wall,
        v["p"].mean,
        v["p"].rel_err,
        v["tau"].mean,
        v["tau"].rel_err,
        float(samples["strain"][v.start]),
        v.converged,
    )


def _no_information(samples: Mapping[str, np.ndarray], start: int) -> str:
    """Why the steady part carries no information about the stress ('' if it does).

    With no contact in any sample and p and tau constant, no collision has
    happened: the stress is the initial state's (zero for the exact streaming
    profile), its blocking error is 0 by construction, and "converged" would
    claim a measurement that was never made.
    """
    p, tau = samples["p"][start:], samples["tau"][start:]
    flat = p.size > 0 and np.ptp(p) == 0 and np.ptp(tau) == 0
    if not flat:
        return ""
    if not np.any(samples["n_contacts"][start:] > 0):
        return "no contacts and no collisions in the steady part: p and tau are constant, not a measured stress"
    return "p and tau do not vary over the steady part: not a measured stress"


def _measure(
    cfg: ShearConfig,
    sim: _core.Simulation,
    rel_err: float,
    steps: int,
    wall: float,
    cpu: float,
    interval: int,
    snapshots: list[tuple[int, np.ndarray, np.ndarray]],
    stopped: str = "",
    *,
    discard: float,
) -> ShearResult:
    samples = sim.samples
    if samples["p"].size < 2:
        raise invalid_parameter(
            "max_strain", sim.strain, "too small a strain for two samples; raise it or lower sample_interval"
        )
    v = _assess(samples, rel_err, extra=True, discard=discard)
    start = v.start
    o = v.observables
    converged, reasons = v.converged, tuple(v.reasons)
    empty = _no_information(samples, start)
    if empty:
        converged, reasons = False, (*reasons, empty)
    if stopped:
        converged, reasons = False, (*reasons, stopped)
    p, p_err = o["p"].mean, o["p"].se
    tau, tau_err = o["tau"].mean, o["tau"].se
    eta = v.eta.mean if v.eta is not None else math.nan
    eta_err = v.eta.se if v.eta is not None else math.nan
    stress = np.array([[o[f"s{a}{b}"].mean for b in range(3)] for a in range(3)])
    stress_err = np.array([[o[f"s{a}{b}"].se for b in range(3)] for a in range(3)])
    rate = abs(cfg.rate)
    if p > 0:
        inertial = rate * cfg.diameter / math.sqrt(p / cfg.density)
        inertial_err = 0.5 * inertial * p_err / p
    else:
        inertial, inertial_err = math.inf, math.nan
    p_steady = samples["p"][start:]
    sigma_p = float(np.std(p_steady) / p) if p != 0 else math.nan
    dstrain = rate * sim.dt * interval

    def drift(key: str) -> tuple[float, float]:
        """(relative change per unit strain, slope in standard errors) of a DRIFT_KEYS series."""
        d, m = o[key].drift, o[key].mean
        if d is None:
            return math.nan, math.nan
        if d.slope == 0:  # a constant series (no collision yet: p = 0): no drift, whatever its mean
            return 0.0, d.z
        if m == 0 or dstrain == 0:
            return math.nan, math.nan
        return d.slope / dstrain / abs(m), d.z

    p_drift, p_drift_z = drift("p")
    ke_drift, ke_drift_z = drift("ke_fluct")
    too_soft = bool(o["mean_overlap"].mean > MAX_MEAN_OVERLAP)

    msgs: list[str] = []
    pending: list[tuple[str, type[JamrheoWarning]]] = []
    if too_soft:
        pending.append(
            (
                f"mean overlap delta/d = {o['mean_overlap'].mean:.3g} exceeds {MAX_MEAN_OVERLAP}: "
                "outside the soft-sphere model's validity (paper Sec. II)",
                OverlapWarning,
            )
        )
    if sigma_p >= INTERMITTENT_SIGMA:
        floor = discard_floor(samples["strain"], discard)
        p_floor = float(np.mean(samples["p"][floor:]))
        pending.append(
            (
                f"intermittent stress: sigma_p/p = {sigma_p:.3g} >= {INTERMITTENT_SIGMA:g}, the flow switches between "
                "jammed and flowing episodes; one run's mean is one draw and its error understates the scatter "
                f"between seeds; the transient cut at strain {float(samples['strain'][start]):.3g} may have removed "
                f"an episode (mean p from strain {float(samples['strain'][floor]):.3g}: {p_floor:.4g})",
                IntermittentWarning,
            )
        )
    if not converged:
        if v.drifting:  # the reasons start "no steady state: p grows ..."
            msg = "; ".join(reasons) + f" (within strain {sim.strain:.3g})"
        else:
            msg = f"no steady state to rel_err = {rel_err:g} within strain {sim.strain:.3g}: " + "; ".join(reasons)
        pending.append((msg, NotSteadyWarning))
    # Clustering and Q6 from the final state; banding from the velocity profiles of the
    # chunk-end snapshots of the steady part, which must show a persistent band: one
    # snapshot's profile is noisy (~0.05 of rate Lz at N = 2000, phi = 0.6), and in
    # quasi-static flow a single plastic event can push it past 1.
    box = sim.box
    h = homogeneity.check_homogeneity(
        sim.positions, sim.velocities, sim.diameters, box, sim.offset, sim.shear_rate, banding_warn=math.inf
    )
    steady = [snap for snap in snapshots if snap[0] >= int(samples["step"][start])] or snapshots[-1:]
    band = homogeneity.persistent_banding([(s[1], s[2]) for s in steady], sim.shear_rate, float(box[2]), h.nbins)
    banding = band.index
    inhomogeneous = list(h.warnings)
    if band.banded():
        inhomogeneous.insert(
            0,
            f"shear banding: index {banding:.3g} > {homogeneity.BANDING_WARN:g} ({band.describe()})",
        )
    if inhomogeneous:
        pending.append((f"{homogeneity.INHOMOGENEOUS}: " + "; ".join(inhomogeneous), InhomogeneousWarning))
    for msg, cls in pending:
        msgs.append(msg)
        warnings.warn(msg, cls, stacklevel=3)

    series = {"strain": samples["strain"], "p": samples["p"], "tau": samples["tau"], "z": samples["z"]}
    return ShearResult(
        config=cfg,
        stress=stress,
        stress_err=stress_err,
        p=p,
        p_err=p_err,
        tau=tau,
        tau_err=tau_err,
        eta=eta,
        eta_err=eta_err,
        z=o["z"].mean,
        z_err=o["z"].se,
        inertial_number=inertial,
        inertial_number_err=inertial_err,
        gamma_hat=cfg.gamma_hat,
        sigma_p_over_p=sigma_p,
        mean_overlap=o["mean_overlap"].mean,
        mean_overlap_err=o["mean_overlap"].se,
        max_overlap_seen=float(samples["max_overlap"][start:].max()),
        ke_fluct=o["ke_fluct"].mean,
        ke_fluct_err=o["ke_fluct"].se,
        p_tau_int_strain=o["p"].tau_int * dstrain,
        tau_tau_int_strain=o["tau"].tau_int * dstrain,
        series=series,
        transient_strain=float(samples["strain"][start]),
        n_steady=int(o["p"].n),
        converged=converged,
        reasons=reasons,
        strain=sim.strain,
        steps=steps,
        wall_s=wall,
        cpu_s=cpu,
        particle_steps_per_s=cfg.n * steps / wall if wall > 0 else math.nan,
        sample_interval=interval,
        stage_times=sim.stage_times,
        neighbor_rebuilds=sim.neighbor_rebuilds,
        banding_index=banding,
        clustering_index=h.clustering_index,
        q6=h.q6,
        q6_local=h.q6_local,
        homogeneous=not inhomogeneous,
        warnings=tuple(msgs),
        engine_version=_core.engine_version(),
        steady=v.steady,
        p_drift=p_drift,
        p_drift_z=p_drift_z,
        ke_drift=ke_drift,
        ke_drift_z=ke_drift_z,
        too_soft=too_soft,
    )
