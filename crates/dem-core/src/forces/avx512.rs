//! The eight-pair batch loop of the AVX-512 build: `pairs::batch_forces`
//! with eight lanes (`lanes::avx512::F8`) instead of four. The contact law
//! is the same generic `contact::pair_forces`; the pairs, their order and
//! what each emits are those of the four-lane loop, so the bits are too.

// Unchecked indexing and AVX-512 lanes; see the SAFETY notes.
#![allow(unsafe_code)]

use super::pairs::{at, at_mut, Bodies, Emitted, Touch};
use super::BlockIn;
use crate::contact::{pair_forces, Body, Mono, Shape};
use crate::lanes::avx512::{F8, LANES8, V8};
use crate::lanes::{Lanes, V};
use crate::math::{Real, Vector};

/// `pairs::batch_forces` eight pairs at a time.
/// SAFETY: only called from code compiled for (and run on a CPU with)
/// AVX-512F/VL, `forces::block_forces_avx512`; indices bounded as for
/// `batch_forces`.
#[inline(always)]
pub(super) unsafe fn batch_forces8<S: Shape, const FR: bool, const MO: bool, E>(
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
    let thr = F8::splat(mat.max_overlap);
    // Padded lanes repeat the last pair, which leaves a maximum unchanged.
    let mut excess = F8::splat(Real::NEG_INFINITY);
    for batch in touch.chunks(LANES8) {
        // Short last batch: pad with copies of the last pair, results dropped.
        let k: [usize; LANES8] = std::array::from_fn(|l| *batch.get(l).unwrap_or(&last) as usize);
        // SAFETY: k < pair count (from the sweep over these slices).
        let i: [usize; LANES8] = std::array::from_fn(|l| unsafe { at(pi, k[l]) } as usize);
        let j: [usize; LANES8] = std::array::from_fn(|l| unsafe { at(pj, k[l]) } as usize);
        let (bi, bj) = (body::<FR, MO>(&i, mono, &b), body::<FR, MO>(&j, mono, &b));
        let (d, dvx) = bx.separation4(bi.x, bj.x);
        // SAFETY: hist has one entry per pair with friction.
        let mut h = if FR {
            unsafe { V8::gather(hist, &k) }
        } else {
            V::default()
        };
        let out =
            pair_forces::<F8, S, FR, MO>(mat, mono, &bi, &bj, d, dvx, d.length_squared(), &mut h);
        let (qi, qj) = if FR {
            (
                out.c.scale(bi.r - out.half_delta).to_rows(),
                out.c.scale(bj.r - out.half_delta).to_rows(),
            )
        } else {
            ([Vector::ZERO; LANES8], [Vector::ZERO; LANES8])
        };
        excess = excess.max(out.delta - thr * (bi.r + bj.r));
        let f = out.f.to_rows();
        let h = if FR {
            h.to_rows()
        } else {
            [Vector::ZERO; LANES8]
        };
        let d = d.to_rows();
        let (delta, dp, sl) = (
            out.delta.to_array(),
            out.dashpot_power.to_array(),
            out.slip_loss.to_array(),
        );
        for l in 0..batch.len() {
            if FR {
                // SAFETY: as above.
                unsafe { *at_mut(hist, k[l]) = h[l] };
            }
            let e = Emitted {
                f: f[l],
                qi: qi[l],
                qj: qj[l],
                delta: delta[l],
                dashpot_power: dp[l],
                slip_loss: sl[l],
                d: d[l],
            };
            emit(k[l], i[l], j[l], &e);
        }
    }
    // f64::max ignores NaN in any order, as a running scalar max would.
    excess
        .to_array()
        .into_iter()
        .fold(Real::NEG_INFINITY, Real::max)
}

/// The lanes' particles `ix`.
/// SAFETY: AVX-512F/VL; indices bounded by `assert_indexable`.
#[inline(always)]
unsafe fn body<const FR: bool, const MO: bool>(
    ix: &[usize; LANES8],
    c: &Mono,
    b: &Bodies,
) -> Body<F8> {
    unsafe {
        Body {
            x: V8::gather(b.x, ix),
            v: V8::gather(b.v, ix),
            w: if FR {
                V8::gather(b.w, ix)
            } else {
                V::default()
            },
            r: if MO {
                F8::splat(c.r)
            } else {
                F8::gather(b.radius, ix)
            },
            m: if MO {
                F8::splat(c.m)
            } else {
                F8::gather(b.mass, ix)
            },
        }
    }
}
