"""Where homogeneous shear stops being homogeneous in the reproduction's runs, and whether a small
polydispersity keeps monodisperse frictionless spheres from ordering.

    python bench/homogeneity_map.py run       # the polydisperse runs (~15 CPU minutes), cached
    python bench/homogeneity_map.py report    # the map and the table (docs/stability.md)
    python bench/homogeneity_map.py recheck [--write]   # rerun the flagged campaign points with
                                                        # today's detectors; --write updates their verdicts

The map comes from the campaign's records (bench/results/reproduction/points): every Hookean
N = 2000, e = 0.7 run, its banding index, its clustering index and its global Q6, each against
the threshold of the run's own warning (jamrheo.homogeneity). The runs repeat the two
monodisperse points that crystallised (mu = 0, phi 0.686 at gamma_hat 3.2e-4 and phi 0.671 at
1e-4) with the campaign's seed, run to the strain the monodisperse runs used (their caps, 10 and 6),
at polydispersity (relative half-width of the
uniform diameter distribution) 0.1 and 0.2, i.e. a standard deviation of 5.8 % and 11.5 %.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "bench" / "results" / "reproduction" / "points"
OUT = ROOT / "bench" / "results" / "homogeneity_map.json"
FIGURE = ROOT / "docs" / "figures" / "homogeneity_map.png"
#: The crystallised campaign points, with the campaign's strain caps at their rates.
POINTS = {
    "phi0.686 3.2e-4": {"phi": 0.686, "rate": 3.2e-4, "max_strain": 10.0},
    "phi0.671 1e-4": {"phi": 0.671, "rate": 1e-4, "max_strain": 6.0},
}
POLY = (0.1, 0.2)
KEEP = ("p", "p_err", "tau", "z", "strain", "converged", "banding_index", "clustering_index", "q6", "cpu_s")


def _campaign() -> list[dict]:
    from jamrheo.sweep.records import read_records

    rows = read_records(RECORDS)
    return [r for r in rows if r["contact"] == "hooke" and r["n"] == 2000 and r["e"] == 0.7]


def one(state: dict, poly: float) -> dict:
    import warnings

    from jamrheo import shear

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = shear(
            phi=state["phi"],
            rate=state["rate"],
            mu=0.0,
            n=2000,
            polydispersity=poly,
            rel_err=0.02,
            min_strain=state["max_strain"],  # the whole strain the monodisperse run used: ordering takes time
            max_strain=state["max_strain"],
        )
    s = res.summary()
    return {k: s[k] for k in KEEP if k in s}


def load() -> dict:
    return json.loads(OUT.read_text()) if OUT.exists() else {}


def cmd_run(args: argparse.Namespace) -> None:
    done = load()
    todo = [(name, poly) for name in POINTS for poly in POLY if f"{name} poly={poly:g}" not in done]
    with ProcessPoolExecutor(args.workers) as ex:
        futs = {ex.submit(one, POINTS[name], poly): (name, poly) for name, poly in todo}
        for f in as_completed(futs):
            name, poly = futs[f]
            done[f"{name} poly={poly:g}"] = f.result()
            OUT.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
            r = done[f"{name} poly={poly:g}"]
            print(f"{name} poly={poly:g}: p={r['p']:.4g} Q6={r['q6']:.3f} banding={r['banding_index']:.3f}", flush=True)


def cmd_report(args: argparse.Namespace) -> None:
    from jamrheo.homogeneity import BANDING_WARN, CLUSTERING_WARN, Q6_WARN, is_inhomogeneous

    rows = _campaign()
    lim = {"banding_index": BANDING_WARN, "clustering_index": CLUSTERING_WARN, "q6": Q6_WARN}
    bad = [r for r in rows if is_inhomogeneous(r.get("warnings"))]
    print(f"{len(rows)} campaign runs; {len(bad)} with an inhomogeneous verdict (thresholds {lim}):")
    print("| mu | phi | gamma_hat | banding | clustering | Q6 | p | p at the next rate up |")
    print("|---|---|---|---|---|---|---|---|")
    for r in sorted(bad, key=lambda r: (r["mu"], r["phi"], r["rate"])):
        up = [u for u in rows if u["mu"] == r["mu"] and u["phi"] == r["phi"] and u["rate"] > r["rate"]]
        nxt = min(up, key=lambda u: u["rate"]) if up else None
        print(
            f"| {r['mu']:g} | {r['phi']:.3f} | {r['rate']:.2g} | {r['banding_index']:.3f} | "
            f"{r['clustering_index']:.3g} | {r['q6']:.3f} | {r['p']:.3g} | "
            + (f"{nxt['p']:.3g} at {nxt['rate']:.2g}" if nxt else "-")
            + " |"
        )
    q6 = np.array([r["q6"] for r in rows], dtype=float)
    band = np.array([r["banding_index"] for r in rows], dtype=float)
    ok = np.array([r not in bad for r in rows])
    print(
        f"\nthe other {ok.sum()} runs: Q6 median {np.nanmedian(q6[ok]):.3f}, max {np.nanmax(q6[ok]):.3f}; "
        f"banding median {np.nanmedian(band[ok]):.3f}, max {np.nanmax(band[ok]):.3f}"
    )
    done = {k: v for k, v in load().items() if k != "recheck"}
    print("\n| point | polydispersity | p | Q6 | banding | converged | strain |")
    print("|---|---|---|---|---|---|---|")
    for name, st in POINTS.items():
        (mono,) = [r for r in rows if r["mu"] == 0 and r["phi"] == st["phi"] and r["rate"] == st["rate"]]
        for poly, r in [(0.0, mono)] + [(p, done.get(f"{name} poly={p:g}")) for p in POLY]:
            if r is None:
                continue
            print(
                f"| mu 0, {name} | {poly:g} | {r['p']:.3g} | {r['q6']:.3f} | {r['banding_index']:.3f} | "
                f"{bool(r['converged'])} | {r['strain']:.3g} |"
            )
    _figure(rows, lim)
    print(f"\nwrote {FIGURE}")


def _figure(rows: list[dict], lim: dict) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from jamrheo.homogeneity import is_inhomogeneous

    mus = sorted({r["mu"] for r in rows})
    fig = Figure(figsize=(2.4 * len(mus) + 1.2, 2.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(mus), sharey=True)
    for k, mu in enumerate(mus):
        ax = axes[k]
        sel = [r for r in rows if r["mu"] == mu]
        ratio = [max((r.get(n) or 0) / v for n, v in lim.items() if not math.isnan(r.get(n) or 0)) for r in sel]
        sc = ax.scatter(
            [r["phi"] for r in sel],
            [r["rate"] for r in sel],
            c=np.minimum(ratio, 3.0),
            cmap="RdYlBu_r",
            vmin=0,
            vmax=3,
            s=14,
        )
        flagged = [r for r in sel if is_inhomogeneous(r.get("warnings"))]
        ax.scatter([r["phi"] for r in flagged], [r["rate"] for r in flagged], marker="x", color="k", s=30)
        ax.set_yscale("log")
        ax.set_title(rf"$\mu = {mu:g}$", fontsize=9)
        ax.set_xlabel(r"$\phi$")
        if k == 0:
            ax.set_ylabel(r"$\hat\gamma$")
    fig.colorbar(sc, ax=list(axes), label="largest index / threshold (x: inhomogeneous)", shrink=0.9)
    fig.savefig(FIGURE, dpi=110)


def _recheck_one(path: str) -> dict:
    import gzip
    import warnings

    from jamrheo import shear
    from jamrheo.config import RunControl, ShearConfig

    with gzip.open(path, "rt", encoding="utf-8") as fh:
        rec = json.load(fh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = shear(ShearConfig.from_dict(rec["config"]), control=RunControl.from_dict(rec["control"]))
    new = res.summary()
    old = rec["result"]
    return {
        "path": path,
        "key": rec["key"],
        "same_run": new["p"] == old["p"] and new["tau"] == old["tau"] and new["steps"] == old["steps"],
        "old": {k: old[k] for k in ("banding_index", "homogeneous", "warnings")},
        "new": {k: new[k] for k in ("banding_index", "homogeneous", "warnings")},
        "state": {k: rec["config"][k] for k in ("phi", "rate", "mu")},
    }


def cmd_recheck(args: argparse.Namespace) -> None:
    """Rerun every campaign point whose verdict was inhomogeneous with today's detectors (the
    same trajectory, bit for bit: checked), and with --write put the new verdict into its record
    and into the campaign catalog; the physics results are untouched."""
    import gzip

    from jamrheo.homogeneity import is_inhomogeneous

    flagged = []
    for path in sorted(RECORDS.glob("*.json.gz")):
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            rec = json.load(fh)
        if is_inhomogeneous(rec["result"].get("warnings")):
            flagged.append(str(path))
    done = load()
    got = done.setdefault("recheck", {})
    todo = [p for p in flagged if Path(p).name not in got]
    print(f"{len(flagged)} flagged records, {len(todo)} to rerun", flush=True)
    with ProcessPoolExecutor(args.workers) as ex:
        for r in ex.map(_recheck_one, todo):
            got[Path(r["path"]).name] = {k: v for k, v in r.items() if k != "path"}
            OUT.write_text(json.dumps(done, indent=1, sort_keys=True) + "\n")
            print(
                f"{r['state']} same run {r['same_run']}: {r['old']['warnings']} -> {r['new']['warnings']}", flush=True
            )
    if args.write:
        _write_verdicts(got)


def _write_verdicts(got: dict) -> None:
    import gzip

    from jamrheo.catalog import Catalog

    db = RECORDS.parent / "runs.sqlite"
    cat = Catalog(db) if db.exists() else None
    for name, r in got.items():
        if not r["same_run"]:
            print(f"{name}: the rerun is not the same run; verdict left as it was")
            continue
        path = RECORDS / name
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            rec = json.load(fh)
        rec["result"].update(r["new"])
        rec["provenance"]["homogeneity_rechecked"] = "bench/homogeneity_map.py recheck (persistent banding)"
        tmp = path.with_suffix(".tmp")
        with gzip.open(tmp, "wt", encoding="utf-8") as fh:
            json.dump(rec, fh, allow_nan=False)
        tmp.replace(path)
        if cat is not None:
            cat.finish(rec["key"], {**rec["result"], "series": rec["series"]})
    if cat is not None:
        cat.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--workers", type=int, default=2)
    sub.add_parser("report")
    rc = sub.add_parser("recheck")
    rc.add_argument("--workers", type=int, default=2)
    rc.add_argument("--write", action="store_true", help="put the new verdicts into the records and the catalog")
    args = ap.parse_args()
    {"run": cmd_run, "report": cmd_report, "recheck": cmd_recheck}[args.cmd](args)


if __name__ == "__main__":
    main()
