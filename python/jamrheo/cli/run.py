"""``jamrheo run``: shear one state point to steady state (:func:`jamrheo.shear`) and print the measurement."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any, TextIO

from .._json import json_safe
from .common import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, add_stopping_rule, print_json

__all__ = ["register"]


def register(sub: Any) -> None:
    """Add ``run`` to an ``argparse`` subparsers object."""
    p = sub.add_parser(
        "run",
        help="shear one state point to steady state and measure it",
        description="Shear one state point until p and tau are known to --rel-err "
        "(or --strain is reached) and print the measurement.",
    )
    g = p.add_argument_group("state point (defaults: the paper's scene)")
    g.add_argument("--phi", type=float, help="solid volume fraction (default 0.60)")
    g.add_argument("--mu", type=float, help="friction coefficient (default 0.5)")
    g.add_argument("--rate", type=float, help="shear rate = gamma_hat with d = rho_s = k_n = 1 (default 1e-3)")
    g.add_argument("--n", type=int, help="number of spheres (default 2000)")
    damp = g.add_mutually_exclusive_group()
    damp.add_argument("--e", type=float, help="restitution coefficient (default 0.7)")
    damp.add_argument("--gamma-n", dest="gamma_n", type=float, help="normal damping instead of --e")
    g.add_argument("--contact", choices=("hooke", "hertz"), help="normal force law (default hooke)")
    g.add_argument("--kt-over-kn", dest="kt_over_kn", type=float, help="k_t / k_n (default 2/7)")
    g.add_argument("--polydispersity", type=float, help="relative half-width of the diameter distribution (default 0)")
    g.add_argument("--dt-over-tc", dest="dt_over_tc", type=float, help="time step / collision time (default 1/50)")
    g.add_argument(
        "--sample-interval",
        dest="sample_interval",
        type=int,
        help="steps between samples (default: ~200 per unit strain)",
    )
    g.add_argument("--seed", type=int, help="seed of the initial packing (default 1)")
    g.add_argument("--threads", type=int, help="worker threads, 0 = all cores (default 1); never changes the answer")
    g.add_argument("--gamma-t", dest="gamma_t", type=float, help="tangential damping (default 0)")
    g.add_argument("--skin", type=float, help="Verlet skin, fraction of d (default 0.1)")
    g.add_argument(
        "--hertz-ref-overlap",
        dest="hertz_ref_overlap",
        type=float,
        help="hertz only: overlap delta/d of the reference collision defining t_c and e (default 0.01)",
    )
    g.add_argument(
        "--max-overlap",
        dest="max_overlap",
        type=float,
        help="stop as unstable when an overlap exceeds this fraction of d (default 0.3)",
    )
    g.add_argument(
        "--clamp-normal-force",
        dest="clamp_normal_force",
        action="store_true",
        default=None,
        help="clamp the normal force at zero so the dashpot never pulls (default off)",
    )
    r = p.add_argument_group("run control")
    add_stopping_rule(r, per_point=False)
    r.add_argument(
        "--auto",
        action="store_true",
        help="choose n, dt/t_c, the stopping target and the strain cap so that bias plus statistical error "
        "meets --rel-err at the least predicted cost, from measured tables (given --n, --dt-over-tc, --strain, "
        "--min-strain are kept); the choice is printed and recorded",
    )
    r.add_argument(
        "--checkpoint",
        help="save a run checkpoint here at the end, when interrupted and (with --checkpoint-every) while running",
    )
    r.add_argument(
        "--checkpoint-every",
        dest="checkpoint_every_s",
        type=float,
        help="wall seconds between checkpoints while running",
    )
    r.add_argument("--resume", help="continue the run saved in this run checkpoint (same result, bit for bit)")
    r.add_argument("--snapshots", help="folder for extended-XYZ frames of the particles")
    r.add_argument("--snapshot-every", dest="snapshot_every", type=float, help="strain between two frames")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--series", action="store_true", help="with --json: include the time series")
    o.add_argument("--out", help="also write the full result (series included) as JSON to this file")
    prog = o.add_mutually_exclusive_group()
    prog.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="show progress on stderr even when it is not a terminal",
    )
    prog.add_argument("--no-progress", dest="progress", action="store_false", help="never show progress")
    p.set_defaults(func=_cmd_run)


#: The ShearConfig fields the flags above set (every field of the schema,
#: _core.CONFIG_SCHEMA, except NOT_EXPOSED; tests/test_schema.py checks both).
_CONFIG_ARGS = (
    "phi",
    "mu",
    "rate",
    "n",
    "e",
    "gamma_n",
    "contact",
    "kt_over_kn",
    "polydispersity",
    "dt_over_tc",
    "sample_interval",
    "seed",
    "threads",
    "gamma_t",
    "skin",
    "hertz_ref_overlap",
    "max_overlap",
    "clamp_normal_force",
)

#: Fields deliberately without a flag: they fix the units (d = rho_s = k_n = 1),
#: in which --rate is the dimensionless shear rate gamma_hat.
NOT_EXPOSED = ("diameter", "density", "kn")


class _ProgressLine:
    """One status line per chunk on stderr (rewritten in place on a terminal)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.width = 0

    def __call__(self, pr: Any) -> None:
        def rel(x: float) -> str:
            return f"{100 * x:5.1f} %" if math.isfinite(x) else "   -- "

        line = (
            f"strain {pr.strain:6.2f}/{pr.max_strain:g}  p {pr.p:.4g} +-{rel(pr.p_rel_err)}  "
            f"tau {pr.tau:.4g} +-{rel(pr.tau_rel_err)}  {pr.steps} steps  {pr.wall_s:6.1f} s"
        )
        if self.tty:
            self.stream.write("\r" + line.ljust(self.width))
            self.width = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()


def _summary_text(res: Any) -> str:
    c = res.config
    damping = f"e={c.e:g}" if c.e is not None else f"gamma_n={c.gamma_n:g}"
    lines = [f"state point   phi={c.phi:g} mu={c.mu:g} rate={c.rate:g} n={c.n} contact={c.contact} {damping}"]

    def row(name: str, v: float, err: float | None = None) -> None:
        if err is None or not math.isfinite(err):
            lines.append(f"  {name:14s} {v:.6g}")
        else:
            pct = f"  ({100 * err / abs(v):.2g} %)" if v else ""
            lines.append(f"  {name:14s} {v:.6g} +- {err:.2g}{pct}")

    row("p", res.p, res.p_err)
    row("tau", res.tau, res.tau_err)
    row("eta = tau/p", res.eta, res.eta_err)
    row("Z", res.z, res.z_err)
    row("I", res.inertial_number, res.inertial_number_err)
    row("gamma_hat", res.gamma_hat)
    row("sigma_p / p", res.sigma_p_over_p)
    row("mean delta/d", res.mean_overlap, res.mean_overlap_err)
    verdict = "yes" if res.converged else "NO (" + "; ".join(res.reasons) + ")"
    lines.append(f"steady        {verdict}; transient cut at strain {res.transient_strain:.3g}, {res.n_steady} samples")
    lines.append(
        f"cost          strain {res.strain:.3g}, {res.steps} steps, {res.wall_s:.1f} s, "
        f"{res.particle_steps_per_s:.3g} particle-steps/s"
    )
    if res.auto is not None:
        from ..auto import describe

        lines.append(describe(res.auto))
    q6 = f"Q6 {res.q6:.3g}" if math.isfinite(res.q6) else "Q6 cannot judge (too few neighbours)"
    lines.append(
        f"homogeneity   banding {res.banding_index:.3g}, clustering {res.clustering_index:.3g}, "
        f"{q6} ({'ok' if res.homogeneous else 'NOT homogeneous'})"
    )
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from .. import InvalidParameterError, JamrheoError, JamrheoWarning, ShearConfig, shear
    from ..run import check_writable_file

    overrides = {k: getattr(args, k) for k in _CONFIG_ARGS if getattr(args, k) is not None}
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    line = _ProgressLine(sys.stderr) if show else None
    try:
        # Destinations first: a finished measurement must not be lost to a typo in a path.
        if args.out:
            check_writable_file("out", args.out)
        # With --resume the state point is the checkpoint's; flags given must agree with it.
        # With --auto the given flags go in as keywords, so that the knobs they set are kept.
        cfg = None if args.resume or args.auto else ShearConfig(**overrides)
        extra = overrides if args.resume or args.auto else {}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", JamrheoWarning)
            try:
                res = shear(
                    cfg,
                    **extra,
                    resume=args.resume,
                    checkpoint_every_s=args.checkpoint_every_s,
                    snapshots=args.snapshots,
                    snapshot_every=args.snapshot_every,
                    rel_err=args.rel_err,
                    max_strain=args.strain,
                    min_strain=args.min_strain,
                    discard_strain=args.discard_strain,
                    max_wall_s=args.max_wall_s,
                    progress=line,
                    checkpoint=args.checkpoint,
                    settings="auto" if args.auto else None,
                )
            finally:
                if line is not None:
                    line.close()
    except InvalidParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (JamrheoError, OSError) as exc:  # SimulationError (a blow-up) included
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as stop:
        saved = f"; state saved to {args.checkpoint} (continue with --resume)" if args.checkpoint else ""
        print(f"interrupted{saved}", file=sys.stderr)
        partial = getattr(stop, "partial", None)
        if args.json and partial is not None:
            out = {**partial.summary(), "partial": True, "converged": False}
            print_json(out)
        return EXIT_INTERRUPTED
    for w in caught:
        if not issubclass(w.category, JamrheoWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        else:
            print(f"warning: {w.message}", file=sys.stderr)
    rc = EXIT_OK
    if args.out:
        text = json.dumps(json_safe(res.to_dict()), allow_nan=False)
        try:
            _write_result(args.out, text)
        except OSError as exc:
            rescued = _rescue(text)
            print(f"error: cannot write --out {args.out} ({exc}); the result is saved to {rescued}", file=sys.stderr)
            rc = EXIT_FAILED
    if args.json:
        out = res.summary()
        if args.series:
            out["series"] = {k: v.tolist() for k, v in res.series.items()}
        print_json(out)
    else:
        print(_summary_text(res))
    return rc


def _write_result(path: str, text: str) -> None:
    """Write the result file (a temporary file in the same folder, then a rename)."""
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _rescue(text: str) -> str:
    """Save a result that could not be written where asked; returns where it went."""
    fd, name = tempfile.mkstemp(prefix="jamrheo-result-", suffix=".json")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    return name
