#!/usr/bin/env python3
"""The tables of docs/refit.md from a refit model file: constants per mu (pressure and stress ratio),
misfit per regime and per mu.

    python bench/refit_tables.py bench/results/model_fit_collapse.json [--names phi_c,a,b,m_star]

The misfit per mu is recomputed on the file's own data (the campaign's records, selected as the
file says), so the file and this table cannot disagree.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_NAMES = "phi_c,a,b,m_star,alpha_qs,alpha_int,alpha_inert,c_lo,c_up"


def _cell(v: dict) -> str:
    val, err = v["value"], v["error"]
    if err is None or not np.isfinite(err) or err == 0:
        return f"{val:.4g}"
    digits = max(0, 1 - int(np.floor(np.log10(err))))
    return f"{val:.{digits}f} ± {err:.{max(digits, 0)}f}" if digits <= 6 else f"{val:.4g} ± {err:.2g}"


def _constants(part: dict, names: list[str]) -> None:
    """A part's constants per mu as a markdown table, then the part's notes."""
    print("| mu | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for mu, row in part["at_mu"].items():
        print(f"| {mu} | " + " | ".join(_cell(row[n]) for n in names) + " |")
    for note in part.get("notes", []):
        print(f"\nnote: {note}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("--names", default=DEFAULT_NAMES, help="pressure constants to tabulate")
    a = ap.parse_args(argv)

    from jamrheo.analysis.refit import GlobalModel
    from jamrheo.analysis.table import load

    gm = GlobalModel.from_json(a.model)
    d = gm.to_dict()
    src = d["data"]
    names = [n for n in a.names.split(",") if n in next(iter(d["fit"]["pressure"]["at_mu"].values()))]
    f = d["fit"]["pressure"]
    print(f"Pressure ({d['form']['name']}; floor {f['floor']:.1%}, mu_f = {gm.pressure.mu_f:.3g}):\n")
    _constants(f, names)

    sr = d["fit"].get("stress_ratio")
    if sr and sr.get("at_mu"):
        form = d.get("stress_form") or {"name": "refit-eta", "version": 1}
        mu_f_err = sr.get("mu_f_error")
        err = f" +- {mu_f_err:.2g}" if mu_f_err is not None else ""
        print(f"\nStress ratio ({form['name']} v{form.get('version', 1)}; floor {sr['floor']:.1%}, ", end="")
        print(f"mu_f = {gm.stress_ratio.mu_f:.3g}{err}):\n")
        _constants(sr, list(next(iter(sr["at_mu"].values()))))

    print("\n| regime | n | p max | p rms | tau max | tau rms | within 10 % | beyond noise |")
    print("|---|---|---|---|---|---|---|---|")
    for reg, m in d["misfit"].items():
        if m["n"]:
            print(
                f"| {reg} | {m['n']} | {m['p_max']:.1%} | {m['p_rms']:.1%} | {m['tau_max']:.1%} | "
                f"{m['tau_rms']:.1%} | {m['within_10']} | {m['beyond_noise']} |"
            )

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the left-out points are named in the docs
        t = load(ROOT / src["path"], where=src.get("where"))
    p = gm.pressure_at(t.phi, t.mu, t.rate)
    tau = gm.shear_stress_at(t.phi, t.mu, t.rate)
    rp, rt = np.abs(p / t.p - 1.0), np.abs(tau / t.tau - 1.0)
    print("\n| mu | n | p within 10 % | tau within 10 % | both | p rms |")
    print("|---|---|---|---|---|---|")
    for mu in t.mus():
        k = t.mu == mu
        both = int(np.sum((rp[k] <= 0.1) & (rt[k] <= 0.1)))
        print(
            f"| {mu:g} | {k.sum()} | {np.sum(rp[k] <= 0.1)} | {np.sum(rt[k] <= 0.1)} | {both} | "
            f"{np.sqrt(np.mean((p[k] / t.p[k] - 1) ** 2)):.1%} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
