"""How much of the Verlet list's sweep would a list of near pairs save? (issue 10, a lever sized before building)

Each force pass sweeps every Verlet pair to find the touching ones. A second, shorter list of the pairs within
a gap delta (rebuilt by a full sweep whenever the particles may have closed delta, as the Verlet list is rebuilt
when they may have closed the skin) would make the sweep visit C pairs a step plus the whole list V once every
L steps. This script measures C / V and L at the scenes a sweep spends its time in, from a sheared state:

    python bench/near_pairs.py [--strain 1] [--seed 1]

L is bounded as such a list would have to bound it: each step adds the largest non-affine displacement of any
particle (2x, for the two particles of a pair) and the affine one across a pair (rate * reach * dt).
"""

from __future__ import annotations

import argparse

import numpy as np

import jamrheo
from jamrheo.homogeneity import neighbour_pairs

SCENES = [  # (phi, mu, rate, n): the standard scene, the two inertial points of auto's validation, Z ~ 6
    (0.60, 0.5, 1e-3, 2000),
    (0.565, 0.1, 3.2e-3, 1000),
    (0.545, 1.0, 1e-2, 1000),
    (0.64, 0.5, 1e-3, 2000),
]
GAPS = (0.005, 0.01, 0.02, 0.03, 0.05)


def gaps(x: np.ndarray, box: np.ndarray, offset: float, d: float, reach: float) -> np.ndarray:
    """Surface gaps of every pair within `reach` of contact (Lees-Edwards minimum image, jamrheo.homogeneity)."""
    _, _, rij = neighbour_pairs(x, box, offset, d + reach)
    return np.linalg.norm(rij, axis=1) - d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strain", type=float, default=1.0, help="strain sheared before the count")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(f"{'scene':28s} {'V':>6s} {'touch':>6s}  " + "  ".join(f"C/V(<{g})" for g in GAPS))
    for phi, mu, rate, n in SCENES:
        s = jamrheo.Simulation(n=n, phi=phi, mu=mu, shear_rate=rate, seed=args.seed)
        s.run_strain(args.strain)
        x, v, box, d, dt = s.positions, s.velocities, s.box, s.diameters[0], s.dt
        skin = 0.1 * d
        g = gaps(x, box, s.offset, d, skin)
        u = v.copy()
        u[:, 0] -= rate * (x[:, 2] - box[2] / 2)  # peculiar velocity
        step = 2 * np.linalg.norm(u, axis=1).max() * dt + abs(rate) * (d + skin) * dt
        fracs = [np.mean(g < dl) for dl in GAPS]
        life = [dl / step for dl in GAPS]
        visit = [f + 1 / max(L, 1.0) for f, L in zip(fracs, life, strict=True)]
        name = f"phi {phi} mu {mu} rate {rate:g} N {n}"
        print(f"{name:28s} {len(g):6d} {np.mean(g < 0):6.2f}  " + "  ".join(f"{f:9.2f}" for f in fracs))
        print(f"{'':28s} {'':6s} {'':6s}  " + "  ".join(f"L={L:7.1f}" for L in life) + "  (steps a near list lasts)")
        best = int(np.argmin(visit))
        print(
            f"{'':28s} least sweep visited: {visit[best]:.2f} of today's, at gap {GAPS[best]} "
            f"(largest non-affine step {np.linalg.norm(u, axis=1).max() * dt:.2e} d)"
        )


if __name__ == "__main__":
    main()
