"""Are the stated error bars honest near phi_c?  Scatter of seed means against the errors runs state.

``nice -n 10 python bench/error_honesty.py run`` shears mu = 0.5, Hooke, e = 0.7, gamma_hat = 1e-3 at
phi in {0.58, 0.59, 0.60} with N = 1000 (the reproduction uses 2000; half the cost, larger fluctuations),
8 seeds each, with the default stopping rule (rel_err 2 %, min strain 2, cap 20), threads = 1 per run and
two runs at a time; then two runs with a tight cap (2 strains) that cannot converge.  Every finished run
is cached in ``bench/results/error_honesty.json`` at once (a rerun skips what is there).
``python bench/error_honesty.py report`` prints the table from the cache, and the strain the reproduction's
N = 2000 runs at mu = 0.5, gamma_hat = 1e-3 used against phi (from its records, read only): how run length
grows where the stress is hard to average.

For each phi and observable (p, tau) the table gives the std of the 8 seed means (ddof = 1), the rms of
the errors the runs state, and their ratio: 1 if the stated errors are honest.  With 8 seeds the ratio's
own relative uncertainty is ~1/sqrt(2 * 7) = 27 %, so 0.73-1.27 is "honest within 1 sigma".  chi2/dof
is sum((x_i - mean)^2 / err_i^2) / 7, which weights each run by its own error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "bench" / "results" / "error_honesty.json"
PHIS = (0.58, 0.59, 0.60)
SEEDS = tuple(range(1, 9))
BASE = {"n": 1000, "mu": 0.5, "e": 0.7, "contact": "hooke", "rate": 1e-3, "threads": 1}
CONTROL = {"rel_err": 0.02, "min_strain": 2.0, "max_strain": 20.0}
#: The tight-cap demonstration: a cap the stopping rule cannot meet.
TIGHT = [({"phi": 0.58, "seed": 101}, {"rel_err": 0.02, "min_strain": 2.0, "max_strain": 2.0})]
KEPT = (
    "p",
    "p_err",
    "tau",
    "tau_err",
    "eta",
    "eta_err",
    "z",
    "strain",
    "transient_strain",
    "n_steady",
    "converged",
    "steady",
    "reasons",
    "p_tau_int_strain",
    "sigma_p_over_p",
    "p_drift_z",
    "cpu_s",
    "too_soft",
)


def _key(point: dict[str, Any], control: dict[str, Any]) -> str:
    return f"phi={point['phi']:.3f} seed={point['seed']} cap={control['max_strain']:g}"


def _one(point: dict[str, Any], control: dict[str, Any]) -> dict[str, Any]:
    import jamrheo

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", jamrheo.JamrheoWarning)
        r = jamrheo.shear(**BASE, **point, **control)
    out = {k: getattr(r, k) for k in KEPT}
    out["reasons"] = list(out["reasons"])
    out["warnings"] = [str(w.message) for w in caught]
    return {"point": point, "control": control, "result": out}


def _load() -> dict[str, Any]:
    return json.loads(CACHE.read_text()) if CACHE.exists() else {"setup": {**BASE, **CONTROL}, "runs": {}}


def _save(data: dict[str, Any]) -> None:
    from jamrheo._json import json_safe  # non-finite numbers as null: strict JSON

    tmp = CACHE.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
    os.replace(tmp, CACHE)


def cmd_run(args: argparse.Namespace) -> None:
    data = _load()
    jobs = [({"phi": phi, "seed": seed}, CONTROL) for phi in PHIS for seed in SEEDS] + TIGHT
    todo = [(p, c) for p, c in jobs if _key(p, c) not in data["runs"]]
    print(f"{len(todo)} runs to do ({len(jobs) - len(todo)} cached)", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futs = {pool.submit(_one, p, c): (p, c) for p, c in todo}
        for f in as_completed(futs):
            p, c = futs[f]
            rec = f.result()
            data["runs"][_key(p, c)] = rec
            _save(data)
            r = rec["result"]
            print(
                f"{_key(p, c)}: p = {r['p']:.4g} +- {r['p_err']:.2g}, tau = {r['tau']:.4g} +- {r['tau_err']:.2g}, "
                f"strain {r['strain']:.3g}, converged {r['converged']}, {r['cpu_s']:.0f} cpu s",
                flush=True,
            )
    report(data)


def report(data: dict[str, Any], out=sys.stdout) -> None:
    runs = [v for v in data["runs"].values() if v["control"]["max_strain"] == CONTROL["max_strain"]]
    print(
        "| phi | obs | seeds | mean of means | std of means | rms stated err | ratio | chi2/dof | "
        "strain min / median / max | converged |",
        file=out,
    )
    print("|---|---|---|---|---|---|---|---|---|---|", file=out)
    for phi in PHIS:
        rs = [v["result"] for v in runs if math.isclose(v["point"]["phi"], phi)]
        if len(rs) < 2:
            continue
        strains = np.array([r["strain"] for r in rs])
        conv = sum(bool(r["converged"]) for r in rs)
        for obs in ("p", "tau"):
            x = np.array([r[obs] for r in rs])
            err = np.array([r[f"{obs}_err"] for r in rs])
            sd = float(np.std(x, ddof=1))
            rms = float(np.sqrt(np.mean(err**2)))
            chi2 = float(np.sum((x - x.mean()) ** 2 / err**2) / (len(x) - 1))
            print(
                f"| {phi:.2f} | {obs} | {len(rs)} | {x.mean():.4g} | {sd:.3g} ({100 * sd / x.mean():.2g} %) | "
                f"{rms:.3g} ({100 * rms / x.mean():.2g} %) | {sd / rms:.2f} +- {sd / rms / math.sqrt(2 * (len(x) - 1)):.2f}"
                f" | {chi2:.2f} | {strains.min():.3g} / {np.median(strains):.3g} / {strains.max():.3g} | "
                f"{conv}/{len(rs)} |",
                file=out,
            )
    tight = [v for v in data["runs"].values() if v["control"]["max_strain"] != CONTROL["max_strain"]]
    for v in tight:
        r = v["result"]
        print(
            f"\ntight cap {v['control']['max_strain']:g} at phi = {v['point']['phi']}, seed {v['point']['seed']}: "
            f"converged = {r['converged']}, strain {r['strain']:.3g}; reasons: {'; '.join(r['reasons'])}",
            file=out,
        )


RECORDS = ROOT / "bench" / "results" / "reproduction" / "points"


def run_lengths(out=sys.stdout) -> None:
    """Strain used per run against phi: the reproduction's records at mu = 0.5, gamma_hat = 1e-3, N = 2000."""
    import gzip

    rows = []
    for f in sorted(RECORDS.glob("*.json.gz")):
        with gzip.open(f, "rt") as fh:
            d = json.load(fh)
        c, r = d["config"], d["result"]
        if c["mu"] == 0.5 and c["rate"] == 1e-3 and c["contact"] == "hooke" and c["n"] == 2000 and c["e"] == 0.7:
            rows.append((c["phi"], r["strain"], d["control"]["max_strain"], r["converged"], r["p_err"] / r["p"]))
    if not rows:
        return
    print("\n| phi | strain used (cap) | converged | p rel. error |\n|---|---|---|---|", file=out)
    for phi, strain, cap, conv, rel in sorted(rows):
        print(f"| {phi:.3f} | {strain:.3g} ({cap:g}) | {'yes' if conv else 'NO'} | {100 * rel:.2g} % |", file=out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run what is not cached, then print the table")
    r.add_argument("--workers", type=int, default=2, help="runs in parallel (default 2)")
    sub.add_parser("report", help="print the table from the cache")
    args = ap.parse_args()
    if args.cmd == "run":
        cmd_run(args)
    else:
        report(_load())
        run_lengths()


if __name__ == "__main__":
    main()
