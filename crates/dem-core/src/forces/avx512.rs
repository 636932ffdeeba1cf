//! The eight-pair batch loop of the AVX-512 build: `pairs::batch_forces`
//! with eight lanes (`lanes::avx512::F8`) instead of four. The contact law
//! is the same generic `contact::pair_forces`; the pairs, their order and
//! what each emits are those of the four-lane loop, so the bits are too.

// Unchecked indexing and AVX-512 lanes; see the SAFETY notes.
#![allow(unsafe_code)]

use super::pairs::{at, Bodies, Emitted, Row, Touch};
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
    seps: Option<&Seps>,
    mut emit: E,
) -> Real
where
    E: FnMut(usize, usize, usize, &Emitted<W3>),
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
    if let Some(s) = seps {
        assert!(s.stride >= touch.len().next_multiple_of(LANES8) && s.buf.len() >= 4 * s.stride);
    }
    for (q, batch) in touch.chunks(LANES8).enumerate() {
        // Short last batch: pad with copies of the last pair, results dropped.
        let k: [usize; LANES8] = std::array::from_fn(|l| *batch.get(l).unwrap_or(&last) as usize);
        // SAFETY: k < pair count (from the sweep over these slices).
        let i: [usize; LANES8] = std::array::from_fn(|l| unsafe { at(pi, k[l]) } as usize);
        let j: [usize; LANES8] = std::array::from_fn(|l| unsafe { at(pj, k[l]) } as usize);
        let x = seps.is_none();
        let (bi, bj) = (
            body::<FR, MO>(&i, mono, &b, x),
            body::<FR, MO>(&j, mono, &b, x),
        );
        let (d, dvx) = match seps {
            // SAFETY: the sweep left (padded) separations for every batch
            // (asserted above).
            Some(s) => unsafe { s.batch(q) },
            None => bx.separation4(bi.x, bj.x),
        };
        // SAFETY: hist has one entry per pair with friction.
        let mut h = if FR {
            unsafe { V8::gather(hist, &k) }
        } else {
            V::default()
        };
        let out =
            pair_forces::<F8, S, FR, MO>(mat, mono, &bi, &bj, d, dvx, d.length_squared(), &mut h);
        let zero = [W3::zero(); LANES8];
        let (qi, qj) = if FR {
            (
                rows(out.c.scale(bi.r - out.half_delta)),
                rows(out.c.scale(bj.r - out.half_delta)),
            )
        } else {
            (zero, zero)
        };
        excess = excess.max(out.delta - thr * (bi.r + bj.r));
        let f = rows(out.f);
        let h = if FR { rows(h) } else { zero };
        let d = d.to_rows();
        let (delta, dp, sl) = (
            out.delta.to_array(),
            out.dashpot_power.to_array(),
            out.slip_loss.to_array(),
        );
        for l in 0..batch.len() {
            if FR {
                // SAFETY: hist has one entry per pair with friction.
                unsafe { h[l].store(hist.as_mut_ptr().add(k[l])) };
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
    x: bool,
) -> Body<F8> {
    unsafe {
        Body {
            x: if x { V8::gather(b.x, ix) } else { V::default() },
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

/// `pairs::sweep` eight pairs at a time, without observation (an
/// observation step sums the lost spring energy pair by pair, so it takes
/// the scalar sweep): the distances by `separation4` (each lane bitwise the
/// scalar `separation`), the touching pairs' indices packed by a compress,
/// the open pairs' springs zeroed by a masked store (the bits the scalar
/// sweep's mask leaves), and the touching pairs' separations packed into
/// `seps` for the kernel (32 bytes a touching pair, per block, so the
/// scratch stays in cache at any N). Returns the number of touching pairs.
/// SAFETY: AVX-512F/VL and BMI2 (as `batch_forces8`); `assert_indexable`
/// has bounded the particle indices; `hist.len() == pi.len()` with friction.
#[inline(always)]
pub(super) unsafe fn sweep8<const FR: bool, const MO: bool>(
    inp: BlockIn,
    hist: &mut [Vector],
    out: &mut Vec<Touch>,
    seps: &mut Seps,
) -> usize {
    use std::arch::x86_64::*;
    let BlockIn {
        b: p,
        mono,
        bx,
        pi,
        pj,
        ..
    } = inp;
    let n = pi.len();
    // Grow only; eight slots of slack for the last full-width store.
    if out.len() < n + LANES8 {
        out.resize(n + LANES8, 0);
    }
    let Some(last) = n.checked_sub(1) else {
        return 0;
    };
    seps.stride = n + LANES8;
    if seps.buf.len() < 4 * seps.stride {
        seps.buf.resize(4 * seps.stride, 0.0);
    }
    let st = seps.stride;
    let sp = seps.buf.as_mut_ptr();
    debug_assert!(pj.len() == n && (!FR || hist.len() == n));
    let mut m = 0usize;
    let mut o = 0usize;
    // SAFETY (whole loop): pair indices are clamped to `last` < n, particle
    // indices bounded by `assert_indexable`; `m + 8 <= n + 8` for the store;
    // only lanes below n touch `hist`.
    unsafe {
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        while o < n {
            let k: [usize; LANES8] = std::array::from_fn(|l| (o + l).min(last));
            let i: [usize; LANES8] = std::array::from_fn(|l| at(pi, k[l]) as usize);
            let j: [usize; LANES8] = std::array::from_fn(|l| at(pj, k[l]) as usize);
            let (d, dvx) = bx.separation4(V8::gather(p.x, &i), V8::gather(p.x, &j));
            let rs = if MO {
                F8::splat(2.0 * mono.r)
            } else {
                F8::gather(p.radius, &i) + F8::gather(p.radius, &j)
            };
            let valid: u8 = if n - o >= LANES8 {
                0xff
            } else {
                (1u8 << (n - o)) - 1
            };
            let touching = d.length_squared().lt(rs * rs) & valid;
            let idx = _mm256_add_epi32(_mm256_set1_epi32(o as i32), lane);
            let packed = _mm256_maskz_compress_epi32(touching, idx);
            _mm256_storeu_si256(out.as_mut_ptr().add(m).cast(), packed);
            // The touching pairs' separations, packed the same way, for the
            // kernel (which would compute the same bits again).
            for (c, a) in [d.x, d.y, d.z, dvx].into_iter().enumerate() {
                _mm512_storeu_pd(sp.add(c * st + m), _mm512_maskz_compress_pd(touching, a.0));
            }
            m += touching.count_ones() as usize;
            if FR {
                // Open pair l owns f64 3l..3l+3 of the 24 from hist[o].
                let open = (!touching & valid) as u32;
                let t = _pdep_u32(open, 0x0024_9249);
                let m24 = t | (t << 1) | (t << 2);
                let h = hist.as_mut_ptr().add(o).cast::<f64>();
                let z = _mm512_setzero_pd();
                _mm512_mask_storeu_pd(h, m24 as u8, z);
                _mm512_mask_storeu_pd(h.add(8), (m24 >> 8) as u8, z);
                _mm512_mask_storeu_pd(h.add(16), (m24 >> 16) as u8, z);
            }
            o += LANES8;
        }
        // Pad the last batch with copies of the last touching pair, as the
        // kernel pads its indices (m + 8 <= n + 8 = st).
        if let Some(l) = m.checked_sub(1) {
            for c in 0..4 {
                let a = sp.add(c * st);
                for k in m..m + LANES8 {
                    *a.add(k) = *a.add(l);
                }
            }
        }
    }
    m
}

/// The touching pairs' separations `d` (x, y, z) and velocity corrections
/// `dvx` from `sweep8`, each packed in pair order in its own section of
/// `stride` f64 and padded to a whole batch.
#[derive(Default)]
pub(super) struct Seps {
    buf: Vec<f64>,
    stride: usize,
}

impl Seps {
    /// Batch `q`'s separations.
    /// SAFETY: AVX-512F; `8 q + 8 <= stride`, `buf.len() >= 4 stride`.
    #[inline(always)]
    unsafe fn batch(&self, q: usize) -> (V8, F8) {
        use std::arch::x86_64::*;
        unsafe {
            let p = self.buf.as_ptr().add(LANES8 * q);
            let ld = |c: usize| F8(_mm512_loadu_pd(p.add(c * self.stride)));
            (
                V {
                    x: ld(0),
                    y: ld(1),
                    z: ld(2),
                },
                ld(3),
            )
        }
    }
}

thread_local! {
    static SEPS: std::cell::UnsafeCell<Seps> = std::cell::UnsafeCell::new(Seps::default());
}

/// This thread's `Seps`, as a pointer so that its use needs no closure (a
/// closure in a `#[target_feature]` function is compiled without the
/// features, and the lanes' intrinsics would become calls). Its one user,
/// `block_forces`, is not re-entered and drops its references before it
/// returns.
#[inline(always)]
pub(super) fn seps() -> *mut Seps {
    SEPS.with(|c| c.get())
}

/// A 3-vector as `[x, y, z, _]` in a 256-bit register: the scatter's unit
/// in the AVX-512 build. Loads and stores are masked to the three
/// components; the arithmetic is lane-wise, so each component gets exactly
/// the scalar operation.
#[derive(Clone, Copy)]
pub(super) struct W3(std::arch::x86_64::__m256d);

impl W3 {
    /// `*p = self` (three f64).
    /// SAFETY: AVX-512F/VL; `p` valid for writes.
    #[inline(always)]
    unsafe fn store(self, p: *mut Vector) {
        use std::arch::x86_64::*;
        unsafe { _mm256_mask_storeu_pd(p.cast::<f64>(), 0b0111, self.0) }
    }
    /// SAFETY: AVX-512F/VL; `p` valid for reads.
    #[inline(always)]
    unsafe fn load(p: *const Vector) -> W3 {
        use std::arch::x86_64::*;
        W3(unsafe { _mm256_maskz_loadu_pd(0b0111, p.cast::<f64>()) })
    }
}

// SAFETY (every method): AVX-512F/VL, the invariant of `lanes::avx512`.
impl Row for W3 {
    #[inline(always)]
    fn zero() -> W3 {
        W3(unsafe { std::arch::x86_64::_mm256_setzero_pd() })
    }
    #[inline(always)]
    fn add(self, o: W3) -> W3 {
        W3(unsafe { std::arch::x86_64::_mm256_add_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn sub(self, o: W3) -> W3 {
        W3(unsafe { std::arch::x86_64::_mm256_sub_pd(self.0, o.0) })
    }
    #[inline(always)]
    fn add_to(self, p: &mut Vector) {
        unsafe { W3::load(p).add(self).store(p) }
    }
    #[inline(always)]
    fn sub_from(self, p: &mut Vector) {
        unsafe { W3::load(p).sub(self).store(p) }
    }
    #[inline(always)]
    fn store_to(self, p: &mut Vector) {
        unsafe { self.store(p) }
    }
    #[inline(always)]
    fn vector(self) -> Vector {
        let mut v = Vector::ZERO;
        unsafe { self.store(&mut v) };
        v
    }
}

/// The eight lanes of `v` as `[x, y, z, _]` rows (the inverse of the
/// transpose in `V8::gather`).
#[inline(always)]
fn rows(v: V8) -> [W3; LANES8] {
    use std::arch::x86_64::*;
    // SAFETY: AVX-512F (module invariant of `lanes::avx512`).
    unsafe {
        let (x, y, z) = (v.x.0, v.y.0, v.z.0);
        // [x0..x3 y0..y3], [x4..x7 y4..y7]; then (x, y, z) of two lanes.
        let lo = _mm512_shuffle_f64x2::<0x44>(x, y);
        let hi = _mm512_shuffle_f64x2::<0xEE>(x, y);
        let r01 = _mm512_permutex2var_pd(lo, _mm512_setr_epi64(0, 4, 8, 0, 1, 5, 9, 1), z);
        let r23 = _mm512_permutex2var_pd(lo, _mm512_setr_epi64(2, 6, 10, 2, 3, 7, 11, 3), z);
        let r45 = _mm512_permutex2var_pd(hi, _mm512_setr_epi64(0, 4, 12, 0, 1, 5, 13, 1), z);
        let r67 = _mm512_permutex2var_pd(hi, _mm512_setr_epi64(2, 6, 14, 2, 3, 7, 15, 3), z);
        [
            W3(_mm512_castpd512_pd256(r01)),
            W3(_mm512_extractf64x4_pd::<1>(r01)),
            W3(_mm512_castpd512_pd256(r23)),
            W3(_mm512_extractf64x4_pd::<1>(r23)),
            W3(_mm512_castpd512_pd256(r45)),
            W3(_mm512_extractf64x4_pd::<1>(r45)),
            W3(_mm512_castpd512_pd256(r67)),
            W3(_mm512_extractf64x4_pd::<1>(r67)),
        ]
    }
}
