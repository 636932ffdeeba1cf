//! The kicks and drift of `integrate::kick_drift` eight particles at a time
//! (the AVX-512 build). The particle arrays stay as they are (`[x, y, z]`
//! rows of 24 bytes): eight rows are three 512-bit registers, worked on in
//! that row layout, so each component gets exactly the scalar operation of
//! `kick_drift` in the same order. Per-particle scalars (the kick factor,
//! the mid-step streaming velocity) are moved to the lanes of their
//! components by permutes. A batch in which any coordinate leaves the box
//! (or is not finite) gets the scalar `ShearBox::wrap` for each of its eight
//! particles, which is a no-op for those inside; the tail of a chunk takes
//! the scalar loop.

// AVX-512 intrinsics and raw row pointers; see the SAFETY notes.
#![allow(unsafe_code)]

use super::{kick_drift_scalar, Chunk, Drift};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use std::arch::x86_64::*;

/// Particles per batch.
const B: usize = 8;

/// The row registers' lanes that hold an x component: particles 0-2 in the
/// first register, 3-5 in the second, 6-7 in the third.
const XLANES: [__mmask8; 3] = [0b0100_1001, 0b1001_0010, 0b0010_0100];

/// `kick_drift` for one chunk, eight particles at a time.
/// SAFETY: the CPU must have AVX-512F/VL (`Kernel::Avx512` available).
#[target_feature(enable = "avx2,fma,bmi2,avx512f,avx512vl")]
pub(super) unsafe fn kick_drift8(
    friction: bool,
    twice: bool,
    c: Chunk,
    dt: Real,
    bx: Option<&ShearBox>,
) -> Drift {
    let n = c.x.len();
    assert!(
        c.v.len() == n
            && c.u.len() == n
            && c.f.len() == n
            && c.im.len() == n
            && (!friction || (c.w.len() == n && c.t.len() == n && c.ii.len() == n))
    );
    let nb = n / B * B;
    let half = 0.5 * dt;
    // SAFETY: every batch reads and writes rows below nb <= n (asserted).
    unsafe {
        // Kick factor of eight particles (`half * m^-1`) spread to the
        // lanes of their three components.
        let spread = |h: __m512d| -> [__m512d; 3] {
            [
                _mm512_permutexvar_pd(_mm512_setr_epi64(0, 0, 0, 1, 1, 1, 2, 2), h),
                _mm512_permutexvar_pd(_mm512_setr_epi64(2, 3, 3, 3, 4, 4, 4, 5), h),
                _mm512_permutexvar_pd(_mm512_setr_epi64(5, 5, 6, 6, 6, 7, 7, 7), h),
            ]
        };
        // One half-kick (twice: both halves) of a row register: the
        // product is added once or twice, as in the scalar loop.
        let kick = |acc: __m512d, src: __m512d, e: __m512d| -> __m512d {
            let p = _mm512_mul_pd(src, e);
            let r = _mm512_add_pd(acc, p);
            if twice {
                _mm512_add_pd(r, p)
            } else {
                r
            }
        };
        let hv = _mm512_set1_pd(half);
        if friction {
            let (w, t, ii) = (
                c.w.as_mut_ptr().cast::<f64>(),
                c.t.as_ptr().cast::<f64>(),
                c.ii.as_ptr(),
            );
            for b in (0..nb).step_by(B) {
                let e = spread(_mm512_mul_pd(hv, _mm512_loadu_pd(ii.add(b))));
                for (r, e) in e.iter().enumerate() {
                    let o = 3 * b + 8 * r;
                    let wr = kick(_mm512_loadu_pd(w.add(o)), _mm512_loadu_pd(t.add(o)), *e);
                    _mm512_storeu_pd(w.add(o), wr);
                }
            }
        }
        let (v, f, im) = (
            c.v.as_mut_ptr().cast::<f64>(),
            c.f.as_ptr().cast::<f64>(),
            c.im.as_ptr(),
        );
        let Some(bx) = bx else {
            for b in (0..nb).step_by(B) {
                let e = spread(_mm512_mul_pd(hv, _mm512_loadu_pd(im.add(b))));
                for (r, e) in e.iter().enumerate() {
                    let o = 3 * b + 8 * r;
                    let vr = kick(_mm512_loadu_pd(v.add(o)), _mm512_loadu_pd(f.add(o)), *e);
                    _mm512_storeu_pd(v.add(o), vr);
                }
            }
            let tail = kick_drift_scalar(friction, twice, c.tail(nb), dt, None);
            return Drift::default().merge(tail);
        };
        let (x, u) = (
            c.x.as_mut_ptr().cast::<f64>(),
            c.u.as_mut_ptr().cast::<f64>(),
        );
        let dtv = _mm512_set1_pd(dt);
        let halfv = _mm512_set1_pd(0.5);
        let rate = _mm512_set1_pd(bx.rate);
        let hl = _mm512_set1_pd(0.5 * bx.l.z);
        let zero = _mm512_setzero_pd();
        // The box sides in the lanes of the three row registers.
        let (lx, ly, lz) = (bx.l.x, bx.l.y, bx.l.z);
        let side = [
            _mm512_setr_pd(lx, ly, lz, lx, ly, lz, lx, ly),
            _mm512_setr_pd(lz, lx, ly, lz, lx, ly, lz, lx),
            _mm512_setr_pd(ly, lz, lx, ly, lz, lx, ly, lz),
        ];
        let mut m2 = zero;
        for b in (0..nb).step_by(B) {
            let e = spread(_mm512_mul_pd(hv, _mm512_loadu_pd(im.add(b))));
            let o = 3 * b;
            let mut vr = [zero; 3];
            let mut step = [zero; 3];
            let mut zm = [zero; 3];
            let mut xr = [zero; 3];
            for r in 0..3 {
                let (vo, fo) = (v.add(o + 8 * r), f.add(o + 8 * r));
                vr[r] = kick(_mm512_loadu_pd(vo), _mm512_loadu_pd(fo), e[r]);
                step[r] = _mm512_mul_pd(vr[r], dtv);
                xr[r] = _mm512_loadu_pd(x.add(o + 8 * r));
                // x.z + 0.5 step.z, used in the z lanes only.
                zm[r] = _mm512_add_pd(xr[r], _mm512_mul_pd(halfv, step[r]));
            }
            // Each particle's mid-step height in the lane of its x.
            let zx = [
                _mm512_permutex2var_pd(zm[0], _mm512_setr_epi64(2, 0, 0, 5, 0, 0, 8, 0), zm[1]),
                _mm512_permutex2var_pd(zm[1], _mm512_setr_epi64(0, 3, 0, 0, 6, 0, 0, 9), zm[2]),
                _mm512_permutexvar_pd(_mm512_setr_epi64(0, 0, 4, 0, 0, 7, 0, 0), zm[2]),
            ];
            let mut out = 0u32;
            let mut ur = [zero; 3];
            for r in 0..3 {
                // du = step, du.x -= rate (zmid - L_z/2) dt.
                let s = _mm512_mul_pd(_mm512_mul_pd(rate, _mm512_sub_pd(zx[r], hl)), dtv);
                let du = _mm512_mask_sub_pd(step[r], XLANES[r], step[r], s);
                ur[r] = _mm512_add_pd(_mm512_loadu_pd(u.add(o + 8 * r)), du);
                xr[r] = _mm512_add_pd(xr[r], step[r]);
                _mm512_storeu_pd(u.add(o + 8 * r), ur[r]);
                _mm512_storeu_pd(x.add(o + 8 * r), xr[r]);
                _mm512_storeu_pd(v.add(o + 8 * r), vr[r]);
                // Lanes not in [0, L) (NaN included) need the scalar wrap.
                let inside = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(xr[r], zero)
                    & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(xr[r], side[r]);
                out |= u32::from(!inside);
            }
            if out != 0 {
                for k in b..b + B {
                    let (xk, vk) = (x.cast::<Vector>().add(k), v.cast::<Vector>().add(k));
                    bx.wrap(&mut *xk, &mut *vk);
                }
            }
            // |u|^2 = (ux ux + uy uy) + uz uz per particle, the components
            // gathered from the rows.
            let q = ur.map(|a| _mm512_mul_pd(a, a));
            let pick = |a: [i64; 8], b: [i64; 8]| {
                let t = _mm512_permutex2var_pd(
                    q[0],
                    _mm512_setr_epi64(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]),
                    q[1],
                );
                _mm512_permutex2var_pd(
                    t,
                    _mm512_setr_epi64(b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]),
                    q[2],
                )
            };
            let qx = pick([0, 3, 6, 9, 12, 15, 0, 0], [0, 1, 2, 3, 4, 5, 10, 13]);
            let qy = pick([1, 4, 7, 10, 13, 0, 0, 0], [0, 1, 2, 3, 4, 8, 11, 14]);
            let qz = pick([2, 5, 8, 11, 14, 0, 0, 0], [0, 1, 2, 3, 4, 9, 12, 15]);
            let d2 = _mm512_add_pd(_mm512_add_pd(qx, qy), qz);
            // NaN-propagating running maximum, lane by lane.
            let take = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d2, m2)
                | _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(d2, d2);
            m2 = _mm512_mask_mov_pd(m2, take, d2);
        }
        let mut a = [0.0; B];
        _mm512_storeu_pd(a.as_mut_ptr(), m2);
        // The maximum of the lanes and the tail's: a maximum in any order
        // (|u|^2 >= +0, so no signed zeros), NaN winning as in the scalar loop.
        let lanes = a.into_iter().fold(Drift::default(), |d, m| {
            d.merge(Drift {
                max_u2: m,
                non_finite: m.is_nan() || m.is_infinite(),
            })
        });
        lanes.merge(kick_drift_scalar(friction, twice, c.tail(nb), dt, Some(bx)))
    }
}

/// The rows of `a` from `k` on.
#[inline(always)]
fn from(a: &mut [Vector], k: usize) -> &mut [Vector] {
    let k = k.min(a.len());
    &mut a[k..]
}

impl<'a> Chunk<'a> {
    /// The particles from `k` on (an empty `w`, `t`, `ii` stays empty).
    fn tail(self, k: usize) -> Chunk<'a> {
        let cut = |a: &'a [Real]| &a[k.min(a.len())..];
        let cutv = |a: &'a [Vector]| &a[k.min(a.len())..];
        Chunk {
            x: from(self.x, k),
            v: from(self.v, k),
            u: from(self.u, k),
            w: from(self.w, k),
            f: cutv(self.f),
            t: cutv(self.t),
            im: cut(self.im),
            ii: cut(self.ii),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{kick_drift_scalar, Chunk};
    use super::kick_drift8;
    use crate::lees_edwards::ShearBox;
    use crate::math::{Real, Vector};
    use crate::rng::Rng;

    /// The eight-particle kicks and drift leave the bits of the scalar loop:
    /// positions, velocities, spins, drifts and the reported maximum, with
    /// particles crossing every face, far outside the box, NaN, and chunk
    /// lengths that leave a tail.
    #[test]
    fn eight_particle_kick_drift_is_the_scalar_one() {
        if !(is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512vl")) {
            eprintln!("skipped: no AVX-512F/VL on this CPU");
            return;
        }
        let mut g = Rng::new(5);
        let mut bx = ShearBox::new(Vector::new(7.0, 5.5, 6.25), 0.37);
        bx.offset = 2.9;
        let l = bx.l;
        for n in [0usize, 3, 8, 13, 40, 101] {
            for (friction, twice, drift, bad) in [
                (true, true, true, false),
                (true, false, true, false),
                (false, true, true, false),
                (true, true, false, false),
                (true, true, true, true),
            ] {
                let mut vec3 = |s: Real, c: Real| {
                    Vector::new(
                        c + s * (g.uniform() - 0.5),
                        c + s * (g.uniform() - 0.5),
                        c + s * (g.uniform() - 0.5),
                    )
                };
                // Positions near and across the faces, some far out.
                let mut x: Vec<Vector> = (0..n)
                    .map(|k| match k % 5 {
                        0 => Vector::new(0.001, l.y - 0.001, l.z - 0.0005),
                        1 => Vector::new(l.x - 0.0001, 0.0002, 0.0001),
                        3 => Vector::new(3.0 * l.x, -2.0 * l.y, 1.0),
                        _ => vec3(5.0, 3.0),
                    })
                    .collect();
                let mut v: Vec<Vector> = (0..n).map(|_| vec3(0.2, 0.0)).collect();
                let mut w: Vec<Vector> = (0..n).map(|_| vec3(1.0, 0.0)).collect();
                let mut u: Vec<Vector> = (0..n).map(|_| vec3(0.1, 0.0)).collect();
                let f: Vec<Vector> = (0..n).map(|_| vec3(2.0, 0.0)).collect();
                let t: Vec<Vector> = (0..n).map(|_| vec3(2.0, 0.0)).collect();
                let im: Vec<Real> = (0..n).map(|_| 0.5 + g.uniform()).collect();
                let ii: Vec<Real> = (0..n).map(|_| 0.5 + g.uniform()).collect();
                if bad && n > 9 {
                    v[9].y = Real::NAN;
                    x[2].z = Real::INFINITY;
                }
                let (mut x2, mut v2, mut w2, mut u2) = (x.clone(), v.clone(), w.clone(), u.clone());
                let dt = 0.07;
                let b = drift.then_some(&bx);
                let chunk = |x, v, u, w| Chunk {
                    x,
                    v,
                    u,
                    w,
                    f: &f,
                    t: &t,
                    im: &im,
                    ii: &ii,
                };
                let a = kick_drift_scalar(
                    friction,
                    twice,
                    chunk(&mut x, &mut v, &mut u, &mut w),
                    dt,
                    b,
                );
                // SAFETY: AVX-512F/VL detected above.
                let c = unsafe {
                    kick_drift8(
                        friction,
                        twice,
                        chunk(&mut x2, &mut v2, &mut u2, &mut w2),
                        dt,
                        b,
                    )
                };
                let bits = |a: &[Vector]| -> Vec<[u64; 3]> {
                    a.iter().map(|v| v.to_array().map(Real::to_bits)).collect()
                };
                let case =
                    format!("n {n} friction {friction} twice {twice} drift {drift} bad {bad}");
                assert_eq!(bits(&x), bits(&x2), "x: {case}");
                assert_eq!(bits(&v), bits(&v2), "v: {case}");
                assert_eq!(bits(&w), bits(&w2), "w: {case}");
                assert_eq!(bits(&u), bits(&u2), "u: {case}");
                assert_eq!(a.non_finite, c.non_finite, "{case}");
                assert!(
                    a.max_u2.to_bits() == c.max_u2.to_bits()
                        || (a.max_u2.is_nan() && c.max_u2.is_nan()),
                    "{case}: {} {}",
                    a.max_u2,
                    c.max_u2
                );
            }
        }
    }
}
