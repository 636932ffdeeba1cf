//! The pair loops of one particle block, the innermost part of the force
//! pass (`forces::block_forces` calls them): a sweep that finds the touching
//! pairs, then their forces four at a time through `contact::pair_forces` (the AVX-512 build:
//! eight at a time, `forces/avx512.rs`).
//! Both loops read the particle arrays without bounds checks, relying on what
//! `forces::assert_indexable` checks once per pass.

// Unchecked indexing in the pair loops; see `at` and `assert_indexable`.
#![allow(unsafe_code)]

use super::BlockIn;
use crate::contact::{pair_forces, Body4, Mono, Shape};
use crate::lanes::{per_lane, F4, LANES, V4};
use crate::math::{Real, Vector};

/// Unchecked element read.
/// SAFETY: callers pass indices that `assert_indexable` has bounded.
#[inline(always)]
pub(super) unsafe fn at<T: Copy>(a: &[T], i: usize) -> T {
    debug_assert!(i < a.len());
    unsafe { *a.get_unchecked(i) }
}

/// Unchecked element access for the scatter.
/// SAFETY: as for `at`.
#[inline(always)]
pub(super) unsafe fn at_mut<T>(a: &mut [T], i: usize) -> &mut T {
    debug_assert!(i < a.len());
    unsafe { a.get_unchecked_mut(i) }
}

thread_local! {
    pub(super) static SCRATCH: std::cell::RefCell<Vec<Touch>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A touching pair found by the first sweep: its pair index. The separation
/// is recomputed in the second pass from positions it loads anyway: 4 bytes a
/// pair of scratch instead of 40 keeps large systems out of memory bandwidth.
pub(super) type Touch = u32;

/// First sweep over the pairs `pi`, `pj` (a block's rows): distances only,
/// the indices of touching pairs compacted into `out` without a
/// data-dependent branch, histories of open pairs cleared. Returns their
/// number and, with `OBS`, the spring energy lost by contacts that opened
/// (Hooke only).
#[inline(always)]
pub(super) fn sweep<const FR: bool, const MO: bool, const OBS: bool>(
    inp: BlockIn,
    hist: &mut [Vector],
    kt_lost: Real,
    out: &mut Vec<Touch>,
) -> (usize, Real) {
    let BlockIn {
        b: p,
        mono,
        bx,
        pi,
        pj,
        ..
    } = inp;
    // Grow only: no re-zeroing every step.
    if out.len() < pi.len() {
        out.resize(pi.len(), 0);
    }
    let mut m = 0usize;
    let mut lost = 0.0;
    let out = &mut out[..pi.len()];
    for o in 0..pi.len() {
        // SAFETY: o < pi.len() == pj.len() (== hist.len() with friction) and
        // m <= o; particle indices bounded by `assert_indexable`.
        unsafe {
            let (i, j) = (at(pi, o) as usize, at(pj, o) as usize);
            let (d, _) = bx.separation(at(p.x, i), at(p.x, j));
            let rs = if MO {
                2.0 * mono.r
            } else {
                at(p.radius, i) + at(p.radius, j)
            };
            let touching = d.length_squared() < rs * rs;
            *at_mut(out, m) = o as u32;
            m += touching as usize;
            if FR {
                // Cleared by a bit mask, not a branch: about a third of the
                // pairs are open, in no pattern a predictor can learn.
                let u = at_mut(hist, o);
                // Opaque to the optimiser, which would otherwise turn the
                // mask back into the branch (seen in the disassembly).
                let keep = std::hint::black_box((touching as u64).wrapping_neg());
                let open = Vector::new(mask(u.x, !keep), mask(u.y, !keep), mask(u.z, !keep));
                if OBS {
                    // + 0.0 for a touching pair: lost >= 0, so exact.
                    lost += 0.5 * kt_lost * open.length_squared();
                }
                *u = Vector::new(mask(u.x, keep), mask(u.y, keep), mask(u.z, keep));
            }
        }
    }
    (m, lost)
}

/// `a` where `m` is all ones, +0.0 where it is zero.
#[inline(always)]
fn mask(a: Real, m: u64) -> Real {
    Real::from_bits(a.to_bits() & m)
}

/// Per-particle arrays the force kernel reads (borrowed apart from the force
/// and torque arrays it writes).
#[derive(Clone, Copy)]
pub(super) struct Bodies<'a> {
    pub(super) x: &'a [Vector],
    pub(super) v: &'a [Vector],
    pub(super) w: &'a [Vector],
    pub(super) radius: &'a [Real],
    pub(super) mass: &'a [Real],
}

/// Forces of the touching pairs `touch` (indices into `pi`, `pj`, `hist`,
/// ascending), `LANES` at a time through `pair_forces`; then
/// `emit(k, i, j, &Emitted)` for each pair in `touch` order. Lanes are
/// independent, so how pairs fall into batches never changes a result.
/// Returns the largest delta - max_overlap (r_i + r_j).
#[inline(always)]
pub(super) fn batch_forces<S: Shape, const FR: bool, const MO: bool, E>(
    inp: BlockIn,
    hist: &mut [Vector],
    touch: &[Touch],
    mut emit: E,
) -> Real
where
    E: FnMut(usize, usize, usize, &Emitted),
{
    let BlockIn {
        mat,
        mono,
        b,
        bx,
        pi,
        pj,
        ..
    } = inp;
    let Some(&last) = touch.last() else {
        return Real::NEG_INFINITY;
    };
    let thr = F4::splat(mat.max_overlap);
    // Padded lanes repeat the last pair, which leaves a maximum unchanged.
    let mut excess = F4::splat(Real::NEG_INFINITY);
    let xs = |a: &[Vector], i: &[usize; LANES]| -> V4 {
        // SAFETY: indices bounded by `assert_indexable`.
        let v: [Vector; LANES] = per_lane!(|l| unsafe { at(a, i[l]) });
        V4::from_lanes(v)
    };
    let sc = |a: &[Real], i: &[usize; LANES], c: Real| -> F4 {
        // SAFETY: as above.
        if MO {
            F4::splat(c)
        } else {
            F4(per_lane!(|l| unsafe { at(a, i[l]) }))
        }
    };
    for batch in touch.chunks(LANES) {
        // Short last batch: pad with copies of the last pair, results dropped.
        let k: [usize; LANES] = per_lane!(|l| *batch.get(l).unwrap_or(&last) as usize);
        // SAFETY: k < pair count (from the sweep over these slices).
        let i: [usize; LANES] = per_lane!(|l| unsafe { at(pi, k[l]) } as usize);
        let j: [usize; LANES] = per_lane!(|l| unsafe { at(pj, k[l]) } as usize);
        let body = |ix: &[usize; LANES], c: &Mono| Body4 {
            x: xs(b.x, ix),
            v: xs(b.v, ix),
            w: if FR { xs(b.w, ix) } else { V4::default() },
            r: sc(b.radius, ix, c.r),
            m: sc(b.mass, ix, c.m),
        };
        let (bi, bj) = (body(&i, mono), body(&j, mono));
        let (d, dvx) = bx.separation4(bi.x, bj.x);
        let mut h = if FR { xs(hist, &k) } else { V4::default() };
        let out =
            pair_forces::<F4, S, FR, MO>(mat, mono, &bi, &bj, d, dvx, d.length_squared(), &mut h);
        // The torque factors c (r - delta/2) of both particles, and the
        // overlap excess, in the lanes rather than per pair in the scatter
        // (the same operations).
        let (qi, qj) = if FR {
            (
                out.c.scale(bi.r - out.half_delta),
                out.c.scale(bj.r - out.half_delta),
            )
        } else {
            (V4::default(), V4::default())
        };
        excess = excess.max(out.delta - thr * (bi.r + bj.r));
        for l in 0..batch.len() {
            if FR {
                // SAFETY: as above (hist has one entry per pair with friction).
                unsafe { *at_mut(hist, k[l]) = h.lane(l) };
            }
            let e = Emitted {
                f: out.f.lane(l),
                qi: qi.lane(l),
                qj: qj.lane(l),
                delta: out.delta.0[l],
                dashpot_power: out.dashpot_power.0[l],
                slip_loss: out.slip_loss.0[l],
                d: d.lane(l),
            };
            emit(k[l], i[l], j[l], &e);
        }
    }
    // f64::max ignores NaN in any order, as a running scalar max would.
    excess.0.into_iter().fold(Real::NEG_INFINITY, Real::max)
}

/// What the scatter needs of one touching pair (i, j): the force on i, the
/// torque factors q = c (r - delta/2) of i and j (torques -q_i, -q_j), the
/// overlap, the dissipation terms and the separation r_i - r_j. `R` holds a
/// 3-vector (`Row`).
pub(super) struct Emitted<R = Vector> {
    pub(super) f: R,
    pub(super) qi: R,
    pub(super) qj: R,
    pub(super) delta: Real,
    pub(super) dashpot_power: Real,
    pub(super) slip_loss: Real,
    pub(super) d: Vector,
}

/// A 3-vector as the scatter moves it: `Vector`, or the AVX-512 build's
/// 256-bit row. Each operation is glam's, component by component, with the
/// operands in the same order (`add_to(p)` is `*p += self`).
pub(super) trait Row: Copy {
    fn zero() -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn add_to(self, p: &mut Vector);
    fn sub_from(self, p: &mut Vector);
    /// `*p = self`.
    fn store_to(self, p: &mut Vector);
    fn vector(self) -> Vector;
}

impl Row for Vector {
    #[inline(always)]
    fn zero() -> Vector {
        Vector::ZERO
    }
    #[inline(always)]
    fn add(self, o: Vector) -> Vector {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Vector) -> Vector {
        self - o
    }
    #[inline(always)]
    fn add_to(self, p: &mut Vector) {
        *p += self;
    }
    #[inline(always)]
    fn sub_from(self, p: &mut Vector) {
        *p -= self;
    }
    #[inline(always)]
    fn store_to(self, p: &mut Vector) {
        *p = self;
    }
    #[inline(always)]
    fn vector(self) -> Vector {
        self
    }
}
