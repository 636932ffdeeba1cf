"""Where the mean overlap passes the paper's validity bound 0.07 d, from the reproduction's records.

``python bench/softness_boundary.py`` reads every record ``bench/results/reproduction/points/*.json.gz``
(read only: a campaign may be writing there), keeps the Hookean e = 0.7 points at N = 2000, and for
each friction mu and rate gamma_hat tabulates the largest phi run and its mean overlap delta/d, the phi
at which delta/d crosses 0.07 (linear interpolation between neighbouring phi), or, where no record
reaches it, the linear extrapolation from the three densest points.  A second table gives, per mu and
phi, the gamma_hat at which delta/d would reach 0.07: a power law delta/d ~ gamma_hat^m through the two
highest rates run, extrapolated.  It writes ``docs/figures/softness_boundary.png`` (mean overlap against
phi per rate, and the boundary in the (phi, gamma_hat) plane) and prints both tables as Markdown.
``--records DIR`` reads another folder, ``--figure PATH`` writes the figure elsewhere, ``--check`` also runs
three N = 250 points beyond the data (mu = 0.5; seconds) to test the extrapolation and marks them.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "bench" / "results" / "reproduction" / "points"
FIGURE = ROOT / "docs" / "figures" / "softness_boundary.png"
BOUND = 0.07  # jamrheo.run.MAX_MEAN_OVERLAP; the paper's "delta/d ~ pd/k <~ 0.07" (Sec. II)


def load(folder: Path) -> dict[float, dict[float, list[tuple[float, float]]]]:
    """mu -> rate -> sorted [(phi, mean overlap)], seeds averaged, for Hooke, e = 0.7, N = 2000."""
    acc: dict[tuple[float, float, float], list[float]] = collections.defaultdict(list)
    for f in sorted(folder.glob("*.json.gz")):
        with gzip.open(f, "rt") as fh:
            d: dict[str, Any] = json.load(fh)
        c, r = d["config"], d["result"]
        if c["contact"] != "hooke" or c["n"] != 2000 or c.get("e") != 0.7 or r.get("mean_overlap") is None:
            continue
        acc[(c["mu"], abs(c["rate"]), round(c["phi"], 4))].append(float(r["mean_overlap"]))
    out: dict[float, dict[float, list[tuple[float, float]]]] = collections.defaultdict(dict)
    for (mu, rate, phi), v in acc.items():
        out[mu].setdefault(rate, []).append((phi, float(np.mean(v))))
    for mu in out:
        for rate in out[mu]:
            out[mu][rate].sort()
    return out


def crossing_phi(points: list[tuple[float, float]]) -> tuple[float, str]:
    """phi where the mean overlap reaches BOUND, and how it was found ('interpolated' / 'extrapolated')."""
    phi = np.array([p for p, _ in points])
    ov = np.array([o for _, o in points])
    above = np.nonzero(ov >= BOUND)[0]
    if above.size:
        i = int(above[0])
        if i == 0:
            return float(phi[0]), "at or below the first phi"
        t = (BOUND - ov[i - 1]) / (ov[i] - ov[i - 1])
        return float(phi[i - 1] + t * (phi[i] - phi[i - 1])), "interpolated"
    slope, icpt = np.polyfit(phi[-3:], ov[-3:], 1)
    return (float((BOUND - icpt) / slope) if slope > 0 else math.inf), "extrapolated"


#: The two rates the power law goes through (the grid's highest).
TOP_RATES = (0.032, 0.1)
#: Points run beyond the data (``--check``) to test the extrapolation: mu = 0.5, N = 250,
#: the engine's overlap limit raised to 0.6 so that the start survives these rates.
CHECKS = ((0.60, 0.15), (0.60, 0.30), (0.66, 0.25))


def crossing_rate(by_rate: dict[float, list[tuple[float, float]]], phi: float) -> float:
    """gamma_hat where delta/d reaches BOUND at this phi: power law through the TOP_RATES points there."""
    have = sorted((rate, dict(pts)[phi]) for rate, pts in by_rate.items() if phi in dict(pts))
    if len(have) < 2 or not all(math.isclose(h[0], t) for h, t in zip(have[-2:], TOP_RATES, strict=True)):
        return math.nan
    (r1, o1), (r2, o2) = have[-2], have[-1]
    m = math.log(o2 / o1) / math.log(r2 / r1)
    return r2 * (BOUND / o2) ** (1.0 / m) if m > 0 else math.inf


def tables(data: dict[float, dict[float, list[tuple[float, float]]]]) -> str:
    lines = [
        "| mu | gamma_hat | points | largest phi run | mean delta/d there | phi where delta/d = 0.07 |",
        "|---|---|---|---|---|---|",
    ]
    for mu in sorted(data):
        for rate in sorted(data[mu], reverse=True):
            pts = data[mu][rate]
            if len(pts) < 3:
                continue
            phi_x, how = crossing_phi(pts)
            lines.append(
                f"| {mu:g} | {rate:.2g} | {len(pts)} | {pts[-1][0]:.3f} | {pts[-1][1]:.3g} | {phi_x:.2f} ({how}) |"
            )
    lines += [
        "",
        "| mu | phi | gamma_hat where delta/d = 0.07 (power law through 3.2e-2 and 1e-1) | exponent m |",
        "|---|---|---|---|",
    ]
    for mu in sorted(data):
        phis = sorted({p for pts in data[mu].values() for p, _ in pts})
        step = max(1, len(phis) // 5)
        for phi in sorted(set(phis[::step]) | {phis[-1]}):
            g = crossing_rate(data[mu], phi)
            have = sorted((r, dict(p)[phi]) for r, p in data[mu].items() if phi in dict(p))
            if not math.isfinite(g):
                continue
            m = math.log(have[-1][1] / have[-2][1]) / math.log(have[-1][0] / have[-2][0])
            lines.append(f"| {mu:g} | {phi:.3f} | {g:.2g} | {m:.2f} |")
    return "\n".join(lines)


def run_checks() -> list[tuple[float, float, float]]:
    """(phi, gamma_hat, measured mean overlap) of the CHECKS points (a few seconds)."""
    import warnings

    import jamrheo

    out = []
    for phi, rate in CHECKS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", jamrheo.JamrheoWarning)
            r = jamrheo.shear(n=250, phi=phi, mu=0.5, rate=rate, max_overlap=0.6, max_strain=2.0, seed=1)
        out.append((phi, rate, r.mean_overlap))
    return out


def figure(
    data: dict[float, dict[float, list[tuple[float, float]]]], path: Path, checks: list[tuple[float, float, float]]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = sorted(data)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.4))
    cmap = plt.get_cmap("viridis")
    mu_ref = 0.5 if 0.5 in data else mus[0]
    rates = sorted(r for r in data[mu_ref] if len(data[mu_ref][r]) >= 3)
    for i, rate in enumerate(rates):
        phi, ov = zip(*data[mu_ref][rate], strict=True)
        a.semilogy(phi, ov, "o-", ms=3, color=cmap(i / max(1, len(rates) - 1)), label=f"gamma_hat = {rate:.2g}")
    a.axhline(BOUND, color="k", ls="--", lw=1)
    a.text(
        0.5,
        BOUND * 0.9,
        "0.07 d: the paper's bound",
        fontsize=8,
        va="top",
        ha="center",
        transform=a.get_yaxis_transform(),
    )
    a.set_xlabel("phi")
    a.set_ylabel("mean overlap delta/d")
    a.set_title(f"mu = {mu_ref:g} (Hooke, e = 0.7, N = 2000)")
    a.legend(fontsize=7)
    for j, mu in enumerate(mus):
        phis = sorted({p for pts in data[mu].values() for p, _ in pts})
        g = [crossing_rate(data[mu], p) for p in phis]
        ok = [(p, x) for p, x in zip(phis, g, strict=True) if math.isfinite(x)]
        if ok:
            b.semilogy(*zip(*ok, strict=True), "-", color=f"C{j}", label=f"mu = {mu:g}: delta/d = 0.07 (extrapolated)")
        pts = [(p, r) for r, v in data[mu].items() for p, _ in v]
        b.semilogy(*zip(*pts, strict=True), ".", ms=2, color=f"C{j}", alpha=0.5)
    for phi, rate, ov in checks:
        mark = "^" if ov > BOUND else "v"
        b.semilogy([phi], [rate], mark, color="k", ms=7, mfc="none")
        b.annotate(f"{ov:.3f}", (phi, rate), textcoords="offset points", xytext=(6, -3), fontsize=7)
    b.set_xlabel("phi")
    b.set_ylabel("gamma_hat")
    b.set_title(
        "boundary (dots: N = 2000 records, all below 0.07;\ntriangles: N = 250 checks at mu = 0.5, delta/d noted)",
        fontsize=9,
    )
    b.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--records", type=Path, default=RECORDS, help="folder of *.json.gz records (read only)")
    ap.add_argument("--figure", type=Path, default=FIGURE, help="where to write the figure")
    ap.add_argument("--check", action="store_true", help="also run the CHECKS points beyond the data (seconds)")
    args = ap.parse_args()
    data = load(args.records)
    n = sum(len(p) for by in data.values() for p in by.values())
    print(f"{n} state points (seeds averaged) from {args.records}\n")
    print(tables(data))
    checks = run_checks() if args.check else []
    if checks:
        print("\n| check (mu = 0.5, N = 250) | phi | gamma_hat | measured delta/d |\n|---|---|---|---|")
        for phi, rate, ov in checks:
            print(f"| {'beyond' if ov > BOUND else 'below'} | {phi:.2f} | {rate:g} | {ov:.4f} |")
    figure(data, args.figure, checks)
    print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
