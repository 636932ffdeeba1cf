#!/usr/bin/env python3
"""Is a refit misfit the model's or the data's?  Re-run chosen campaign points with other seeds.

Where the refit misses a campaign point by more than 10 % while the point's stated error is a
few per cent, either the form is wrong there or one run of that flow does not pin its mean to
10 %.  The campaign has one seed a point; this runs the same state point and run control with
seeds 2, 3, ... and puts their p beside the campaign's seed 1 and the refit's value.

    python bench/refit_seed_check.py run [--seeds 2,3] [--workers 1]   # cache: bench/results/refit_seed_check.json
    python bench/refit_seed_check.py report [--model FILE]              # the table (docs/refit.md)
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from campaign_seeds import campaign_record, rerun

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "bench/results/refit_seed_check.json"
MODEL = ROOT / "bench/results/model_fit.json"
#: (mu, phi, rate): the strip below phi_c(1) where the refit's residual alternates in sign from
#: rate to rate, and one point at mu = 0.5 for comparison.
POINTS = [
    (1.0, 0.566, 1e-2),
    (1.0, 0.571, 1e-2),
    (1.0, 0.566, 3.2e-3),
    (1.0, 0.571, 3.2e-3),
    (0.5, 0.572, 3.2e-2),
    (0.5, 0.577, 1e-2),
    # the intermittent points at phi_c at the lowest rate, which every form misses by 30-300 %
    (1.0, 0.581, 1e-4),
    (0.5, 0.587, 1e-4),
]


def _key(mu: float, phi: float, rate: float) -> str:
    return f"mu={mu:g} phi={phi:g} rate={rate:g}"


def cmd_run(a: argparse.Namespace) -> None:
    done = json.loads(OUT.read_text()) if OUT.exists() else {}
    seeds = [int(s) for s in a.seeds.split(",")]
    jobs = []
    for mu, phi, rate in POINTS:
        rec = campaign_record(mu, phi, rate)
        have = {r["seed"] for r in done.get(_key(mu, phi, rate), {}).get("runs", [])}
        jobs += [((mu, phi, rate), (rec, s)) for s in seeds if s not in have]
    with ProcessPoolExecutor(a.workers) as pool:
        futs = [(pt, pool.submit(rerun, job)) for pt, job in jobs]
        for (mu, phi, rate), f in futs:
            r = f.result()
            entry = done.setdefault(_key(mu, phi, rate), {"mu": mu, "phi": phi, "rate": rate, "runs": []})
            entry["runs"].append(r)
            OUT.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
            print(f"{_key(mu, phi, rate)} seed {r['seed']}: p={r['p']:.4g} +- {r['p_err'] / r['p']:.1%}", flush=True)


def cmd_report(a: argparse.Namespace) -> None:
    from jamrheo.analysis.refit import GlobalModel

    done = json.loads(OUT.read_text())
    gm = GlobalModel.from_json(a.model)
    print(
        "| mu | phi | gamma_hat | p, seed 1 (campaign) | p, other seeds | seed scatter (std/mean) | "
        "refit | refit / seed 1 - 1 | refit / seed mean - 1 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for mu, phi, rate in POINTS:
        e = done.get(_key(mu, phi, rate))
        if not e:
            continue
        rec = campaign_record(mu, phi, rate)["result"]
        ps = [rec["p"]] + [r["p"] for r in sorted(e["runs"], key=lambda r: r["seed"])]
        model = gm.evaluate(phi, mu, rate).p
        others = ", ".join(
            f"{r['p']:.4g} ({r['p_err'] / r['p']:.1%})" for r in sorted(e["runs"], key=lambda r: r["seed"])
        )
        sd = statistics.stdev(ps) / statistics.mean(ps) if len(ps) > 1 else math.nan
        print(
            f"| {mu:g} | {phi:g} | {rate:g} | {rec['p']:.4g} ({rec['p_err'] / rec['p']:.1%}) | {others} | {sd:.1%} | "
            f"{model:.4g} | {model / rec['p'] - 1:+.1%} | {model / statistics.mean(ps) - 1:+.1%} |"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--seeds", default="2,3")
    r.add_argument("--workers", type=int, default=1)
    rp = sub.add_parser("report")
    rp.add_argument("--model", default=str(MODEL), help="refit model file (default: the blend's)")
    a = ap.parse_args(argv)
    {"run": cmd_run, "report": cmd_report}[a.cmd](a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
