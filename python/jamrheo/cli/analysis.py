"""``jamrheo model|fit|regimes|plot|phic``: the analysis subcommands (:mod:`jamrheo.analysis`).

``register(subparsers)`` adds ``model``, ``fit``, ``regimes``, ``plot`` and ``phic`` to a parser
built elsewhere; each sets ``func(args) -> int``.  Bad arguments or data print one line
``jamrheo <command>: <parameter>: <reason>`` to stderr and return ``EXIT_USAGE`` (2).
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..analysis import model
from ..analysis.table import SkippedPointsWarning, StateTable, TableError, load
from .common import EXIT_OK, EXIT_USAGE, print_json

__all__ = ["register"]


class _CliError(Exception):
    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")


def _run(name: str, body: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    def func(args: argparse.Namespace) -> int:
        from ..analysis.collapse import CollapseError
        from ..analysis.fitting import FitError
        from ..analysis.phic import PhicError

        try:
            return body(args)
        except (_CliError, model.ModelDomainError, TableError, FitError, PhicError, CollapseError) as exc:
            msg = " ".join(str(exc).split())
            print(f"jamrheo {name}: {msg}", file=sys.stderr)
            return EXIT_USAGE

    return func


def _number(args: argparse.Namespace, name: str) -> float:
    raw = getattr(args, name)
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise _CliError(name, f"not a number: {raw!r}") from None
    if not math.isfinite(v):
        raise _CliError(name, f"must be finite, got {raw!r}")
    return v


def _table(path: str) -> StateTable:
    p = Path(path)
    if not p.is_file():
        raise _CliError("data", f"no such file: {path}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkippedPointsWarning)
        t = load(p)
    for w in caught:
        print(f"note: {w.message}", file=sys.stderr)
    return t


# -- model ------------------------------------------------------------------------------
def _cmd_model(args: argparse.Namespace) -> int:
    phi, mu, rate = _number(args, "phi"), _number(args, "mu"), _number(args, "rate")
    P = model.ModelParams.paper(mu, args.contact, extrapolate=args.extrapolate)
    pt = model.evaluate(phi, rate, mu, params=P)
    out = {
        "phi": phi,
        "mu": mu,
        "rate": rate,
        "contact": args.contact,
        "p": pt.p,
        "tau": pt.tau,
        "eta": pt.eta,
        "inertial_number": pt.inertial_number,
        "regime": pt.regime,
        "local_slope": pt.local_slope,
    }
    if args.json:
        print_json(out)
    else:
        for k in ("p", "tau", "eta", "inertial_number"):
            print(f"{k:16s} {out[k]:.6g}")
        print(f"{'regime':16s} {pt.regime}")
    return EXIT_OK


# -- fit --------------------------------------------------------------------------------
def _cmd_fit(args: argparse.Namespace) -> int:
    from ..analysis.fitting import fit

    t = _table(args.data)
    if args.mu is not None:
        t = t.for_mu(_number(args, "mu"))
    res = fit(t, free_exponents=args.free_exponents, contact=args.contact)
    d = res.to_dict()
    if args.json:
        print_json(d)
    else:
        print(f"mu = {res.mu:g}")
        keys = [k for k in d if not k.endswith("_err") and k + "_err" in d]
        for k in keys:
            print(f"{k:12s} {d[k]:.6g} +- {d[k + '_err']:.2g}")
        print(
            f"{'chi2_red':12s} {d['chi2_red']:.4g}  (pressure {d['chi2_red_pressure']:.4g}, "
            f"stress ratio {d['chi2_red_stress_ratio']:.4g})"
        )
    return EXIT_OK


# -- regimes ----------------------------------------------------------------------------
def _cmd_regimes(args: argparse.Namespace) -> int:
    from ..analysis.regimes import local_slopes

    t = _table(args.data)
    m_star = model.ModelParams.paper(0.5, args.contact).m_star
    res = local_slopes(t, m_star=m_star)
    rows = [
        {
            "phi": float(t.phi[i]),
            "rate": float(t.rate[i]),
            "mu": float(t.mu[i]),
            "p": float(t.p[i]),
            "slope": float(res.slope[i]),
            "slope_err": float(res.slope_err[i]),
            "regime": str(res.regime[i]),
        }
        for i in range(len(t))
    ]
    if args.json:
        print_json(rows)
    else:
        print(f"{'phi':>8s} {'rate':>10s} {'mu':>5s} {'p':>11s} {'slope':>7s}  regime")
        for r in rows:
            print(f"{r['phi']:8.4f} {r['rate']:10.3g} {r['mu']:5.2g} {r['p']:11.4g} {r['slope']:7.3f}  {r['regime']}")
    return EXIT_OK


# -- plot -------------------------------------------------------------------------------
def _cmd_plot(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_all

    t = _table(args.data)
    params = None
    if args.fit:
        from ..analysis.fitting import fit

        params = fit(t.for_mu(None), contact=args.contact).model_params()
    for p in plot_all(t, args.out, params):
        print(p)
    return EXIT_OK


# -- phic -------------------------------------------------------------------------------
def _cmd_phic(args: argparse.Namespace) -> int:
    from ..analysis.phic import compare

    t = _table(args.data)
    if args.mu is not None:
        t = t.for_mu(_number(args, "mu"))
    cmp = compare(t, m_star=model.ModelParams.paper(0.5, args.contact).m_star)
    if args.json:
        print_json(cmp.to_dict())
    else:
        print(f"mu = {cmp.mu:g}")
        for e in cmp.estimates:
            if e.ok:
                print(f"{e.method:18s} {e.value:.5f} +- {e.err:.5f}   {e.note}")
            else:
                print(f"{e.method:18s} {'n/a':>7s}              {e.note}")
    return EXIT_OK


def register(subparsers: Any) -> None:
    """Add the analysis subcommands to an ``argparse`` subparsers object."""
    contact_kw = {"choices": ("hooke", "hertz"), "default": "hooke", "help": "contact law (default hooke)"}

    p = subparsers.add_parser("model", help="evaluate the blended model at one state point")
    p.add_argument("--phi", required=True, help="volume fraction")
    p.add_argument("--mu", required=True, help="friction coefficient (0..1)")
    p.add_argument("--rate", required=True, help="dimensionless shear rate gamma_hat")
    p.add_argument("--contact", **contact_kw)
    p.add_argument("--extrapolate", action="store_true", help="allow mu outside [0, 1]")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run("model", _cmd_model))

    p = subparsers.add_parser("fit", help="fit phi_c and model constants to a CSV of state points")
    p.add_argument("data", help="CSV with columns phi, rate, mu, p, tau [, p_err, tau_err, z, p_std]")
    p.add_argument("--mu", default=None, help="use only rows at this friction coefficient")
    p.add_argument("--free-exponents", action="store_true", help="also fit a and b (m* = a/b)")
    p.add_argument("--contact", **contact_kw)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run("fit", _cmd_fit))

    p = subparsers.add_parser("regimes", help="local slope d ln p / d ln rate and regime of every row")
    p.add_argument("data")
    p.add_argument("--contact", **contact_kw)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run("regimes", _cmd_regimes))

    p = subparsers.add_parser("plot", help="write the paper's figures for a CSV of state points")
    p.add_argument("data")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--fit", action="store_true", help="draw the fitted model instead of the paper's constants")
    p.add_argument("--contact", **contact_kw)
    p.set_defaults(func=_run("plot", _cmd_plot))

    p = subparsers.add_parser("phic", help="phi_c three ways: fluctuation peak, separatrix, joint fit")
    p.add_argument("data")
    p.add_argument("--mu", default=None, help="use only rows at this friction coefficient")
    p.add_argument("--contact", **contact_kw)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run("phic", _cmd_phic))
