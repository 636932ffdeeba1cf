"""Tests of jamrheo.homogeneity: lattices with known Q6, Lees-Edwards images,
synthetic velocity and density profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamrheo.homogeneity import (
    BANDING_WARN,
    BANDING_Z,
    CLUSTERING_WARN,
    Q6_WARN,
    bond_order,
    check_homogeneity,
    clustering_index,
    density_profile,
    neighbour_pairs,
    persistent_banding,
    shear_banding_index,
    steinhardt_q6,
    velocity_profile,
)

# --------------------------------------------------------------------------
# lattices (nearest-neighbour distance 1)


def fcc(n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """n^3 conventional FCC cells; returns positions, box, lattice constant."""
    a = math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = ((cells[:, None, :] + basis[None]) * a).reshape(-1, 3) + 0.1  # off the faces
    return pos, np.full(3, n * a), a


def bcc(n: int) -> tuple[np.ndarray, np.ndarray]:
    a = 2.0 / math.sqrt(3.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0.5]])
    cells = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return ((cells[:, None, :] + basis[None]) * a).reshape(-1, 3) + 0.05, np.full(3, n * a)


def hcp(nx: int, ny: int, nz: int) -> tuple[np.ndarray, np.ndarray]:
    """Orthorhombic HCP cell a x sqrt(3) a x c, four atoms, c axis along z."""
    c = math.sqrt(8.0 / 3.0)
    cell = np.array([1.0, math.sqrt(3.0), c])
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 1 / 6, 0.5], [0, 2 / 3, 0.5]])
    cells = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    pos = ((cells[:, None, :] + basis[None]) * cell).reshape(-1, 3) + 0.05
    return pos, cell * [nx, ny, nz]


def test_fcc_q6_and_bond_count():
    pos, box, _ = fcc(4)
    bo = bond_order(pos, box, 0.0)
    assert bo.Q == pytest.approx(0.57452, abs=1e-3)
    assert bo.q_local_mean == pytest.approx(0.57452, abs=1e-3)
    assert bo.n_bonds == 6 * len(pos)  # 12 neighbours each, every bond once


@pytest.mark.parametrize("lattice, expected", [("bcc", 0.51069), ("hcp", 0.48476)])
def test_other_lattices(lattice, expected):
    pos, box = bcc(5) if lattice == "bcc" else hcp(6, 4, 4)
    assert steinhardt_q6(pos, box, 0.0) == pytest.approx(expected, abs=1e-3)


def test_q6_scales_with_diameter():
    pos, box, _ = fcc(4)
    assert steinhardt_q6(2.0 * pos, 2.0 * box, 0.0, diameters=2.0) == pytest.approx(0.57452, abs=1e-3)


def test_random_points_have_small_q6():
    rng = np.random.default_rng(1)
    box = np.array([12.0, 12.0, 12.0])
    pos = rng.uniform(0, 12.0, (2000, 3))
    bo = bond_order(pos, box, offset=3.7)
    # |Q_lm|^2 of N isotropic bonds ~ 1/N: Q6 ~ 1/sqrt(N_bonds) ~ 0.01.
    assert bo.n_bonds > 5000
    assert bo.Q < 2.0 / math.sqrt(bo.n_bonds) < Q6_WARN
    assert bo.q_local_mean > 0.2  # the local variant does not vanish for disorder


# --------------------------------------------------------------------------
# Lees-Edwards images


@pytest.mark.parametrize("k", [1, -1, 3, 7, -9])
def test_fcc_with_lattice_vector_offset_is_unchanged(k):
    pos, box, a = fcc(4)
    bo = bond_order(pos, box, offset=k * a)
    assert bo.Q == pytest.approx(0.57452, abs=1e-3)
    assert bo.n_bonds == 6 * len(pos)


def test_fcc_with_non_lattice_offset_differs():
    # The offset is really used: a shift that is not a lattice vector breaks
    # the crystal across the z faces and lowers the order.
    pos, box, a = fcc(4)
    assert steinhardt_q6(pos, box, offset=0.37 * a) < 0.55


def test_pair_straddling_z_faces_found_once():
    box = np.array([6.0, 5.0, 7.0])
    off = 2.3
    a = np.array([1.0, 2.0, 0.2])
    b = np.array([1.0 + off + 0.1, 2.0, 6.9])  # next to a's image above
    for shift in (off, off + 5 * box[0], off - 3 * box[0]):
        i, j, d = neighbour_pairs(np.array([a, b]), box, shift, 0.5)
        assert i.tolist() == [0] and j.tolist() == [1]
        np.testing.assert_allclose(d[0], [0.1, 0.0, -0.3], atol=1e-12)
    # Plain periodic images would miss it.
    assert neighbour_pairs(np.array([a, b]), box, 0.0, 0.5)[0].size == 0


def _brute_pairs(pos, box, off, rcut):
    out = {}
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            best = None
            for k in (-1, 0, 1):
                d = pos[j] - pos[i] + np.array([k * off, 0.0, k * box[2]])
                d[:2] -= np.round(d[:2] / box[:2]) * box[:2]
                if best is None or d @ d < best @ best:
                    best = d
            if best @ best < rcut * rcut:
                out[(i, j)] = best
    return out


@pytest.mark.parametrize("seed", range(4))
def test_neighbour_pairs_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    box = rng.uniform(3.0, 5.0, 3)
    pos = rng.uniform(0, 1, (120, 3)) * box
    off = rng.uniform(-10, 10)
    i, j, d = neighbour_pairs(pos, box, off, 1.2)
    ref = _brute_pairs(pos, box, off, 1.2)
    got = {(a, b): v for a, b, v in zip(i.tolist(), j.tolist(), d, strict=True)}
    assert len(got) == i.size  # no duplicates
    assert got.keys() == ref.keys()
    for key, v in ref.items():
        np.testing.assert_allclose(got[key], v, atol=1e-9)


def test_positions_outside_the_box_are_wrapped_with_offset():
    box = np.array([6.0, 5.0, 7.0])
    off = 1.5
    pos = np.array([[1.0, 1.0, 3.0], [1.4, 1.0, 3.2]])
    ref = neighbour_pairs(pos, box, off, 1.0)
    moved = pos + [[off, 0.0, box[2]], [0.0, 2 * box[1], 0.0]]  # same physical points
    got = neighbour_pairs(moved, box, off, 1.0)
    np.testing.assert_allclose(got[2], ref[2], atol=1e-12)


def test_neighbour_validation():
    with pytest.raises(ValueError):
        neighbour_pairs(np.zeros((3, 2)), [5, 5, 5], 0.0, 1.0)
    with pytest.raises(ValueError):
        neighbour_pairs(np.zeros((3, 3)), [5, 5, 2], 0.0, 1.2)  # cutoff > Lz/2
    with pytest.raises(ValueError):
        neighbour_pairs(np.full((3, 3), np.nan), [5, 5, 5], 0.0, 1.0)
    assert neighbour_pairs(np.zeros((1, 3)), [5, 5, 5], 0.0, 1.0)[0].size == 0
    assert math.isnan(steinhardt_q6(np.array([[0.5, 0.5, 0.5], [3.0, 3.0, 3.0]]), [6, 6, 6], 0.0))


# --------------------------------------------------------------------------
# velocity profile and banding

RATE, LZ = 0.1, 10.0


def _particles(rng, n=4000):
    return rng.uniform(0.0, LZ, n)


def test_linear_profile_has_small_banding_index():
    rng = np.random.default_rng(3)
    z = _particles(rng)
    vx = RATE * (z - LZ / 2) + 0.02 * rng.standard_normal(z.size)
    prof = velocity_profile(z, vx, LZ, 8)
    np.testing.assert_allclose(prof.value, RATE * (prof.centres - LZ / 2), atol=4 * prof.err.max())
    assert np.all(prof.err > 0) and prof.count.sum() == z.size
    idx = shear_banding_index(z, vx, RATE, LZ)
    assert idx < 0.02
    # A uniform drift of the box is not banding.
    assert shear_banding_index(z, vx + 0.3, RATE, LZ) == pytest.approx(idx)


@pytest.mark.parametrize("kind", ["band", "two_slopes"])
def test_banded_profile_has_large_index(kind):
    rng = np.random.default_rng(4)
    z = _particles(rng)
    big_u = RATE * LZ
    if kind == "band":  # all shear in the middle half, plugs outside
        u = np.clip(2 * RATE * (z - LZ / 2), -big_u / 2, big_u / 2)
        expected = 0.25
    else:  # lower half sheared 9x faster than the upper half
        u = np.where(z < LZ / 2, 1.8 * RATE * (z - LZ / 2), 0.2 * RATE * (z - LZ / 2))
        expected = 0.2
    vx = u + 0.02 * rng.standard_normal(z.size)
    idx = shear_banding_index(z, vx, RATE, LZ, nbins=10)
    assert idx > BANDING_WARN
    assert idx == pytest.approx(expected, rel=0.25)


def test_velocity_profile_empty_bins_and_validation():
    prof = velocity_profile([0.5, 0.6], [1.0, 3.0], 10.0, 5)
    assert prof.value[0] == 2.0 and np.isnan(prof.value[1:]).all()
    assert np.isnan(prof.err[1:]).all()
    with pytest.raises(ValueError):
        velocity_profile([0.5], [1.0], 10.0, 1)
    with pytest.raises(ValueError):
        shear_banding_index([0.5], [1.0], 0.0, 10.0)


# --------------------------------------------------------------------------
# density profile and clustering


def test_density_profile_conserves_volume():
    rng = np.random.default_rng(5)
    box = np.array([8.0, 8.0, 8.0])
    z = np.concatenate([rng.uniform(0, 8, 300), [0.1, 7.95]])  # spheres cut by the faces
    d = rng.uniform(0.8, 1.2, z.size)
    prof = density_profile(z, d, box[2], 8, area=box[0] * box[1])
    phi = np.sum(np.pi / 6 * d**3) / box.prod()
    assert prof.value.mean() == pytest.approx(phi, rel=1e-12)
    rel = density_profile(z, d, box[2], 8)
    assert rel.value.mean() == pytest.approx(1.0, rel=1e-12)
    assert np.all(rel.err > 0) and rel.count.sum() == z.size


def test_clustering_index_normalisation_ideal_gas():
    # Independent uniform centres: the index is 1 on average by construction.
    rng = np.random.default_rng(6)
    vals = [clustering_index(rng.uniform(0, 12.0, 500), rng.uniform(0.8, 1.2, 500), 12.0, 6) for _ in range(200)]
    assert np.mean(vals) == pytest.approx(1.0, abs=0.15)
    assert np.max(vals) < CLUSTERING_WARN


def test_uniform_lattice_has_tiny_clustering_index():
    pos, box, _ = fcc(4)
    assert clustering_index(pos[:, 2], 1.0, box[2], 4) < 0.05


def test_dense_slab_has_large_clustering_index():
    rng = np.random.default_rng(7)
    lz = 12.0
    z = np.concatenate([rng.uniform(0, lz / 2, 1500), rng.uniform(lz / 2, lz, 500)])
    assert clustering_index(z, 1.0, lz, 6) > 10 * CLUSTERING_WARN


def test_clustering_validation():
    with pytest.raises(ValueError):
        clustering_index([], 1.0, 10.0)
    with pytest.raises(ValueError):
        clustering_index([1.0], -1.0, 10.0)
    with pytest.raises(ValueError):
        density_profile([1.0], 1.0, 0.0)


# --------------------------------------------------------------------------
# all at once


def test_check_homogeneity_flags_crystal_and_band():
    pos, box, a = fcc(4)
    rng = np.random.default_rng(8)
    rate = 0.05
    vel = np.zeros_like(pos)
    vel[:, 0] = rate * (pos[:, 2] - box[2] / 2) + 1e-3 * rng.standard_normal(len(pos))
    rep = check_homogeneity(pos, vel, 1.0, box, 2 * a, rate)
    assert rep.q6 == pytest.approx(0.5745, abs=1e-3)
    assert rep.banding_index < BANDING_WARN and rep.clustering_index < CLUSTERING_WARN
    assert not rep.ok and len(rep.warnings) == 1 and "crystallisation" in rep.warnings[0]

    # Disordered, homogeneous snapshot passes.
    pos = rng.uniform(0, 1, (1500, 3)) * box * [1.5, 1.5, 1.5]
    box2 = box * 1.5
    vel = np.zeros_like(pos)
    vel[:, 0] = rate * (pos[:, 2] - box2[2] / 2)
    rep = check_homogeneity(pos, vel, 1.0, box2, 0.3, rate)
    assert rep.ok, rep.warnings


# --------------------------------------------------------------------------
# a band must persist over the snapshots


def _snapshot(rng, rate: float, Lz: float, kick: float = 0.0, band: bool = False, n: int = 2000):
    """z, vx of n spheres sheared at ``rate`` with velocity noise 0.5 rate Lz / sqrt(n)-ish;
    ``band`` puts all the shear in the middle half; ``kick`` adds one slab-wide burst (a plastic
    event) of that size, in rate Lz units, to one of the six slabs."""
    z = rng.uniform(0, Lz, n)
    if band:  # flat outside [Lz/4, 3Lz/4], all the velocity difference rate Lz in between
        u = rate * Lz * (np.clip((z - Lz / 4) / (Lz / 2), 0, 1) - 0.5)
    else:
        u = rate * (z - Lz / 2)
    vx = u + 0.3 * rate * Lz * rng.standard_normal(n)
    if kick:  # one of six slabs, as the check bins them
        lo = Lz / 6 * rng.integers(0, 6)
        vx[(z > lo) & (z < lo + Lz / 6)] += kick * rate * Lz
    return z, vx


def test_a_persistent_band_is_flagged():
    rng = np.random.default_rng(3)
    rate, Lz = 1e-4, 12.0
    b = persistent_banding([_snapshot(rng, rate, Lz, band=True) for _ in range(8)], rate, Lz, 6)
    assert b.index > 0.15 and b.z > BANDING_Z and b.banded()
    assert "standard errors over 8 snapshots" in b.describe()


def test_one_plastic_burst_is_not_a_band():
    """Quasi-static flow: seven quiet snapshots and one with a burst of 2 rate Lz. Pooling
    them passes the threshold (as the former pooled check did); the mean stands within the
    scatter between snapshots, so it is not a band."""
    rng = np.random.default_rng(5)
    rate, Lz = 1e-4, 12.0
    snaps = [_snapshot(rng, rate, Lz) for _ in range(7)] + [_snapshot(rng, rate, Lz, kick=2.0)]
    pooled = shear_banding_index(
        np.concatenate([s[0] for s in snaps]), np.concatenate([s[1] for s in snaps]), rate, Lz, 6
    )
    b = persistent_banding(snaps, rate, Lz, 6)
    assert pooled > BANDING_WARN and b.index > BANDING_WARN
    assert b.z < BANDING_Z and not b.banded()


def test_too_few_snapshots_are_judged_by_the_index():
    rng = np.random.default_rng(7)
    rate, Lz = 1e-4, 12.0
    b = persistent_banding([_snapshot(rng, rate, Lz, kick=2.0)], rate, Lz, 6)
    assert np.isnan(b.z) and b.snapshots == 1 and b.banded() and "not judged" in b.describe()
    quiet = persistent_banding([_snapshot(rng, rate, Lz) for _ in range(2)], rate, Lz, 6)
    assert quiet.index < BANDING_WARN and not quiet.banded()
    with pytest.raises(ValueError, match="non-zero shear rate"):
        persistent_banding([_snapshot(rng, rate, Lz)], 0.0, Lz, 6)
