"""e -> 1: where sheared flow has no steady state within a run, as jamrheo's drift test sees it.

``nice -n 10 python bench/e_to_one.py run`` shears N = 250 (Hooke, k_t/k_n = 2/7, dt = t_c/50, default
stopping rule: rel_err 2 %, min strain 2, cap 20) at mu in {0, 0.5}, phi in {0.3, 0.4, 0.5}, gamma_hat in
{1e-2, 1e-1} and e from 0.05 to 1, one seed, caching every result in ``bench/results/e_to_one.json``
(a rerun skips what is there).  ``python bench/e_to_one.py report`` prints, per (mu, phi, gamma_hat),
each e's verdict: ``ok`` (converged), ``-`` (steady but the error target not met by the cap),
``HEATS`` (steady = False: p or the kinetic energy grows over the steady part), ``COOLS`` (falls),
``UNSTABLE`` (a SimulationError: the overlap limit was passed before the drift was established).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "bench" / "results" / "e_to_one.json"
MUS = (0.0, 0.5)
PHIS = (0.3, 0.4, 0.5)
RATES = (1e-2, 1e-1)
ES = (0.05, 0.1, 0.9, 0.95, 0.97, 0.98, 0.99, 0.995, 0.999, 1.0)
BASE = {"n": 250, "contact": "hooke", "seed": 1, "threads": 1}
CONTROL = {"rel_err": 0.02, "min_strain": 2.0, "max_strain": 20.0}


def _key(mu: float, phi: float, rate: float, e: float) -> str:
    return f"mu={mu:g} phi={phi:g} rate={rate:g} e={e:g}"


def _one(mu: float, phi: float, rate: float, e: float) -> dict[str, Any]:
    import jamrheo

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
        try:
            r = jamrheo.shear(**BASE, mu=mu, phi=phi, rate=rate, e=e, **CONTROL)
        except jamrheo.SimulationError as err:
            return {"error": str(err), "notes": list(getattr(err, "__notes__", []))}
    keep = ("p", "p_err", "converged", "steady", "p_drift", "p_drift_z", "ke_drift", "ke_drift_z", "strain")
    out = {k: getattr(r, k) for k in keep}
    out.update(mean_overlap=r.mean_overlap, max_overlap_seen=r.max_overlap_seen, reasons=list(r.reasons))
    return out


def verdict(r: dict[str, Any]) -> str:
    if "error" in r:
        return "UNSTABLE"
    if r["steady"] is False:
        up = (r["p_drift_z"] or 0) > 0 or (r["ke_drift_z"] or 0) > 0
        return "HEATS" if up else "COOLS"
    return "ok" if r["converged"] else "-"


def cmd_run() -> None:
    from jamrheo._json import json_safe

    data = json.loads(CACHE.read_text()) if CACHE.exists() else {"setup": {**BASE, **CONTROL}, "runs": {}}
    for mu in MUS:
        for rate in RATES:
            for phi in PHIS:
                for e in ES:
                    k = _key(mu, phi, rate, e)
                    if k in data["runs"]:
                        continue
                    data["runs"][k] = _one(mu, phi, rate, e)
                    tmp = CACHE.with_suffix(".json.tmp")
                    tmp.write_text(json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
                    os.replace(tmp, CACHE)
                    print(k, verdict(data["runs"][k]), flush=True)
    report(data)


def report(data: dict[str, Any], out=sys.stdout) -> None:
    print("| mu | gamma_hat | phi | " + " | ".join(f"e={e:g}" for e in ES) + " |", file=out)
    print("|---" * (3 + len(ES)) + "|", file=out)
    for mu in MUS:
        for rate in RATES:
            for phi in PHIS:
                cells = []
                for e in ES:
                    r = data["runs"].get(_key(mu, phi, rate, e))
                    if r is None:
                        cells.append("")
                        continue
                    v = verdict(r)
                    if v in ("HEATS", "COOLS") and r.get("p_drift") is not None and math.isfinite(r["p_drift"]):
                        v += f" {100 * r['p_drift']:+.2g}%"
                    cells.append(v)
                print(f"| {mu:g} | {rate:g} | {phi:g} | " + " | ".join(cells) + " |", file=out)
    print(
        "\nHEATS/COOLS x%: p's fitted relative change per unit strain over the steady part; "
        "'-': steady, error target not met by the cap",
        file=out,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("run", help="run what is not cached, then print the table")
    sub.add_parser("report", help="print the table from the cache")
    args = ap.parse_args()
    if args.cmd == "run":
        cmd_run()
    else:
        report(json.loads(CACHE.read_text()))


if __name__ == "__main__":
    main()
