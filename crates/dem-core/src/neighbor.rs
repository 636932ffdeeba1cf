//! Cell lists feeding a Verlet half list (pairs i < j within r_i + r_j + skin),
//! with the tangential history stored beside each pair.
//!
//! Rebuild rule. Under shear the lab-frame displacement is dominated by the
//! streaming flow, which says nothing about pair approach. Each particle
//! accumulates its non-affine displacement u_i = int (v_i - rate z_i e_x) dt
//! (continuous across Lees-Edwards crossings). The separation of any pair then
//! changes by u_i - u_j + rate int dz_ij dt e_x, and a pair can only come into
//! contact after its z separation is below the cutoff, so the list stays exact
//! while 2 max|u| + rate (2 r_max + skin) (t - t_build) < skin.
//! Brute-force detection in the tests checks this at every step.

use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::parallel::Team;
use crate::particles::Particles;
use rayon::prelude::*;

/// Particles per parallel task: fixed, so the split never depends on the
/// thread count.
pub const PARTICLE_CHUNK: usize = 256;

#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// First particle of each pair.
    pub pi: Vec<u32>,
    /// Second particle (pj > pi), rows sorted by (pi, pj).
    pub pj: Vec<u32>,
    /// Start of particle i's row in the pair arrays (length n + 1).
    pub row_start: Vec<u32>,
    /// Tangential displacement per pair (empty for frictionless runs).
    pub history: Vec<Vector>,
    /// Particle blocks of the force pass (bounds, see `block_bounds`).
    pub blocks: Vec<usize>,
    /// Cross pairs: pairs whose second member lies in a later block than the
    /// first. Block b's, ascending, are `cross[cross_start[b]..cross_start[b + 1]]`.
    pub cross: Vec<u32>,
    pub cross_start: Vec<u32>,
    /// The cross pairs in which particle j is second, ascending (CSR via
    /// `cross_in_start`): what j's block adds once every block is done.
    pub cross_in: Vec<u32>,
    pub cross_in_start: Vec<u32>,
    pub skin: Real,
    /// Time of the last rebuild.
    pub built_at: Real,
    pub rebuilds: u64,
    max_j: u32,
}

/// Uniform cells of at least the cutoff in each direction, three or more a
/// side wherever the side holds three cutoffs.
struct CellGrid {
    n: [usize; 3],
    size: Vector,
    start: Vec<u32>,
    members: Vec<u32>,
    /// Position components and radius of `members[k]` at k: a run of cells
    /// reads its candidates from contiguous memory.
    xs: Vec<Real>,
    ys: Vec<Real>,
    zs: Vec<Real>,
    rs: Vec<Real>,
}

impl CellGrid {
    fn build(p: &Particles, bx: &ShearBox, cutoff: Real) -> Self {
        // Cells at least the cutoff wide, but no more cells than particles: in a
        // dilute gas, cutoff-sized cells would make the grid itself the cost.
        let ncap = p.len().max(27) as Real;
        let dense = bx.l.x * bx.l.y * bx.l.z / (cutoff * cutoff * cutoff);
        let cell = if dense > ncap {
            cutoff * (dense / ncap).cbrt()
        } else {
            cutoff
        };
        let l = [bx.l.x, bx.l.y, bx.l.z];
        let mut n = l.map(|side| ((side / cell).floor() as usize).max(1));
        // The floors keep the grid at <= ncap cells unless a side shorter
        // than one cell is rounded up to one (a very elongated box): then
        // coarsen the longest side until the grid is a few cells per particle.
        let most = 8 * ncap as usize;
        while n[0].saturating_mul(n[1]).saturating_mul(n[2]) > most {
            let k = (0..3).max_by_key(|&k| n[k]).unwrap_or(0);
            n[k] = (n[k] / 2).max(1);
        }
        // A scan visits three rows of a side: with fewer it visits one twice
        // (a coarse dilute grid in a flat box; `row_of` drops the repeats).
        // Three rows then, each at least the cutoff wide where the side allows
        // (a run's box does, `config::check_box_side`; a preparation's may not).
        for k in 0..3 {
            if n[k] < 3 && l[k] >= 3.0 * cutoff {
                n[k] = 3;
            }
        }
        let size = Vector::new(
            bx.l.x / n[0] as Real,
            bx.l.y / n[1] as Real,
            bx.l.z / n[2] as Real,
        );
        let ncell = n[0] * n[1] * n[2];
        let cell_of: Vec<u32> =
            p.x.iter()
                .map(|x| Self::index(n, size, *x) as u32)
                .collect();
        // Members of a cell in ascending particle order.
        let (start, members) = bucket(&cell_of, ncell);
        let pick = |f: &dyn Fn(usize) -> Real| members.iter().map(|&j| f(j as usize)).collect();
        let (xs, ys, zs) = (
            pick(&|j| p.x[j].x),
            pick(&|j| p.x[j].y),
            pick(&|j| p.x[j].z),
        );
        let rs = pick(&|j| p.radius[j]);
        CellGrid {
            n,
            size,
            start,
            members,
            xs,
            ys,
            zs,
            rs,
        }
    }

    #[inline]
    fn coord(n: usize, size: Real, x: Real) -> usize {
        floor_isize(x / size).clamp(0, n as isize - 1) as usize
    }

    #[inline]
    fn index(n: [usize; 3], size: Vector, x: Vector) -> usize {
        let cx = Self::coord(n[0], size.x, x.x);
        let cy = Self::coord(n[1], size.y, x.y);
        let cz = Self::coord(n[2], size.z, x.z);
        (cz * n[1] + cy) * n[0] + cx
    }
}

/// Counting sort of the indices 0..keys.len() by key (keys < nbins): returns
/// CSR offsets (nbins + 1) and the indices, ascending within each bin.
fn bucket(keys: &[u32], nbins: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; nbins + 1];
    for &c in keys {
        start[c as usize + 1] += 1;
    }
    for c in 0..nbins {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; keys.len()];
    for (i, &c) in keys.iter().enumerate() {
        items[fill[c as usize] as usize] = i as u32;
        fill[c as usize] += 1;
    }
    (start, items)
}

/// Bounds of the particle blocks of the force pass: contiguous index ranges
/// of equal size, as many as z slabs at least two cutoffs thick (a power of
/// two, at most 64). The preparation orders particles z-major, so a block is
/// about a slab and few pairs cross from one block to another. Depends on the
/// system only, never on the thread count: the blocks fix how force sums
/// associate (see `forces::block_forces`).
pub fn block_bounds(n: usize, lz: Real, reach: Real) -> Vec<usize> {
    let slabs = (lz / (2.0 * reach)).floor().clamp(1.0, 64.0) as usize;
    let nb = (1usize << slabs.ilog2()).min(n.max(1));
    (0..=nb).map(|b| b * n / nb).collect()
}

/// `x.floor() as isize` (saturating, NaN to 0) without the libm call that
/// baseline x86-64 makes of `floor`: truncate, then step down where that
/// went up.
#[inline(always)]
fn floor_isize(x: Real) -> isize {
    let t = x as isize;
    if (t as Real) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `c.rem_euclid(n)`: one conditional shift for the cells next to the
/// grid, an integer division (tens of cycles) only beyond them.
#[inline(always)]
fn wrap_cell(c: isize, n: usize) -> usize {
    let n = n as isize;
    let w = if c < 0 {
        c + n
    } else if c >= n {
        c - n
    } else {
        c
    };
    if (0..n).contains(&w) {
        w as usize
    } else {
        c.rem_euclid(n) as usize
    }
}

/// k in `c = w + k n` (w = `wrap_cell(c, n)`): how many boxes along a side a
/// cell index lies; a compare for the cells next to the grid, a division
/// (tens of cycles) only beyond them.
#[inline(always)]
fn boxes_along(c: isize, w: usize, n: usize) -> isize {
    let d = c - w as isize;
    let n = n as isize;
    if d == 0 {
        0
    } else if d == n {
        1
    } else if d == -n {
        -1
    } else {
        d / n
    }
}

/// Distance from `x` to the interval [a, b] (0 inside).
#[inline(always)]
fn gap(x: Real, a: Real, b: Real) -> Real {
    (a - x).max(x - b).max(0.0)
}

/// What `ShearBox::separation` subtracts from the raw separation `x_i - x_j`
/// for a partner in one run of cells: the offset for a z face (`dx_off`), then
/// a box side in x, y, z.
#[derive(Clone, Copy)]
struct RowImage {
    dx_off: Real,
    dx_img: Real,
    dy_img: Real,
    dz_img: Real,
}

/// Append to `out[len..]` the members of `grid` at `cells` that are partners
/// j > i within r_i + r_j + skin, reading their positions from the cell-ordered
/// copies; returns the new length.  The separation is `separation`'s, in the
/// same operations and order (so the same bits) for every partner within the
/// cutoff, whose image the run fixes: no branch per candidate.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scan_run(
    i: usize,
    xi: Vector,
    ri: Real,
    skin: Real,
    grid: &CellGrid,
    cells: std::ops::Range<usize>,
    img: RowImage,
    out: &mut Vec<u32>,
    mut len: usize,
) -> usize {
    if out.len() < len + cells.len() {
        out.resize(len + cells.len(), 0);
    }
    let (xs, ys, zs) = (
        &grid.xs[cells.clone()],
        &grid.ys[cells.clone()],
        &grid.zs[cells.clone()],
    );
    let (rs, js) = (&grid.rs[cells.clone()], &grid.members[cells]);
    for k in 0..js.len() {
        let dx = ((xi.x - xs[k]) - img.dx_off) - img.dx_img;
        let dy = (xi.y - ys[k]) - img.dy_img;
        let dz = (xi.z - zs[k]) - img.dz_img;
        let cut = ri + rs[k] + skin;
        let j = js[k];
        out[len] = j;
        len += ((j as usize > i) & (dx * dx + dy * dy + dz * dz < cut * cut)) as usize;
    }
    len
}

/// Partners j > i of particle i within r_i + r_j + skin, ascending.
fn row_of(
    i: usize,
    p: &Particles,
    bx: &ShearBox,
    grid: &CellGrid,
    skin: Real,
    reach: Real,
    out: &mut Vec<u32>,
) {
    // out[..len] holds the partners found so far; beyond, scratch.
    let mut len = 0;
    let xi = p.x[i];
    let ri = p.radius[i];
    let [nx, ny, nz] = grid.n;
    let cy = CellGrid::coord(ny, grid.size.y, xi.y) as isize;
    let cz = CellGrid::coord(nz, grid.size.z, xi.z) as isize;
    // Rows beyond the cutoff sphere are skipped and the others scanned along
    // the sphere's chord only: a sphere a hair wider than the cutoff, so that
    // rounding in the gaps can never drop a pair (the pair test is exact).
    let r2 = (reach * (1.0 + 1e-9)) * (reach * (1.0 + 1e-9));
    for dz in -1isize..=1 {
        let zc = cz + dz;
        let gz = gap(
            xi.z,
            zc as Real * grid.size.z,
            (zc + 1) as Real * grid.size.z,
        );
        if gz * gz >= r2 {
            continue;
        }
        // Rows across a z face hold particles whose images are shifted by the
        // offset. `dz_img` and `dx_off` are what `ShearBox::separation`
        // subtracts from the raw separation for such a partner (0.0 where it
        // subtracts nothing: `a - 0.0` is `a`, bit for bit).
        let (z, shift, dz_img, dx_off) = if zc < 0 {
            (zc + nz as isize, -bx.offset, -bx.l.z, -bx.offset)
        } else if zc >= nz as isize {
            (zc - nz as isize, bx.offset, bx.l.z, bx.offset)
        } else {
            (zc, 0.0, 0.0, 0.0)
        };
        for dy in -1isize..=1 {
            let yc = cy + dy;
            let gy = gap(
                xi.y,
                yc as Real * grid.size.y,
                (yc + 1) as Real * grid.size.y,
            );
            let h2 = r2 - gz * gz - gy * gy;
            if h2 <= 0.0 {
                continue;
            }
            // x cells covering the chord [x_i - w, x_i + w] in the frame of
            // that row.
            let w = h2.sqrt();
            let xlo = floor_isize((xi.x - shift - w) / grid.size.x);
            let xhi = floor_isize((xi.x - shift + w) / grid.size.x);
            let y = wrap_cell(yc, ny);
            let dy_img = boxes_along(yc, y, ny) as Real * bx.l.y;
            // The row's cells are consecutive in the grid, so the x range
            // is one or (across the x face) two runs of members: scanned
            // without a loop per cell, j > i and the cutoff tested together
            // without a branch.
            let c0 = (z as usize * ny + y) * nx;
            let run = |a: usize, b: usize| {
                &grid.members[grid.start[c0 + a] as usize..grid.start[c0 + b + 1] as usize]
            };
            let mut scan = |m: &[u32]| {
                if out.len() < len + m.len() {
                    out.resize(len + m.len(), 0);
                }
                for &j in m {
                    let (d, _) = bx.separation(xi, p.x[j as usize]);
                    let cut = ri + p.radius[j as usize] + skin;
                    out[len] = j;
                    len += ((j as usize > i) & (d.length_squared() < cut * cut)) as usize;
                }
            };
            if xhi - xlo + 1 >= nx as isize {
                // The chord covers the whole row (a box three cells wide):
                // every member once, the minimum image picks the partner.
                // (Cell by cell, a cell covered twice listed its pairs twice.)
                scan(run(0, nx - 1));
            } else {
                // One run of cells, or two across the x face; in each, every
                // partner within the cutoff is the image the run's cells
                // place it at, which is the minimum image.
                let (a, b) = (wrap_cell(xlo, nx), wrap_cell(xhi, nx));
                let img = |c: isize, w: usize| boxes_along(c, w, nx) as Real * bx.l.x;
                let near = RowImage {
                    dx_off,
                    dx_img: 0.0,
                    dy_img,
                    dz_img,
                };
                let mut fast = |lo: usize, hi: usize, dx_img: Real| {
                    let cells = grid.start[c0 + lo] as usize..grid.start[c0 + hi + 1] as usize;
                    len = scan_run(
                        i,
                        xi,
                        ri,
                        skin,
                        grid,
                        cells,
                        RowImage { dx_img, ..near },
                        out,
                        len,
                    );
                };
                if a <= b {
                    fast(a, b, img(xlo, a));
                } else {
                    fast(a, nx - 1, img(xlo, a));
                    fast(0, b, img(xhi, b));
                }
            }
        }
    }
    out.truncate(len);
    out.sort_unstable();
    // A side under three cutoffs (a preparation's box) keeps fewer than three
    // rows, and the scan visits one of them twice.
    out.dedup();
}

impl NeighborList {
    pub fn new(skin: Real) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Largest pair cutoff: a cell edge must be at least this.
    pub fn reach(p: &Particles, skin: Real) -> Real {
        2.0 * p.max_radius() + skin
    }

    /// True when the list may have missed a pair (see the module docs).
    pub fn needs_rebuild(&self, max_drift: Real, rate: Real, reach: Real, time: Real) -> bool {
        2.0 * max_drift + rate.abs() * reach * (time - self.built_at) >= self.skin
    }

    /// Rebuild from the current positions, carrying the tangential history of
    /// every pair that is in both the old and the new list. Rows are built in
    /// parallel on rayon's current pool.
    pub fn rebuild(&mut self, p: &mut Particles, bx: &ShearBox, time: Real, friction: bool) {
        self.rebuild_with(p, bx, time, friction, None)
    }

    /// `rebuild`, with the rows built by `team` when given (during a run the
    /// pool's workers belong to the team; see `parallel`). The list is the
    /// same either way.
    pub fn rebuild_with(
        &mut self,
        p: &mut Particles,
        bx: &ShearBox,
        time: Real,
        friction: bool,
        team: Option<&Team>,
    ) {
        let n = p.len();
        let reach = Self::reach(p, self.skin);
        let grid = CellGrid::build(p, bx, reach);
        let skin = self.skin;
        let rows: Vec<Vec<u32>> = {
            let p: &Particles = p;
            let chunk_rows = |c: usize| {
                let mut out = Vec::new();
                let mut buf = Vec::new();
                for i in c * PARTICLE_CHUNK..((c + 1) * PARTICLE_CHUNK).min(n) {
                    row_of(i, p, bx, &grid, skin, reach, &mut buf);
                    out.push(buf.len() as u32);
                    out.extend_from_slice(&buf);
                }
                out
            };
            let chunks = n.div_ceil(PARTICLE_CHUNK);
            match team {
                Some(t) => t.map((0..chunks).collect(), chunk_rows),
                None => (0..chunks).into_par_iter().map(chunk_rows).collect(),
            }
        };
        let mut row_start = Vec::with_capacity(n + 1);
        let mut pi = Vec::new();
        let mut pj = Vec::new();
        row_start.push(0u32);
        let mut i = 0u32;
        for chunk in &rows {
            let mut k = 0;
            while k < chunk.len() {
                let len = chunk[k] as usize;
                pj.extend_from_slice(&chunk[k + 1..k + 1 + len]);
                pi.extend(std::iter::repeat_n(i, len));
                row_start.push(pj.len() as u32);
                k += 1 + len;
                i += 1;
            }
        }
        let history = if friction {
            self.transfer_history(&row_start, &pj)
        } else {
            Vec::new()
        };

        let blocks = block_bounds(n, bx.l.z, reach);
        let mut cross = Vec::new();
        let mut cross_start = vec![0u32];
        for b in 0..blocks.len() - 1 {
            let end = blocks[b + 1] as u32;
            for k in row_start[blocks[b]]..row_start[blocks[b + 1]] {
                if pj[k as usize] >= end {
                    cross.push(k);
                }
            }
            cross_start.push(cross.len() as u32);
        }
        // Transpose: for each particle, the cross pairs where it is second,
        // ascending (the bucket sort is stable).
        let keys: Vec<u32> = cross.iter().map(|&k| pj[k as usize]).collect();
        let (cross_in_start, slots) = bucket(&keys, n);
        let cross_in = slots.iter().map(|&s| cross[s as usize]).collect();

        self.max_j = pj.iter().copied().max().unwrap_or(0);
        self.pi = pi;
        self.pj = pj;
        self.row_start = row_start;
        self.history = history;
        self.blocks = blocks;
        self.cross = cross;
        self.cross_start = cross_start;
        self.cross_in = cross_in;
        self.cross_in_start = cross_in_start;
        self.built_at = time;
        self.rebuilds += 1;
        p.drift.iter_mut().for_each(|u| *u = Vector::ZERO);
    }

    /// Merge each new row with the old one (both sorted by partner).
    fn transfer_history(&self, row_start: &[u32], pj: &[u32]) -> Vec<Vector> {
        let mut history = vec![Vector::ZERO; pj.len()];
        if self.history.is_empty() || self.row_start.len() != row_start.len() {
            return history;
        }
        for i in 0..row_start.len() - 1 {
            let (mut a, a_end) = (self.row_start[i] as usize, self.row_start[i + 1] as usize);
            for k in row_start[i] as usize..row_start[i + 1] as usize {
                while a < a_end && self.pj[a] < pj[k] {
                    a += 1;
                }
                if a < a_end && self.pj[a] == pj[k] {
                    history[k] = self.history[a];
                }
            }
        }
        history
    }

    pub fn len(&self) -> usize {
        self.pj.len()
    }

    /// Largest particle index in the list (pj > pi, so the largest pj).
    pub fn max_index(&self) -> usize {
        self.max_j as usize
    }

    pub fn is_empty(&self) -> bool {
        self.pj.is_empty()
    }

    /// Nonzero tangential histories as (i, j, u): what a checkpoint must keep.
    pub fn contact_histories(&self) -> Vec<(u32, u32, Vector)> {
        self.history
            .iter()
            .enumerate()
            .filter(|(_, u)| **u != Vector::ZERO)
            .map(|(k, u)| (self.pi[k], self.pj[k], *u))
            .collect()
    }

    /// Put back histories from a checkpoint; pairs must exist in the list.
    pub fn restore_histories(&mut self, entries: &[(u32, u32, Vector)]) -> Result<(), String> {
        for &(i, j, u) in entries {
            let (s, e) = (
                self.row_start[i as usize] as usize,
                self.row_start[i as usize + 1] as usize,
            );
            match self.pj[s..e].binary_search(&j) {
                Ok(k) => self.history[s + k] = u,
                Err(_) => {
                    return Err(format!(
                        "history for pair ({i}, {j}) but the pair is not within the cutoff"
                    ))
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::{floor_isize, wrap_cell, NeighborList};
    use crate::lees_edwards::ShearBox;
    use crate::math::{Real, Vector};
    use crate::particles::Particles;
    use crate::rng::Rng;

    /// Every pair within r_i + r_j + skin by the minimum image, each once.
    fn brute_force_pairs(p: &Particles, bx: &ShearBox, skin: Real) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let (d, _) = bx.separation(p.x[i], p.x[j]);
                let cut = p.radius[i] + p.radius[j] + skin;
                if d.length_squared() < cut * cut {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    /// The list holds exactly the brute-force pairs (skin pairs included, no
    /// pair twice), over boxes from the smallest allowed (three cutoffs) to
    /// dense and dilute ones, with and without a Lees-Edwards offset and
    /// with unequal radii; particles placed on cell faces and the box edges too.
    #[test]
    fn the_list_is_every_pair_within_the_cutoff_once() {
        let mut rng = Rng::new(11);
        for case in 0..24 {
            let n = [8, 30, 200, 600][case % 4];
            let poly = if case % 3 == 0 { 0.4 } else { 0.0 };
            let skin = [0.1, 0.4, 0.05][case % 3];
            let diameters: Vec<Real> = (0..n).map(|_| 1.0 + poly * (rng.uniform() - 0.5)).collect();
            let mut p = Particles::new(&diameters, 1.0);
            let reach = NeighborList::reach(&p, skin);
            // sides from 3 cutoffs (the smallest allowed) to a dilute box
            let side = |k: usize| reach * [3.0, 3.7, 5.2, 9.0, 14.0][(case + k) % 5];
            let l = Vector::new(side(0), side(1), side(2));
            let mut bx = ShearBox::new(l, 0.1);
            bx.offset = [0.0, 0.37, 0.5 * l.x, l.x - 1e-12][case % 4];
            for (k, x) in p.x.iter_mut().enumerate() {
                let mut u = [rng.uniform(), rng.uniform(), rng.uniform()];
                if k % 7 == 0 {
                    u[k % 3] = 0.0; // on the box face
                }
                *x = Vector::new(u[0] * l.x, u[1] * l.y, u[2] * l.z);
            }
            let mut list = NeighborList::new(skin);
            list.rebuild(&mut p, &bx, 0.0, false);
            let got: Vec<(u32, u32)> = list
                .pi
                .iter()
                .copied()
                .zip(list.pj.iter().copied())
                .collect();
            assert_eq!(
                got,
                brute_force_pairs(&p, &bx, skin),
                "case {case}: n {n}, box {l:?}"
            );
        }
    }

    /// A preparation grows its spheres from nothing: a zero cutoff (points, no
    /// skin) must give an empty list, not a grid of infinitely many cells.
    #[test]
    fn a_zero_cutoff_gives_an_empty_list() {
        let mut p = Particles::new(&[0.0; 50], 1.0);
        let mut rng = Rng::new(3);
        let l = Vector::new(4.0, 0.5, 9.0);
        for x in p.x.iter_mut() {
            *x = Vector::new(
                rng.uniform() * l.x,
                rng.uniform() * l.y,
                rng.uniform() * l.z,
            );
        }
        let mut list = NeighborList::new(0.0);
        list.rebuild(&mut p, &ShearBox::new(l, 0.0), 0.0, false);
        assert!(list.is_empty());
    }

    /// The cell arithmetic's shortcuts are the library functions they stand
    /// in for.
    #[test]
    fn cell_shortcuts_are_floor_and_rem_euclid() {
        let specials = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            2.999_999_999_999,
            -3.000_000_000_001,
            1e18,
            -1e18,
            9.3e18,
            -9.3e18,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let grid = (-4000..4000).map(|k| k as f64 * 0.013_7);
        for x in specials.into_iter().chain(grid) {
            assert_eq!(floor_isize(x), x.floor() as isize, "{x}");
        }
        for n in 1..7usize {
            for c in -30..30isize {
                assert_eq!(wrap_cell(c, n), c.rem_euclid(n as isize) as usize);
            }
        }
    }
}
