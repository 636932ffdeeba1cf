#!/usr/bin/env python3
"""Which pressure form could fit every campaign point?  Three forms fitted per mu, side by side.

* ``blend``: the refit's own form (`jamrheo.analysis.refit`, 11 constants a mu): three
  asymptotes joined by power-mean blends, free exponents, corrections to scaling;
* ``dilatancy``: phi = phi_c + B p^(1/a) - A I^alpha (1 + c I) (6 constants; p solved from it): the
  hard-sphere dilatancy law phi_c - phi ~ I^alpha plus a compression term, with no blend;
* ``collapse``: ln p = a ln|d| + S(ln g - b ln|d|) + c d on each side of phi_c, S a smooth
  piecewise-linear function (K kinks, softplus) of the scaling variable: the crossover's shape
  left free (5 + 2 (K + 2) constants).

Each is a weighted least-squares fit of ln p with a 3-5 % floor on the weights (as the refit);
several starts, the best kept.  Prints max and rms misfit of p, the points within 10 % and
those beyond noise (past 10 % and 2 stated standard errors), per mu.

    python bench/refit_forms.py [--mu 0,0.5,1] [--kinks 5]     # about 5 minutes on one core
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
RECORDS = ROOT / "bench/results/reproduction/points"


def load_table():
    from jamrheo.analysis.table import load

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the left-out inhomogeneous points are named in the refit's docs
        return load(RECORDS, where={"contact": "hooke", "e": 0.7, "n": 2000})


def blend(t) -> tuple[np.ndarray, int]:
    from jamrheo.analysis import refit

    rp, _ = refit._fit_one_mu(t, "hooke")
    return np.exp(rp.part.law.log_pressure(rp.part.values(t.mu), t.phi, t.rate)), len(rp.part.vector())


def _dilatancy_lnp(th, phi, g):
    """The root in ln p of phi_c + B p^(1/a) - A I^alpha (1 + c I) = phi, by bisection."""
    phic, ln_b, inv_a, ln_a, alpha, c = th
    lo, hi = np.full(phi.shape, -45.0), np.full(phi.shape, 8.0)
    for _ in range(70):
        m = 0.5 * (lo + hi)
        li = np.log(g) - 0.5 * m
        f = phic + np.exp(ln_b + inv_a * m) - np.exp(ln_a + alpha * li) * (1.0 + c * np.exp(li)) - phi
        up = f > 0
        hi, lo = np.where(up, m, hi), np.where(up, lo, m)
    return 0.5 * (lo + hi)


def dilatancy(t) -> tuple[np.ndarray, int]:
    rel, y = t.p_err / t.p, np.log(t.p)
    sig = np.sqrt(rel**2 + 0.05**2)
    best = None
    for phic0 in np.linspace(t.phi.min() + 0.08, t.phi.max() - 0.02, 7):
        for inv_a in (1.0, 1.5, 2.0):
            r = least_squares(
                lambda th: (_dilatancy_lnp(th, t.phi, t.rate) - y) / sig,
                [phic0, 2.0, inv_a, -1.77, 1.0, 0.0],
                bounds=([0.5, -20, 0.1, -20, 0.1, -0.5], [0.7, 20, 5, 10, 3, 50]),
                max_nfev=300,
                x_scale="jac",
            )
            if best is None or r.cost < best.cost:
                best = r
    return np.exp(_dilatancy_lnp(best.x, t.phi, t.rate)), best.x.size


def _kinked(x, th, knots, h):
    z = (x[:, None] - knots[None, :]) / h
    return th[0] + th[1] * x + np.sum(th[None, 2:] * h * np.logaddexp(0.0, z), axis=1)


def collapse(t, kinks: int) -> tuple[np.ndarray, int]:
    rel, y = t.p_err / t.p, np.log(t.p)
    sig = np.sqrt(rel**2 + 0.03**2)
    n = 2 + kinks
    best = None
    for phic0 in np.linspace(np.quantile(t.phi, 0.4), np.quantile(t.phi, 0.8), 5):
        for a0, b0 in ((1.0, 1.5), (0.6, 1.3)):
            d0 = t.phi - phic0
            x0 = np.log(t.rate) - b0 * np.log(np.maximum(np.abs(d0), 1e-6))
            if np.sum(d0 < 0) < 5 or np.sum(d0 >= 0) < 5:
                continue
            kl = np.quantile(x0[d0 < 0], np.linspace(0.1, 0.9, kinks))
            ku = np.quantile(x0[d0 >= 0], np.linspace(0.1, 0.9, kinks))
            hl, hu = (kl[-1] - kl[0]) / kinks / 2, (ku[-1] - ku[0]) / kinks / 2

            def lnp(th, kl=kl, ku=ku, hl=hl, hu=hu):
                d = t.phi - th[0]
                ad = np.maximum(np.abs(d), 1e-6)
                x = np.log(t.rate) - th[2] * np.log(ad)
                lo = th[1] * np.log(ad) + _kinked(x, th[5 : 5 + n], kl, hl) + th[3] * d
                up = th[1] * np.log(ad) + _kinked(x, th[5 + n :], ku, hu) + th[4] * d
                return np.where(d < 0, lo, up)

            th0 = np.concatenate(
                [[phic0, a0, b0, 0.0, 0.0], [np.log(0.03), 2.0], np.zeros(kinks), [np.log(0.3), 0.0], np.zeros(kinks)]
            )
            r = least_squares(lambda th: (lnp(th) - y) / sig, th0, max_nfev=2000, x_scale="jac")
            if best is None or r.cost < best[0].cost:
                best = (r, lnp)
    r, lnp = best
    return np.exp(lnp(r.x)), r.x.size


def line(name: str, model: np.ndarray, k: int, t) -> str:
    m = model / t.p - 1.0
    a, rel = np.abs(m), t.p_err / t.p
    return (
        f"| {name} | {k} | {a.max():.1%} | {np.sqrt(np.mean(m**2)):.1%} | {np.sum(a <= 0.1)} / {a.size} | "
        f"{np.sum((a > 0.1) & (a > 2 * rel))} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mu", default="0,0.1,0.3,0.5,1")
    ap.add_argument("--kinks", type=int, default=5)
    a = ap.parse_args(argv)
    table = load_table()
    print("| mu | form | constants | p max | p rms | within 10 % | beyond noise |")
    print("|---|---|---|---|---|---|---|")
    for mu in (float(x) for x in a.mu.split(",")):
        t = table.for_mu(mu)
        for name, (model, k) in (
            ("blend", blend(t)),
            ("dilatancy", dilatancy(t)),
            (f"collapse K={a.kinks}", collapse(t, a.kinks)),
        ):
            print(f"| {mu:g} " + line(name, model, k, t), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
