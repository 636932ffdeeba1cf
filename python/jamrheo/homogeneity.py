"""Is the sheared flow the homogeneous simple shear the rheology assumes?

Constitutive data (p, tau, eta versus phi and shear rate) only mean something
if the flow in the box is homogeneous: a linear velocity profile, a uniform
density and no crystallisation.  Dense sheared spheres can violate all three
(shear banding, density clustering in the inertial regime, shear-induced
ordering of monodisperse packings), so the driver checks a few snapshots.

Geometry (as in the engine): periodic box ``box = (Lx, Ly, Lz)`` with
Lees-Edwards boundaries, flow along x, gradient along z.  Positions lie in
``[0, L)``; ``offset`` is the x shift of the periodic image *above* the box,
i.e. the image of a particle at ``(x, y, z)`` across the top face is at
``(x + offset, y, z + Lz)``.  The imposed streaming velocity is
``u_x(z) = rate * (z - Lz/2)``.  Lengths are in units of the particle
diameter when ``diameters`` is omitted.

Each check returns one number with a default warning threshold:

=====================  ======================  =============================
check                  function                warn when
=====================  ======================  =============================
shear banding          shear_banding_index     > BANDING_WARN = 0.1
density clustering     clustering_index        > CLUSTERING_WARN = 4.0
crystallisation        steinhardt_q6           > Q6_WARN = 0.2
=====================  ======================  =============================

:func:`check_homogeneity` runs all three on one snapshot.  A run's banding verdict
(:func:`persistent_banding`) asks more of a band: that it persists over the run's last
snapshots.  In quasi-static flow one plastic event can give a single snapshot an index of 1
and the next one 0.05; a band is a departure of the *mean* profile, standing
:data:`BANDING_Z` standard errors (from the snapshot-to-snapshot scatter) from zero.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import sph_harm_y

__all__ = [
    "INHOMOGENEOUS",
    "is_inhomogeneous",
    "BANDING_WARN",
    "BANDING_Z",
    "Banding",
    "persistent_banding",
    "CLUSTERING_WARN",
    "Q6_WARN",
    "MIN_BONDS",
    "Profile",
    "BondOrder",
    "HomogeneityReport",
    "velocity_profile",
    "shear_banding_index",
    "density_profile",
    "clustering_index",
    "neighbour_pairs",
    "bond_order",
    "steinhardt_q6",
    "check_homogeneity",
]

#: Banding: largest deviation of the binned u_x(z) from the imposed line, as a
#: fraction of the velocity difference rate*Lz across the box.  A band that
#: takes all the shear in half the box gives 0.25; a linear profile gives the
#: noise floor ~ std(v') / sqrt(N / nbins) / (rate Lz).
BANDING_WARN = 0.1
#: A band must persist: the mean residual of its slab over the snapshots must lie this many
#: standard errors of that mean (from the scatter between snapshots) from zero.  Fewer than
#: MIN_PERSISTENCE_SNAPSHOTS snapshots cannot show it; the index alone then decides.
BANDING_Z = 3.0
MIN_PERSISTENCE_SNAPSHOTS = 3
#: How a run's warnings begin when its flow was not homogeneous (its verdict, kept in a sweep's
#: ``warnings`` column).
INHOMOGENEOUS = "flow not homogeneous"


def is_inhomogeneous(warnings: str | Sequence[str] | None) -> bool:
    """Whether a run's warnings (its list of messages, or the one text a catalog column keeps)
    hold the verdict that its flow was not homogeneous."""
    if warnings is None:
        return False
    if isinstance(warnings, str):
        return INHOMOGENEOUS in warnings
    return any(INHOMOGENEOUS in w for w in warnings)


#: Clustering: variance of the binned volume across z over its value for
#: independent uniformly placed particles.  An ideal gas gives 1 (chi-square
#: spread, ~ +-0.5 for 8 bins; P(>4) ~ 1e-4), a dense homogeneous liquid far
#: less (its S(0) << 1), a dense slab tens to hundreds.
CLUSTERING_WARN = 4.0
#: Crystallisation: global Q6.  Disordered packings give ~ 1/sqrt(N_bonds)
#: (~0.015 for 2000 spheres); perfect FCC 0.5745, HCP 0.4848, BCC 0.5106.
#: 0.2 is > 10x the noise floor and ~ a third of a single FCC crystal.
Q6_WARN = 0.2

_DEFAULT_NBINS = 8

#: Bond order is judged only where there are bonds to judge: at least
#: MIN_JUDGED_FRACTION of the particles must have MIN_BONDS or more neighbours
#: within the first-shell cutoff (a crystal has 12, a dense liquid 6-8 within
#: 1.2 d, a gas almost none, where a handful of bonds gives any Q6 up to 1).
#: Otherwise Q6 is NaN: cannot judge, and no warning.
MIN_BONDS = 4
MIN_JUDGED_FRACTION = 0.5


class Profile(NamedTuple):
    """A binned profile along z."""

    centres: np.ndarray
    #: Per-bin value (mean velocity, or volume fraction / relative density).
    value: np.ndarray
    #: Per-bin standard error (velocity) or expected random-placement spread
    #: (density).  NaN where undefined.
    err: np.ndarray
    #: Number of particle centres in each bin.
    count: np.ndarray


# --------------------------------------------------------------------------
# helpers


def _check_lz(Lz: float, nbins: int) -> None:
    if not (np.isfinite(Lz) and Lz > 0):
        raise ValueError(f"Lz must be positive, got {Lz}")
    if int(nbins) != nbins or nbins < 2:
        raise ValueError(f"nbins must be an integer >= 2, got {nbins}")


def _bin_index(z: np.ndarray, Lz: float, nbins: int) -> np.ndarray:
    k = np.floor(np.mod(z, Lz) / Lz * nbins).astype(np.intp)
    return np.clip(k, 0, nbins - 1)  # mod can round up to Lz itself


def _centres(Lz: float, nbins: int) -> np.ndarray:
    return (np.arange(nbins) + 0.5) * (Lz / nbins)


# --------------------------------------------------------------------------
# velocity profile and shear banding


def velocity_profile(z, vx, Lz: float, nbins: int = _DEFAULT_NBINS) -> Profile:
    """Mean streamwise velocity in ``nbins`` equal slabs along z.

    ``err`` is the standard error ``std(vx) / sqrt(count)`` of each slab
    (NaN with fewer than two particles, ``value`` NaN when empty).  Several
    snapshots may be concatenated; their errors are then optimistic by the
    time correlation between snapshots.
    """
    _check_lz(Lz, nbins)
    z = np.asarray(z, dtype=float).ravel()
    vx = np.asarray(vx, dtype=float).ravel()
    if z.shape != vx.shape:
        raise ValueError("z and vx must have the same length")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(vx))):
        raise ValueError("velocity_profile: z and vx must be finite")
    k = _bin_index(z, Lz, nbins)
    count = np.bincount(k, minlength=nbins)
    s1 = np.bincount(k, vx, minlength=nbins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s1 / count
        dev = vx - mean[k]
        var = np.bincount(k, dev * dev, minlength=nbins) / (count - 1)
        err = np.sqrt(var / count)
    err = np.where(count >= 2, err, np.nan)
    mean = np.where(count >= 1, mean, np.nan)
    return Profile(_centres(Lz, nbins), mean, err, count)


def shear_banding_index(z, vx, rate: float, Lz: float, nbins: int = _DEFAULT_NBINS) -> float:
    """Departure of the velocity profile from the imposed linear one.

    With ``u_k`` the mean vx in slab k (centre ``z_k``) and residuals
    ``r_k = u_k - rate (z_k - Lz/2)``,

        index = max_k |r_k - r0| / (|rate| Lz),

    where ``r0`` is the count-weighted mean residual (a uniform drift of the
    whole box is not banding).  The slope is not fitted: Lees-Edwards fixes
    the mean gradient, so any local departure from the imposed line is what
    matters.  0 for homogeneous shear, 0.25 if all the shear sits in half the
    box, 0.5 for a sharp slip plane; warn above :data:`BANDING_WARN`.
    Empty slabs are ignored.
    """
    if not (np.isfinite(rate) and rate != 0.0):
        raise ValueError("shear_banding_index needs a finite non-zero shear rate")
    res = _residuals(z, vx, rate, Lz, nbins)
    if res is None:
        raise ValueError("shear_banding_index: no particles")
    return float(np.nanmax(np.abs(res)))


def _residuals(z, vx, rate: float, Lz: float, nbins: int) -> np.ndarray | None:
    """Each slab's ``r_k - r0`` of :func:`shear_banding_index` over ``|rate| Lz`` (NaN where a
    slab is empty), or None without particles: what both banding measures are made of."""
    prof = velocity_profile(z, vx, Lz, nbins)
    ok = prof.count > 0
    if not ok.any():
        return None
    r = prof.value - rate * (prof.centres - 0.5 * Lz)
    r0 = np.average(r[ok], weights=prof.count[ok])
    return np.where(ok, r - r0, np.nan) / (abs(rate) * Lz)


class Banding(NamedTuple):
    """The banding of several snapshots: ``index`` of their mean residual profile (as
    :func:`shear_banding_index`), and ``z``, that slab's mean over its standard error from the
    snapshot-to-snapshot scatter (NaN below ``MIN_PERSISTENCE_SNAPSHOTS`` snapshots)."""

    index: float
    z: float
    snapshots: int

    def banded(self, warn: float = BANDING_WARN, z_crit: float = BANDING_Z) -> bool:
        """Past the threshold, and persistent where persistence can be judged."""
        return self.index > warn and (math.isnan(self.z) or self.z > z_crit)

    def describe(self) -> str:
        if math.isnan(self.z):
            return f"{self.snapshots} snapshot(s), persistence not judged"
        return f"{self.z:.1f} standard errors over {self.snapshots} snapshots"


def persistent_banding(snapshots: Sequence[tuple], rate: float, Lz: float, nbins: int = _DEFAULT_NBINS) -> Banding:
    """Banding of the mean velocity profile over ``snapshots`` (pairs ``(z, vx)``), and how
    far the largest departure stands from the scatter between snapshots (see :class:`Banding`)."""
    if not (np.isfinite(rate) and rate != 0.0):
        raise ValueError("persistent_banding needs a finite non-zero shear rate")
    rows = [r for z, vx in snapshots if (r := _residuals(z, vx, rate, Lz, nbins)) is not None]
    if not rows:
        raise ValueError("persistent_banding: no particles")
    res = np.array(rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an always-empty slab
        mean = np.nanmean(res, axis=0)
    k = int(np.nanargmax(np.abs(mean)))
    col = res[:, k][np.isfinite(res[:, k])]
    z = math.nan
    if col.size >= MIN_PERSISTENCE_SNAPSHOTS:
        se = float(np.std(col, ddof=1)) / math.sqrt(col.size)
        z = abs(float(mean[k])) / se if se > 0 else math.inf
    return Banding(abs(float(mean[k])), z, len(rows))


# --------------------------------------------------------------------------
# density profile and clustering


def _cap_cumulative(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Volume of a sphere of radius r (centre 0) below the plane z = t."""
    s = np.clip(t, -r, r)
    return np.pi * (r * r * (s + 2.0 * r / 3.0) - s * s * s / 3.0)


def _slab_volumes(z: np.ndarray, radius: np.ndarray, Lz: float, nbins: int) -> np.ndarray:
    """(N, nbins) volume of each sphere inside each periodic slab."""
    edges = np.linspace(0.0, Lz, nbins + 1)
    cum = np.zeros((z.size, nbins + 1))
    for m in (-1.0, 0.0, 1.0):  # periodic images; needs radius < Lz
        cum += _cap_cumulative(edges[None, :] - (z[:, None] + m * Lz), radius[:, None])
    return np.diff(cum, axis=1)


def _random_slab_variance(radius: np.ndarray, Lz: float, nbins: int) -> float:
    """Var of the volume in one slab if the centres were iid uniform in z.

    Var = sum_i (E[g_i^2] - (v_i / nbins)^2), with g_i(z) the volume of
    sphere i inside the slab when its centre is at z; E over z by a midpoint
    rule (g is piecewise cubic, C1: the error is negligible).  For many
    distinct radii, E[g^2] (smooth in r) is interpolated from 65 nodes.
    """
    grid_n = 64 * nbins
    zg = (np.arange(grid_n) + 0.5) * (Lz / grid_n)
    uniq, mult = np.unique(radius, return_counts=True)
    nodes = uniq if uniq.size <= 65 else np.linspace(uniq[0], uniq[-1], 65)
    r = nodes[:, None]
    g = np.zeros((nodes.size, grid_n))
    for m in (-1.0, 0.0, 1.0):
        shift = zg[None, :] + m * Lz
        g += _cap_cumulative(Lz / nbins - shift, r) - _cap_cumulative(-shift, r)
    eg2 = np.mean(g * g, axis=1)
    if nodes is not uniq:
        eg2 = np.interp(uniq, nodes, eg2)
    v = 4.0 / 3.0 * np.pi * uniq**3
    return float(np.sum(mult * (eg2 - (v / nbins) ** 2)))


def _radii(z: np.ndarray, diameters, Lz: float) -> np.ndarray:
    if not np.all(np.isfinite(z)):
        raise ValueError("z must be finite")
    d = np.broadcast_to(np.asarray(diameters, dtype=float), z.shape)
    if np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("diameters must be positive and finite")
    if np.any(d >= Lz):
        raise ValueError("particles must be smaller than the box height")
    return 0.5 * d


def density_profile(z, diameters, Lz: float, nbins: int = _DEFAULT_NBINS, area: float | None = None) -> Profile:
    """Solid volume in ``nbins`` equal slabs along z.

    Each sphere's volume is split exactly between the slabs it overlaps
    (spherical caps, periodic in z), so the profile is not noisy at the
    particle scale.  ``value`` is the local volume fraction if ``area`` (=
    Lx*Ly) is given, else the slab volume divided by its mean (1 = uniform).
    ``err`` is the spread expected for independent uniformly placed centres,
    in the same units.  ``diameters`` may be a scalar.
    """
    _check_lz(Lz, nbins)
    z = np.asarray(z, dtype=float).ravel()
    if z.size == 0:
        raise ValueError("density_profile: no particles")
    radius = _radii(z, diameters, Lz)
    vol = _slab_volumes(z, radius, Lz, nbins).sum(axis=0)
    sd = math.sqrt(max(_random_slab_variance(radius, Lz, nbins), 0.0))
    if area is not None:
        scale = 1.0 / (area * Lz / nbins)
    else:
        scale = nbins / vol.sum()
    count = np.bincount(_bin_index(z, Lz, nbins), minlength=nbins)
    return Profile(_centres(Lz, nbins), vol * scale, np.full(nbins, sd * scale), count)


def clustering_index(z, diameters, Lz: float, nbins: int = _DEFAULT_NBINS) -> float:
    """Variance of the slab volume along z relative to random placement.

        index = mean_k (V_k - <V>)^2 / Var_random(V_k),

    with ``V_k`` the solid volume in slab k (exact cap partition, see
    :func:`density_profile`) and ``Var_random`` its variance if the same
    spheres had iid uniform centres.  ~1 for an ideal gas, << 1 for a dense
    homogeneous packing (excluded volume suppresses long-wavelength density
    fluctuations), >> 1 for a slab or cluster; warn above
    :data:`CLUSTERING_WARN`.  The index grows with N at fixed density
    contrast: it measures statistically significant inhomogeneity.
    """
    _check_lz(Lz, nbins)
    z = np.asarray(z, dtype=float).ravel()
    if z.size == 0:
        raise ValueError("clustering_index: no particles")
    radius = _radii(z, diameters, Lz)
    vol = _slab_volumes(z, radius, Lz, nbins).sum(axis=0)
    ref = _random_slab_variance(radius, Lz, nbins)
    obs = float(np.mean((vol - vol.mean()) ** 2))
    if ref <= 0.0:
        return 0.0 if obs <= 0.0 else float("inf")
    return obs / ref


# --------------------------------------------------------------------------
# neighbours with Lees-Edwards images


def _box3(box: Sequence[float]) -> np.ndarray:
    b = np.asarray(box, dtype=float).ravel()
    if b.shape != (3,) or np.any(~np.isfinite(b)) or np.any(b <= 0):
        raise ValueError(f"box must be three positive lengths (Lx, Ly, Lz), got {box}")
    return b


def _wrap_le(pos: np.ndarray, box: np.ndarray, offset: float) -> np.ndarray:
    """Map positions into the primary box, shifting x by the offset per z crossing."""
    p = np.array(pos, dtype=float, copy=True)
    for _ in range(2):  # second pass catches values that round onto L
        nz = np.floor(p[:, 2] / box[2])
        p[:, 2] -= nz * box[2]
        p[:, 0] -= nz * offset
        p[:, :2] -= np.floor(p[:, :2] / box[:2]) * box[:2]
    xy = p[:, :2]
    xy[xy >= box[:2]] = 0.0  # x == Lx after rounding is the same point as 0
    return p


def neighbour_pairs(positions, box: Sequence[float], offset: float, rcut: float, diameters=None):
    """All pairs closer than a cutoff under Lees-Edwards minimum image.

    Returns ``(i, j, rij)`` with ``i < j`` for pairs inside the box and
    ``rij = r_j - r_i`` (nearest image), each pair exactly once.  Without
    ``diameters`` the cutoff is the absolute distance ``rcut``; with them a
    pair is kept if ``|rij| < rcut * (d_i + d_j) / 2``.

    x and y are plain periodic (cKDTree ``boxsize``); the sheared z direction
    is handled with ghosts: particles within the search radius of the bottom
    face are copied above the top face at ``(x + offset, y, z + Lz)``.  Only
    one side is copied, so a pair straddling the z faces is found once, via
    the top particle and the bottom particle's ghost.  The search radius must
    be below half of every box length so that the nearest image is unique.
    """
    b = _box3(box)
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {pos.shape}")
    if not np.all(np.isfinite(pos)) or not np.isfinite(offset):
        raise ValueError("positions and offset must be finite")
    n = pos.shape[0]
    if diameters is None:
        dia = None
        rmax = float(rcut)
    else:
        dia = np.broadcast_to(np.asarray(diameters, dtype=float), (n,))
        rmax = float(rcut) * float(dia.max()) if n else 0.0
    if not rmax > 0:
        raise ValueError("cutoff must be positive")
    if rmax >= 0.5 * b.min():
        raise ValueError(f"search radius {rmax:g} must be < half the smallest box length")
    empty = (np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 3)))
    if n < 2:
        return empty

    p = _wrap_le(pos, b, offset)
    low = np.nonzero(p[:, 2] < rmax)[0]
    ghost = p[low].copy()
    ghost[:, 2] += b[2]
    ghost[:, 0] = np.mod(ghost[:, 0] + offset, b[0])
    ghost[ghost[:, 0] >= b[0], 0] = 0.0
    aug = np.vstack([p, ghost])
    orig = np.concatenate([np.arange(n), low])
    # z is not periodic in the tree: the extra 2*rmax guarantees that the
    # tree's own wrap in z never brings two points within rmax.
    tree = cKDTree(aug, boxsize=[b[0], b[1], b[2] + 3.0 * rmax])
    pr = tree.query_pairs(rmax, output_type="ndarray")
    if pr.size == 0:
        return empty
    a, c = pr[:, 0], pr[:, 1]
    keep = (a < n) | (c < n)  # ghost-ghost pairs duplicate real bottom pairs
    a, c = a[keep], c[keep]
    d = aug[c] - aug[a]
    d[:, :2] -= np.round(d[:, :2] / b[:2]) * b[:2]
    i, j = orig[a], orig[c]
    if dia is not None:
        ok = np.einsum("ij,ij->i", d, d) < (rcut * 0.5 * (dia[i] + dia[j])) ** 2
        i, j, d = i[ok], j[ok], d[ok]
    swap = i > j
    d[swap] *= -1.0
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    order = np.lexsort((j, i))
    return i[order], j[order], d[order]


# --------------------------------------------------------------------------
# bond-orientational order


@dataclass(frozen=True)
class BondOrder:
    """Steinhardt bond-orientational order of one configuration."""

    l: int
    #: Global Q_l over all bonds (Steinhardt, Nelson & Ronchetti 1983).
    Q: float
    #: Mean of the per-particle q_l (particles with at least one bond).
    q_local_mean: float
    #: Per-particle q_l (NaN for particles without neighbours).
    q_local: np.ndarray
    n_bonds: int
    n_particles: int
    #: False when too few particles have MIN_BONDS neighbours (then Q and
    #: q_local_mean are NaN: bond order cannot be judged).
    judged: bool = True


def bond_order(
    positions, box: Sequence[float], offset: float = 0.0, cutoff: float = 1.2, diameters=None, l: int = 6
) -> BondOrder:
    """Global and local Steinhardt order parameter Q_l.

    Bonds join particles closer than ``cutoff`` times their mean diameter
    (``cutoff`` in length units, i.e. diameters, if ``diameters`` is None),
    found with Lees-Edwards minimum image (:func:`neighbour_pairs`).  With
    ``Q_lm = <Y_lm(r_hat)>`` over all bonds,

        Q_l = sqrt(4 pi / (2l + 1) sum_m |Q_lm|^2).

    Reference values (l = 6, first shell): FCC 0.5745, HCP 0.4848, BCC (8+6
    neighbours) 0.5106; an isotropic liquid ~ 1/sqrt(N_bonds).  The local
    variant averages ``q_l(i)``, computed from each particle's own bonds; it
    does not vanish for a liquid (~0.3-0.4) and detects local order even
    between differently oriented crystallites, which the global Q_l averages
    away.  1.2 diameters sits between the first (1.0) and second (1.41) FCC
    shells and near the first minimum of g(r) of dense random packings.
    """
    if l < 0 or int(l) != l:
        raise ValueError("l must be a non-negative integer")
    pos = np.asarray(positions, dtype=float)
    i, j, d = neighbour_pairs(pos, box, offset, cutoff, diameters)
    n = pos.shape[0]
    nb = i.size
    if nb == 0:
        return BondOrder(l, float("nan"), float("nan"), np.full(n, np.nan), 0, n, False)
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    theta = np.arccos(np.clip(d[:, 2] / r, -1.0, 1.0))
    phi = np.arctan2(d[:, 1], d[:, 0])
    m = np.arange(-l, l + 1)[:, None]
    y = sph_harm_y(l, m, theta[None, :], phi[None, :])  # (2l+1, nb)
    norm = 4.0 * np.pi / (2 * l + 1)

    qlm = y.mean(axis=1)
    big_q = math.sqrt(norm * float(np.sum(np.abs(qlm) ** 2)))

    # Each bond counts for both ends; seen from j the bond is -r, Y -> (-1)^l Y.
    sign = -1.0 if l % 2 else 1.0
    ends = np.concatenate([i, j])
    nn = np.bincount(ends, minlength=n)
    ysum = np.empty((2 * l + 1, n), dtype=complex)
    for k in range(2 * l + 1):
        w = np.concatenate([y[k], sign * y[k]])
        ysum[k] = np.bincount(ends, w.real, minlength=n) + 1j * np.bincount(ends, w.imag, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        q_i = np.sqrt(norm * np.sum(np.abs(ysum) ** 2, axis=0)) / nn
    q_i = np.where(nn > 0, q_i, np.nan)
    if np.count_nonzero(nn >= MIN_BONDS) < MIN_JUDGED_FRACTION * n:
        return BondOrder(l, float("nan"), float("nan"), q_i, int(nb), n, False)
    return BondOrder(l, big_q, float(np.nanmean(q_i)), q_i, int(nb), n)


def steinhardt_q6(positions, box: Sequence[float], offset: float = 0.0, cutoff: float = 1.2, diameters=None) -> float:
    """Global Steinhardt Q6 with Lees-Edwards images (see :func:`bond_order`).

    NaN (cannot judge) if fewer than half the particles have :data:`MIN_BONDS`
    neighbours.  Warn above :data:`Q6_WARN`.
    """
    return bond_order(positions, box, offset, cutoff, diameters, 6).Q


# --------------------------------------------------------------------------
# all checks at once


@dataclass(frozen=True)
class HomogeneityReport:
    """The three homogeneity indices of a snapshot and any warnings."""

    banding_index: float
    clustering_index: float
    q6: float
    q6_local: float
    nbins: int
    warnings: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.warnings


def check_homogeneity(
    positions,
    velocities,
    diameters,
    box: Sequence[float],
    offset: float,
    rate: float,
    nbins: int | None = None,
    cutoff: float = 1.2,
    banding_warn: float = BANDING_WARN,
    clustering_warn: float = CLUSTERING_WARN,
    q6_warn: float = Q6_WARN,
) -> HomogeneityReport:
    """Banding, clustering and Q6 of one snapshot against their thresholds.

    ``velocities`` are lab-frame (streaming included).  ``nbins`` defaults to
    slabs about two mean diameters thick (between 2 and 20), thin enough to
    resolve a band and thick enough to hold a few hundred particles in a
    2000-particle box.
    """
    b = _box3(box)
    pos = np.asarray(positions, dtype=float)
    vel = np.asarray(velocities, dtype=float)
    if pos.shape != vel.shape or pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError("positions and velocities must both have shape (N, 3)")
    dia = np.broadcast_to(np.asarray(diameters, dtype=float), (pos.shape[0],))
    if nbins is None:
        nbins = int(np.clip(b[2] // (2.0 * dia.mean()), 2, 20))
    z = np.mod(pos[:, 2], b[2])
    band = shear_banding_index(z, vel[:, 0], rate, b[2], nbins)
    clus = clustering_index(z, dia, b[2], nbins)
    bo = bond_order(pos, b, offset, cutoff, dia, 6)
    warn = []
    if band > banding_warn:
        warn.append(f"shear banding: index {band:.3g} > {banding_warn:g}")
    if clus > clustering_warn:
        warn.append(f"density clustering: index {clus:.3g} > {clustering_warn:g}")
    if bo.judged and bo.Q > q6_warn:  # NaN (cannot judge) never warns
        warn.append(f"crystallisation: Q6 {bo.Q:.3g} > {q6_warn:g}")
    return HomogeneityReport(band, clus, bo.Q, bo.q_local_mean, int(nbins), tuple(warn))
