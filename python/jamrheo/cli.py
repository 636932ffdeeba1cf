"""The ``jamrheo`` command line.

``jamrheo run``       shear one state point to steady state (:func:`jamrheo.shear`)
``jamrheo sweep``     a grid of state points into a resumable CSV (:mod:`jamrheo.sweep`)
``jamrheo version``   package and engine versions
``jamrheo model|fit|regimes|plot|phic``   analysis subcommands (:mod:`jamrheo.analysis_cli`)

Exit codes: 0 success; 1 the run failed (blew up, engine error); 2 bad
arguments (argparse's own message, or one line ``error: invalid parameter
`phi` = 0.9: must lie in (0, 0.74)`` naming the parameter); 130 interrupted.
Progress goes to stderr, only when stderr is a terminal or with
``--progress``; warnings are printed to stderr as ``warning: ...`` lines and
listed under ``"warnings"`` in the JSON output.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from typing import Any, Sequence, TextIO

from ._json import json_safe

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def _add_run(sub: Any) -> None:
    p = sub.add_parser("run", help="shear one state point to steady state and measure it",
                       description="Shear one state point until p and tau are known to --rel-err "
                                   "(or --strain is reached) and print the measurement.")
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
    g.add_argument("--sample-interval", dest="sample_interval", type=int,
                   help="steps between samples (default: ~200 per unit strain)")
    g.add_argument("--seed", type=int, help="seed of the initial packing (default 1)")
    g.add_argument("--threads", type=int, help="worker threads, 0 = all cores (default 1); never changes the answer")
    r = p.add_argument_group("run control")
    r.add_argument("--strain", type=float, help="strain cap (default 20)")
    r.add_argument("--min-strain", dest="min_strain", type=float, help="minimum strain before stopping (default 2)")
    r.add_argument("--rel-err", dest="rel_err", type=float, default=0.02,
                   help="target relative standard error of p and tau (default 0.02)")
    r.add_argument("--max-wall", dest="max_wall_s", type=float, help="wall-time cap in seconds")
    r.add_argument("--checkpoint", help="save the final (or interrupted) state to this file")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--series", action="store_true", help="with --json: include the time series")
    o.add_argument("--out", help="also write the full result (series included) as JSON to this file")
    prog = o.add_mutually_exclusive_group()
    prog.add_argument("--progress", dest="progress", action="store_true", default=None,
                      help="show progress on stderr even when it is not a terminal")
    prog.add_argument("--no-progress", dest="progress", action="store_false", help="never show progress")
    p.set_defaults(func=_cmd_run)


_CONFIG_ARGS = ("phi", "mu", "rate", "n", "e", "gamma_n", "contact", "kt_over_kn", "polydispersity",
                "dt_over_tc", "sample_interval", "seed", "threads")


class _ProgressLine:
    """One status line per chunk on stderr (rewritten in place on a terminal)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.width = 0

    def __call__(self, pr: Any) -> None:
        def rel(x: float) -> str:
            return f"{100 * x:5.1f} %" if math.isfinite(x) else "   -- "
        line = (f"strain {pr.strain:6.2f}/{pr.max_strain:g}  p {pr.p:.4g} +-{rel(pr.p_rel_err)}  "
                f"tau {pr.tau:.4g} +-{rel(pr.tau_rel_err)}  {pr.steps} steps  {pr.wall_s:6.1f} s")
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
    lines.append(f"steady        {verdict}; transient cut at strain {res.transient_strain:.3g}, "
                 f"{res.n_steady} samples")
    lines.append(f"cost          strain {res.strain:.3g}, {res.steps} steps, {res.wall_s:.1f} s, "
                 f"{res.particle_steps_per_s:.3g} particle-steps/s")
    lines.append(f"homogeneity   banding {res.banding_index:.3g}, clustering {res.clustering_index:.3g}, "
                 f"Q6 {res.q6:.3g} ({'ok' if res.homogeneous else 'NOT homogeneous'})")
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from . import InvalidParameterError, JamrheoError, JamrheoWarning, ShearConfig, SimulationError, shear

    overrides = {k: getattr(args, k) for k in _CONFIG_ARGS if getattr(args, k) is not None}
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    line = _ProgressLine(sys.stderr) if show else None
    try:
        cfg = ShearConfig(**overrides)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", JamrheoWarning)
            try:
                res = shear(cfg, rel_err=args.rel_err, max_strain=args.strain, min_strain=args.min_strain,
                            max_wall_s=args.max_wall_s, progress=line, checkpoint=args.checkpoint)
            finally:
                if line is not None:
                    line.close()
    except InvalidParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except (JamrheoError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        saved = f"; state saved to {args.checkpoint}" if args.checkpoint else ""
        print(f"interrupted{saved}", file=sys.stderr)
        return EXIT_INTERRUPTED
    for w in caught:
        if not issubclass(w.category, JamrheoWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        else:
            print(f"warning: {w.message}", file=sys.stderr)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            json.dump(json_safe(res.to_dict()), f, allow_nan=False)
    if args.json:
        out = res.summary()
        if args.series:
            out["series"] = {k: v.tolist() for k, v in res.series.items()}
        print(json.dumps(json_safe(out), indent=2, allow_nan=False))
    else:
        print(_summary_text(res))
    return EXIT_OK


def _floats(name: str, text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"invalid parameter `{name}` = {text!r}: expected comma-separated numbers") from None
    if not vals:
        raise ValueError(f"invalid parameter `{name}` = {text!r}: no values")
    return vals


def _add_sweep(sub: Any) -> None:
    p = sub.add_parser("sweep", help="run a grid of state points into a CSV (resumable)",
                       description="Run jamrheo.shear at every (phi, rate, mu, e, contact) of the grid; "
                                   "each finished point is appended to --out at once, and points already "
                                   "in --out are skipped, so an interrupted sweep resumes where it stopped.")
    p.add_argument("--phi", required=True, help="volume fractions, comma-separated")
    p.add_argument("--rate", required=True, help="shear rates, comma-separated")
    p.add_argument("--mu", default="0.5", help="friction coefficients (default 0.5)")
    p.add_argument("--e", default="0.7", help="restitution coefficients (default 0.7)")
    p.add_argument("--contact", default="hooke", help="contact laws, comma-separated: hooke,hertz")
    p.add_argument("--n", type=int, default=2000, help="spheres per run (default 2000)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rel-err", dest="rel_err", type=float, default=0.02, help="target relative error of p and tau")
    p.add_argument("--strain", type=float, help="strain cap per point (default: shear()'s)")
    p.add_argument("--workers", type=int, default=1, help="points run in parallel, one process each")
    p.add_argument("--out", required=True, help="CSV file (appended to)")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweep
    from ._core import JamrheoError

    try:
        pts = sweep.grid(_floats("phi", args.phi), _floats("rate", args.rate), mu=_floats("mu", args.mu),
                         e=_floats("e", args.e), contact=[c.strip() for c in args.contact.split(",")],
                         n=args.n, seed=args.seed)
        kw: dict[str, Any] = {"rel_err": args.rel_err}
        if args.strain is not None:
            kw["max_strain"] = args.strain
        done = [0]

        def report(row: dict[str, Any]) -> None:
            done[0] += 1
            print(f"[{done[0]}] phi={row['phi']} rate={row['rate']} mu={row['mu']}: p={row['p']:.4g} "
                  f"tau={row['tau']:.4g} strain={row['strain']:.3g} {row['wall_s']:.1f}s", file=sys.stderr)

        rows = sweep.run_sweep(pts, args.out, workers=args.workers, on_row=report, **kw)
    except (ValueError, JamrheoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted; finished points are in the CSV, rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"{len(rows)} points written to {args.out}", file=sys.stderr)
    return EXIT_OK


def _cmd_version(args: argparse.Namespace) -> int:
    from . import __version__, engine_version

    if args.json:
        print(json.dumps({"jamrheo": __version__, "dem_core": engine_version()}))
    else:
        print(f"jamrheo {__version__} (dem-core {engine_version()})")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .analysis_cli import register

    parser = argparse.ArgumentParser(prog="jamrheo", description="DEM rheology of sheared soft frictional spheres "
                                     "(Chialvo, Sun & Sundaresan, PRE 85, 021305, 2012).")
    parser.add_argument("--version", action="version", version=f"jamrheo {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="command")
    _add_run(sub)
    _add_sweep(sub)
    v = sub.add_parser("version", help="package and engine versions")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=_cmd_version)
    register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jamrheo`` script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_USAGE
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
