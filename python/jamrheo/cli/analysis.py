"""``jamrheo model|fit|regimes|plot|phic``: the analysis subcommands (:mod:`jamrheo.analysis`).

``register(subparsers)`` adds ``model``, ``fit``, ``regimes``, ``plot`` and ``phic`` to a parser
built elsewhere; each sets ``func(args) -> int``.  Bad arguments or data print one line
``jamrheo <command>: <parameter>: <reason>`` to stderr and return ``EXIT_USAGE`` (2).

``fit DATA --out model.json`` writes the refit model (:mod:`jamrheo.analysis.refit`): a global
fit across mu when the data hold several (or the per-mu fit with ``--mu`` or single-mu data);
``model --params model.json`` evaluates such a file instead of the paper's constants.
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
        from ..analysis.refit import RefitError

        try:
            return body(args)
        except (_CliError, model.ModelDomainError, TableError, FitError, PhicError, CollapseError, RefitError) as exc:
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


def _where(args: argparse.Namespace) -> dict[str, str]:
    """``--where NAME=VALUE`` (repeatable): the scene to keep from data that hold several."""
    out: dict[str, str] = {}
    for item in getattr(args, "where", None) or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise _CliError("where", f"expected NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def _table(path: str, where: dict[str, str] | None = None, keep_inhomogeneous: bool = False) -> StateTable:
    p = Path(path)
    if not (p.is_file() or p.is_dir()):
        raise _CliError("data", f"no such file or folder: {path}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkippedPointsWarning)
        try:
            t = load(p, where=where or None, keep_inhomogeneous=keep_inhomogeneous)
        except TableError as exc:
            if exc.column is not None:
                raise
            raise _CliError("data", str(exc)) from None  # about the data as a whole: name the argument
    for w in caught:
        print(f"note: {w.message}", file=sys.stderr)
    return t


# -- model ------------------------------------------------------------------------------
def _cmd_model(args: argparse.Namespace) -> int:
    phi, mu, rate = _number(args, "phi"), _number(args, "mu"), _number(args, "rate")
    if args.params is None:
        contact = args.contact or "hooke"
        P = model.ModelParams.paper(mu, contact, extrapolate=args.extrapolate)
        pt = model.evaluate(phi, rate, mu, params=P)
    else:
        from ..analysis.refit import GlobalModel

        if args.extrapolate:
            raise _CliError("extrapolate", "a fitted model (--params) is evaluated only inside its fitted mu range")
        gm = GlobalModel.from_json(args.params)
        contact = args.contact or gm.contact
        pt = gm.evaluate(phi, mu, rate, contact)
    out = {
        "phi": phi,
        "mu": mu,
        "rate": rate,
        "contact": contact,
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
def _fixed(args: argparse.Namespace) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in args.fix or []:
        name, sep, raw = item.partition("=")
        if not sep or not name.strip():
            raise _CliError("fix", f"expected NAME=VALUE, got {item!r}")
        try:
            v = float(raw)
        except ValueError:
            raise _CliError("fix", f"{name.strip()}: not a number: {raw!r}") from None
        if not math.isfinite(v):
            raise _CliError("fix", f"{name.strip()}: must be finite, got {raw!r}")
        out[name.strip()] = v
    return out


def _g(v: object, spec: str = ".4g") -> str:
    return "-" if v is None else format(v, spec)


def _fraction(v: float) -> str:
    for num, den in ((2, 3), (4, 3), (1, 1), (1, 2), (3, 4)):
        if abs(v - num / den) < 1e-12:
            return f"{num}/{den}" if den != 1 else str(num)
    return f"{v:.4g}"


def _print_fit(res: Any, d: dict[str, Any]) -> None:
    from ..analysis.fitting import PART_KEYS

    titles = {"pressure": "pressure (Eqs. 7-10)", "stress_ratio": "stress ratio (Eqs. 11-13)"}
    print(f"mu = {res.mu:g}")
    sy = res.systematics
    for part in ("pressure", "stress_ratio"):
        f = getattr(res, part)
        if f is None:
            u = res.undetermined[part]
            print(f"{part.replace('_', ' ')}: undetermined ({u.parameter}: {u.reason})")
            print(f"  not fitted: {', '.join(PART_KEYS[part])}")
            continue
        print(
            f"{titles[part]}: chi2_red = {f.chi2_red:.4g} on {f.dof} dof, weighted by {f.error_source}"
            + (f"; statistical errors x{f.error_scale:.3g} (sqrt chi2_red)" if f.error_scale > 1 else "")
        )
        head = f"  {'constant':12s} {'value':>11s} {'statistical':>11s}"
        if sy is not None:
            head += f" {'model form':>11s}" + (f" {'phi_c methods':>13s}" if part == "pressure" else "")
            head += f" {'total':>11s}  dominant"
        print(head)
        keys = list(PART_KEYS[part])
        if part == "pressure":
            keys += [k for k in ("a", "b", "m_star", "w_qs", "w_inert") if k in d and k + "_err" in d]
        for k in keys:
            held = " (held)" if k in f.fixed else ""
            line = f"  {k:12s} {f.values[k]:11.6g} {f.errors[k]:11.2g}"
            if sy is not None:
                line += f" {_g(sy.model_err.get(k), '11.2g'):>11s}"
                if part == "pressure":
                    line += f" {_g(sy.phi_c_method_err if k == 'phi_c' else None, '13.2g'):>13s}"
                if k in PART_KEYS[part]:
                    line += f" {_g(res.total_error(k), '11.2g'):>11s}  {res.dominant_error(k)}"
            print(line + held)
    if sy is not None:
        if sy.phi_c_methods:
            meth = ", ".join(f"{k} {_g(v, '.5f')}" for k, v in sy.phi_c_methods.items())
            print(f"phi_c methods: {meth}")
        ran = ", ".join(k for k in sy.variants)
        print(f"model-form variants refitted: {ran}")
        for k, why in sy.failed.items():
            print(f"  variant {k} undetermined: {why}")
    c = res.collapse
    if c is not None:
        print(
            f"collapse exponents (Eq. 4) at phi_c = {c.fit.phi_c:.5f}: "
            f"a = {c.a:.3f} +- {c.a_err:.2g} (+- {_g(c.a_phic_err, '.2g')} from phi_c) [paper {_fraction(c.a_paper)}], "
            f"b = {c.b:.3f} +- {c.b_err:.2g} (+- {_g(c.b_phic_err, '.2g')} from phi_c) [paper {_fraction(c.b_paper)}]"
        )
    elif res.collapse_note:
        print(f"collapse exponents: not found ({res.collapse_note})")
    print(f"{'chi2_red':12s} {res.chi2_red:.4g} (pooled over the determined parts)")
    for n in res.notes():
        print(f"note: {n}")


def _data_contact(path: str, where: dict[str, str], given: str | None) -> str:
    """The contact law of the data (``--where contact=..``, a catalog's or CSV's ``contact`` column),
    checked against ``--contact``."""
    import csv

    from ..catalog import is_catalog_path

    found: set[str] = set()
    if "contact" in where:
        found = {where["contact"]}
    elif Path(path).is_dir():
        from ..sweep.records import read_records

        found = {str(r["contact"]) for r in read_records(path) if r.get("contact")}
    elif is_catalog_path(path):
        from ..catalog import Catalog

        with Catalog(path) as cat:
            found = {str(c) for c in cat.columns("done").get("contact", []) if c}
    else:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = csv.DictReader(r for r in fh if not r.lstrip().startswith("#"))
            if rows.fieldnames and "contact" in rows.fieldnames:
                found = {r["contact"].strip() for r in rows if r.get("contact") and r["contact"].strip()}
    if len(found) > 1:
        raise _CliError("contact", f"the data mix contact laws {sorted(found)}: fit each separately")
    if found and given is not None and given not in found:
        raise _CliError("contact", f"--contact {given} but the data are {found.pop()}")
    return found.pop() if found else (given or "hooke")


def _cmd_refit(args: argparse.Namespace, t: StateTable, path: str) -> int:
    from ..analysis.refit import fit_global

    for flag in ("free_exponents", "free_blend", "fix", "no_systematics", "no_collapse"):
        if getattr(args, flag):
            raise _CliError(flag.replace("_", "-"), "does not apply to the refit (--out): its form is fixed")
    contact = _data_contact(path, _where(args), args.contact)
    source: dict[str, Any] = {"path": str(args.data)}
    if _where(args):
        source["where"] = _where(args)
    if args.mu is not None:
        source["selected_mu"] = args.mu
    gm = fit_global(t, contact=contact, source=source, form=f"refit-{args.form or 'blend'}")  # type: ignore[arg-type]
    try:
        text = gm.to_json(args.out)
    except OSError as exc:
        raise _CliError("out", f"cannot write {args.out}: {exc.strerror}") from None
    if args.json:
        print(text, end="")
        return EXIT_OK
    d = gm.to_dict()
    mus = d["data"]["mu"]
    kind = "global fit across mu" if len(mus) > 1 else f"per-mu fit at mu = {mus[0]:g}"
    print(f"refit model ({d['form']['name']}, {kind}, {contact}, {d['data']['rows']} points) written to {args.out}")
    for part in ("pressure", "stress_ratio"):
        f = d["fit"][part]
        print(f"{part.replace('_', ' ')}: floor {f['floor']:.3g}, chi2_red {f['chi2_red']:.3g} on {f['dof']} dof")
        if f.get("undetermined"):
            print(f"  note: {f['undetermined']}")
        names = list(next(iter(f["at_mu"].values())))
        if part == "pressure":  # the collapse's kinks (positions, spacing, amplitudes) stay in the file
            names = [n for n in names if not n.startswith(("xc_", "ln_h_", "beta_"))]
        for note in f.get("notes", []):
            print(f"  note: {note}")
        print("  " + f"{'mu':>5s} " + " ".join(f"{n:>11s}" for n in names))
        for mu, row in f["at_mu"].items():
            print("  " + f"{float(mu):5.2g} " + " ".join(f"{row[n]['value']:11.4g}" for n in names))
    print(
        f"{'misfit':14s} {'n':>4s} {'p max':>7s} {'p rms':>7s} {'tau max':>7s} {'tau rms':>7s} "
        f"{'<=10%':>5s} {'>noise':>6s}   (paper: same)"
    )
    for reg, m in d["misfit"].items():
        pm = d["paper_misfit"][reg]
        if not m["n"]:
            continue
        cols = [m["p_max"], m["p_rms"], m["tau_max"], m["tau_rms"]]
        ref = [pm["p_max"], pm["p_rms"], pm["tau_max"], pm["tau_rms"]]
        print(
            f"{reg:14s} {m['n']:4d} "
            + " ".join(f"{v:7.1%}" for v in cols)
            + f" {m['within_10']:5d} {m['beyond_noise']:6d}"
            + "   ("
            + " ".join(f"{v:.0%}" for v in ref)
            + f" {pm['within_10']} {pm['beyond_noise']})"
        )
    print("<=10%: p and tau both within 10 %; >noise: p or tau off by more than 10 % and 2 standard errors")
    return EXIT_OK


def _cmd_fit(args: argparse.Namespace) -> int:
    return _fit_path(args, args.data)


def _fit_path(args: argparse.Namespace, path: str) -> int:
    from ..analysis.fitting import fit

    t = _table(path, _where(args), getattr(args, "keep_inhomogeneous", False))
    if args.mu is not None:
        t = t.for_mu(_number(args, "mu"))
    if args.out is not None:
        return _cmd_refit(args, t, path)
    if args.form is not None:
        raise _CliError("form", "chooses the refit's pressure law: it needs --out model.json")
    if t.mus().size > 1:
        raise _CliError(
            "mu",
            f"the data hold several friction coefficients {t.mus().tolist()}: choose one with --mu, "
            "or fit them all together with --out model.json (the refit model)",
        )
    if args.contact is None:
        args.contact = "hooke"
    res = fit(
        t,
        free_exponents=args.free_exponents,
        free_blend=args.free_blend,
        fixed=_fixed(args),
        contact=args.contact,
        systematics=not args.no_systematics,
        collapse=not args.no_collapse,
    )
    d = res.to_dict()
    if args.json:
        print_json(d)
    else:
        _print_fit(res, d)
    return EXIT_OK


# -- regimes ----------------------------------------------------------------------------
def _cmd_regimes(args: argparse.Namespace) -> int:
    from ..analysis.regimes import local_slopes

    t = _table(args.data, _where(args), getattr(args, "keep_inhomogeneous", False))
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

    t = _table(args.data, _where(args), getattr(args, "keep_inhomogeneous", False))
    params = None
    if args.fit:
        from ..analysis.fitting import fit

        params = fit(t.for_mu(None), contact=args.contact, systematics=False, collapse=False).model_params()
    for p in plot_all(t, args.out, params):
        print(p)
    return EXIT_OK


# -- phic -------------------------------------------------------------------------------
def _cmd_phic(args: argparse.Namespace) -> int:
    from ..analysis.phic import compare

    t = _table(args.data, _where(args), getattr(args, "keep_inhomogeneous", False))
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
        if cmp.spread is not None:
            print(
                f"{'method spread':18s} {cmp.spread:.5f}   half the range of the methods (a systematic error; "
                f"mean {cmp.mean:.5f})"
            )
    return EXIT_OK


_WHERE_HELP = "keep one scene of data that hold several (contact, e, n, ...), e.g. contact=hooke; repeatable"


def _add_data(p: argparse.ArgumentParser, help: str | None = None, *, mu: bool = False) -> None:
    """The positional table of state points and, with ``mu``, the selection of one friction."""
    p.add_argument("data", help=help)
    if mu:
        p.add_argument("--mu", default=None, help="use only rows at this friction coefficient")


def _add_contact(
    p: argparse.ArgumentParser, help: str = "contact law (default hooke)", default: str | None = "hooke"
) -> None:
    p.add_argument("--contact", choices=("hooke", "hertz"), default=default, help=help)


def _add_model_file(p: argparse.ArgumentParser, flag: str, help: str) -> None:
    """A refit model file: ``--params`` to read, ``--out`` to write."""
    p.add_argument(flag, default=None, metavar="MODEL.json", help=help)


def _add_scene(p: argparse.ArgumentParser, *, json: bool = True) -> None:
    """``--where`` (one scene of mixed data) and, with ``json``, ``--json``."""
    p.add_argument("--where", action="append", metavar="NAME=VALUE", help=_WHERE_HELP)
    p.add_argument(
        "--keep-inhomogeneous",
        action="store_true",
        help="keep points whose flow banded, clustered or crystallised (left out by default: "
        "the rheology of homogeneous shear does not describe them)",
    )
    if json:
        p.add_argument("--json", action="store_true")


def register(subparsers: Any) -> None:
    """Add the analysis subcommands to an ``argparse`` subparsers object."""
    p = subparsers.add_parser("model", help="evaluate the blended model at one state point")
    p.add_argument("--phi", required=True, help="volume fraction")
    p.add_argument("--mu", required=True, help="friction coefficient (0..1)")
    p.add_argument("--rate", required=True, help="dimensionless shear rate gamma_hat")
    _add_contact(p, "contact law (default hooke; with --params the model's own, and another is refused)", None)
    _add_model_file(
        p, "--params", "evaluate a fitted model (from `jamrheo fit DATA --out`) instead of the paper's constants"
    )
    p.add_argument("--extrapolate", action="store_true", help="allow mu outside [0, 1] (paper's constants only)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_run("model", _cmd_model))

    p = subparsers.add_parser("fit", help="fit phi_c and model constants to a CSV of state points")
    _add_data(
        p,
        "CSV, catalog or folder of point records (*.json.gz) with columns phi, rate, mu, p, tau "
        "[, p_err, tau_err, z, p_std, eta_err]",
        mu=True,
    )
    p.add_argument("--free-exponents", action="store_true", help="also fit a and b (m* = a/b)")
    p.add_argument("--free-blend", action="store_true", help="also fit the blend exponents w_qs, w_inert")
    p.add_argument(
        "--fix",
        action="append",
        metavar="NAME=VALUE",
        help="hold a constant (e.g. phi_c=0.587 from the fluctuation peak); repeatable",
    )
    p.add_argument(
        "--no-systematics",
        action="store_true",
        help="skip the model-form refits and the other phi_c methods (statistical errors only)",
    )
    p.add_argument("--no-collapse", action="store_true", help="skip the collapse exponents a, b")
    _add_contact(p, "contact law (default: the data's own contact column, else hooke)", None)
    _add_model_file(
        p,
        "--out",
        "fit the refit model instead (jamrheo.analysis.refit: global across mu when the data hold several) "
        "and write it here; --json then prints the same document",
    )
    p.add_argument(
        "--form",
        choices=("blend", "collapse"),
        help="the refit's pressure law (with --out): blend, the paper's asymptotes and blends (default), "
        "or collapse, the crossover's shape free (jamrheo.analysis.pressure_forms)",
    )
    _add_scene(p)
    p.set_defaults(func=_run("fit", _cmd_fit))

    p = subparsers.add_parser("regimes", help="local slope d ln p / d ln rate and regime of every row")
    _add_data(p)
    _add_contact(p)
    _add_scene(p)
    p.set_defaults(func=_run("regimes", _cmd_regimes))

    p = subparsers.add_parser("plot", help="write the paper's figures for a CSV of state points")
    _add_data(p)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--fit", action="store_true", help="draw the fitted model instead of the paper's constants")
    _add_contact(p)
    _add_scene(p, json=False)
    p.set_defaults(func=_run("plot", _cmd_plot))

    p = subparsers.add_parser("phic", help="phi_c three ways: fluctuation peak, separatrix, joint fit")
    _add_data(p, mu=True)
    _add_contact(p)
    _add_scene(p)
    p.set_defaults(func=_run("phic", _cmd_phic))
