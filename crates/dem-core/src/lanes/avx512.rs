//! Eight f64 lanes in one AVX-512 register, for the eight-pair contact
//! kernel (`forces::block_forces_avx512`).
//!
//! Each operation is one explicit intrinsic doing the scalar IEEE operation
//! in every lane (add, sub, mul, div and sqrt are exact; no FMA, no
//! approximate reciprocal), so every lane has the bits of the scalar law.
//! Branches are compare masks (`__mmask8`) and blends. Loads and stores move
//! whole `DVec3`s with masked 256-bit accesses and transpose them in
//! registers, which is what keeps LLVM from turning them into gathers.
//!
//! Every `F8` operation is an AVX-512F/VL instruction: `F8` values must only
//! be made and used in code that runs after `Kernel::Avx512` was found
//! available (`is_x86_feature_detected!`), which is why the type is
//! crate-private. The methods are `#[inline(always)]` so that they melt into
//! the `#[target_feature]` function that calls them.

// Intrinsics are `unsafe` outside a `#[target_feature]` function; see above.
#![allow(unsafe_code)]

use super::{Lanes, V};
use crate::math::{Real, Vector};
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

pub(crate) const LANES8: usize = 8;

#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub(crate) struct F8(pub(crate) __m512d);

/// Eight 3-vectors, component-major.
pub(crate) type V8 = V<F8>;

impl Default for F8 {
    #[inline(always)]
    fn default() -> F8 {
        F8::splat(0.0)
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                // SAFETY: AVX-512F (module invariant).
                F8(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binop!(Add, add, _mm512_add_pd);
binop!(Sub, sub, _mm512_sub_pd);
binop!(Mul, mul, _mm512_mul_pd);
binop!(Div, div, _mm512_div_pd);

impl Neg for F8 {
    type Output = F8;
    /// Flip the sign bit (as scalar `-x` does; `0 - x` would differ at 0).
    #[inline(always)]
    fn neg(self) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        unsafe {
            F8(_mm512_castsi512_pd(_mm512_xor_si512(
                _mm512_castpd_si512(self.0),
                _mm512_set1_epi64(i64::MIN),
            )))
        }
    }
}

impl Lanes for F8 {
    type Mask = __mmask8;
    #[inline(always)]
    fn splat(a: Real) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        F8(unsafe { _mm512_set1_pd(a) })
    }
    #[inline(always)]
    fn sqrt(self) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        F8(unsafe { _mm512_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn abs(self) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        F8(unsafe { _mm512_abs_pd(self.0) })
    }
    /// `f64::max`: a NaN lane yields the other operand. (`vmaxpd a, o`
    /// gives `o` where either is NaN, so lanes where `o` is NaN take `a`.)
    #[inline(always)]
    fn max(self, o: F8) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        unsafe {
            let m = _mm512_max_pd(self.0, o.0);
            let o_nan = _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(o.0, o.0);
            F8(_mm512_mask_blend_pd(o_nan, m, self.0))
        }
    }
    #[inline(always)]
    fn gt(self, o: F8) -> __mmask8 {
        // SAFETY: AVX-512F (module invariant).
        unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn lt(self, o: F8) -> __mmask8 {
        // SAFETY: AVX-512F (module invariant).
        unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn and(a: __mmask8, b: __mmask8) -> __mmask8 {
        a & b
    }
    #[inline(always)]
    fn may_any(m: __mmask8) -> bool {
        m != 0
    }
    #[inline(always)]
    fn select(m: __mmask8, a: F8, b: F8) -> F8 {
        // SAFETY: AVX-512F (module invariant).
        F8(unsafe { _mm512_mask_blend_pd(m, b.0, a.0) })
    }
}

impl F8 {
    #[cfg(test)]
    pub(crate) fn from_array(a: [Real; LANES8]) -> F8 {
        // SAFETY: AVX-512F (module invariant); reads 8 f64 of `a`.
        F8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    pub(crate) fn to_array(self) -> [Real; LANES8] {
        let mut a = [0.0; LANES8];
        // SAFETY: AVX-512F (module invariant); writes 8 f64 of `a`.
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    /// `a[i[l]]` in lane l.
    /// SAFETY: every `i[l] < a.len()`.
    #[inline(always)]
    pub(crate) unsafe fn gather(a: &[Real], i: &[usize; LANES8]) -> F8 {
        debug_assert!(i.iter().all(|&i| i < a.len()));
        unsafe {
            let p = a.as_ptr();
            F8(_mm512_setr_pd(
                *p.add(i[0]),
                *p.add(i[1]),
                *p.add(i[2]),
                *p.add(i[3]),
                *p.add(i[4]),
                *p.add(i[5]),
                *p.add(i[6]),
                *p.add(i[7]),
            ))
        }
    }
}

/// `[x, y, z, 0]` of `*p` in a 256-bit register (a masked load: it never
/// touches the f64 after z).
/// SAFETY: AVX-512F/VL; `p` points at a valid `Vector`.
#[inline(always)]
unsafe fn load3(p: *const Vector) -> __m256d {
    unsafe { _mm256_maskz_loadu_pd(0b0111, p.cast::<f64>()) }
}

/// `[a | b]`.
/// SAFETY: AVX-512F.
#[inline(always)]
unsafe fn pair(a: __m256d, b: __m256d) -> __m512d {
    unsafe { _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(a), b) }
}

/// The three `[c0 .. c7]` component registers of eight `[x, y, z, 0]`
/// rows: a 4x4 transpose in each 256-bit half and a shuffle of the halves.
/// SAFETY: AVX-512F.
#[inline(always)]
unsafe fn transpose_in(r: [__m256d; LANES8]) -> V8 {
    unsafe {
        // [x0 y0 z0 0 x1 y1 z1 0], ...
        let (r01, r23, r45, r67) = (
            pair(r[0], r[1]),
            pair(r[2], r[3]),
            pair(r[4], r[5]),
            pair(r[6], r[7]),
        );
        // [x0 x1 x2 x3 y0 y1 y2 y3] and [z0 z1 z2 z3 ...] from r01, r23.
        let ixy = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
        let iz = _mm512_setr_epi64(2, 6, 10, 14, 2, 6, 10, 14);
        let xy0 = _mm512_permutex2var_pd(r01, ixy, r23);
        let z0 = _mm512_permutex2var_pd(r01, iz, r23);
        let xy1 = _mm512_permutex2var_pd(r45, ixy, r67);
        let z1 = _mm512_permutex2var_pd(r45, iz, r67);
        V {
            x: F8(_mm512_shuffle_f64x2::<0x44>(xy0, xy1)),
            y: F8(_mm512_shuffle_f64x2::<0xEE>(xy0, xy1)),
            z: F8(_mm512_shuffle_f64x2::<0x44>(z0, z1)),
        }
    }
}

impl V8 {
    /// `a[i[l]]` in lane l.
    /// SAFETY: AVX-512F/VL; every `i[l] < a.len()`.
    #[inline(always)]
    pub(crate) unsafe fn gather(a: &[Vector], i: &[usize; LANES8]) -> V8 {
        debug_assert!(i.iter().all(|&i| i < a.len()));
        unsafe {
            let p = a.as_ptr();
            transpose_in([
                load3(p.add(i[0])),
                load3(p.add(i[1])),
                load3(p.add(i[2])),
                load3(p.add(i[3])),
                load3(p.add(i[4])),
                load3(p.add(i[5])),
                load3(p.add(i[6])),
                load3(p.add(i[7])),
            ])
        }
    }

    /// Eight `DVec3` into lanes (tests; not fast).
    #[cfg(test)]
    pub(crate) fn from_lanes(v: [Vector; LANES8]) -> V8 {
        V {
            x: F8::from_array(v.map(|v| v.x)),
            y: F8::from_array(v.map(|v| v.y)),
            z: F8::from_array(v.map(|v| v.z)),
        }
    }

    /// The eight vectors as `[x, y, z]` rows.
    #[inline(always)]
    pub(crate) fn to_rows(self) -> [Vector; LANES8] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        std::array::from_fn(|l| Vector::new(x[l], y[l], z[l]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane operations against the scalar ones, bit for bit, over
    /// signed zeros, NaNs, infinities and ordinary values.
    #[test]
    fn eight_lane_ops_are_the_scalar_ops() {
        if !(is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512vl")) {
            eprintln!("skipped: no AVX-512F/VL on this CPU");
            return;
        }
        let vals = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            Real::NAN,
            Real::INFINITY,
            Real::NEG_INFINITY,
            1e-300,
            3.7,
            -1e300,
            0.1,
            7.0,
        ];
        let n = vals.len();
        for s in 0..n * n {
            let a: [Real; 8] = std::array::from_fn(|l| vals[(s + l) % n]);
            let b: [Real; 8] = std::array::from_fn(|l| vals[(s / n + 3 * l) % n]);
            // SAFETY: AVX-512F/VL detected above.
            unsafe { check(a, b) };
        }
        // SAFETY: as above; the gather reads indices below the length.
        unsafe {
            let v: Vec<Vector> = (0..20)
                .map(|k| Vector::new(k as Real, 0.5 - k as Real, 1.0 / (k as Real + 1.0)))
                .collect();
            let ix = [19, 0, 3, 3, 7, 12, 1, 18];
            let g = V8::gather(&v, &ix).to_rows();
            for l in 0..LANES8 {
                assert_eq!(g[l], v[ix[l]]);
            }
        }
    }

    #[target_feature(enable = "avx512f,avx512vl")]
    fn check(a: [Real; 8], b: [Real; 8]) {
        let bits = |v: F8| v.to_array().map(Real::to_bits);
        let (fa, fb) = (F8::from_array(a), F8::from_array(b));
        let want = |f: &dyn Fn(Real, Real) -> Real| -> [u64; 8] {
            std::array::from_fn(|l| f(a[l], b[l]).to_bits())
        };
        assert_eq!(bits(fa + fb), want(&|a, b| a + b));
        assert_eq!(bits(fa - fb), want(&|a, b| a - b));
        assert_eq!(bits(fa * fb), want(&|a, b| a * b));
        assert_eq!(bits(fa / fb), want(&|a, b| a / b));
        assert_eq!(bits(-fa), want(&|a, _| -a));
        assert_eq!(bits(fa.sqrt()), want(&|a, _| a.sqrt()));
        assert_eq!(bits(fa.abs()), want(&|a, _| a.abs()));
        // f64::max leaves the sign of equal zeros open; compare values then.
        let m = fa.max(fb).to_array();
        for l in 0..LANES8 {
            let w = a[l].max(b[l]);
            assert!(
                m[l] == w || (m[l].is_nan() && w.is_nan()),
                "{} {}",
                a[l],
                b[l]
            );
        }
        let sel = F8::select(fa.gt(fb), fa, fb);
        assert_eq!(bits(sel), want(&|a, b| if a > b { a } else { b }));
        let sel = F8::select(F8::and(fa.lt(fb), fb.gt(F8::splat(0.0))), fa, fb);
        assert_eq!(
            bits(sel),
            want(&|a, b| if a < b && b > 0.0 { a } else { b })
        );
    }
}
