//! Lane-wise f64 arithmetic for the batched contact kernel.
//!
//! Every operation is the scalar IEEE operation applied lane by lane, in the
//! same association as glam's `DVec3`, so a lane computes exactly the bits the
//! plain scalar law (`contact/reference.rs`) computes. The contact law is
//! written once against the `Lanes` trait and built for two lane types:
//!
//! * `F4`, four lanes as a plain array. LLVM turns the lane loops into vector
//!   instructions: SSE2 pairs by default, four-wide when the caller is
//!   compiled for AVX2 (see `forces::block_forces_avx2`).
//! * `avx512::F8`, eight lanes in one AVX-512 register, every operation an
//!   explicit intrinsic (see `forces::block_forces_avx512`).
//!
//! Rust never fuses a multiply and an add on its own, so enabling FMA changes
//! no result.

use crate::math::{Real, Vector};
use std::ops::{Add, Div, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;

/// What the contact law needs of a lane type: each method is the scalar
/// operation of the same name in every lane (`gt`/`lt` are `>`/`<`, false
/// with a NaN; `max` is `f64::max`; `select` is a bitwise blend).
pub trait Lanes:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    type Mask: Copy;
    fn splat(a: Real) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn max(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `a` where the mask is set, else `b`, bit for bit.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// False only if no lane of `m` is set; a build may always say true
    /// (the four-lane one does: its batches slide too often to gain).
    #[inline(always)]
    fn may_any(_m: Self::Mask) -> bool {
        true
    }
}

pub const LANES: usize = 4;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [Real; LANES]);

/// Lane mask: all bits set where true, so a select is a bitwise blend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(32))]
pub struct M4(pub [u64; LANES]);

/// `[e(0), e(1), e(2), e(3)]` written out, so that nothing goes through a
/// loop or `array::from_fn` that might stay a call.
macro_rules! per_lane {
    (|$l:ident| $e:expr) => {
        [
            { let $l = 0usize; $e },
            { let $l = 1usize; $e },
            { let $l = 2usize; $e },
            { let $l = 3usize; $e },
        ]
    };
}
pub(crate) use per_lane;

/// An `F4` from a per-lane expression.
macro_rules! lanes {
    (|$l:ident| $e:expr) => {
        F4(per_lane!(|$l| $e))
    };
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                lanes!(|l| self.0[l] $op o.0[l])
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);

impl Div for F4 {
    type Output = F4;
    #[inline(always)]
    fn div(self, o: F4) -> F4 {
        lanes!(|l| self.0[l] / o.0[l])
    }
}

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        lanes!(|l| -self.0[l])
    }
}

impl F4 {
    #[inline(always)]
    pub fn splat(a: Real) -> F4 {
        F4([a; LANES])
    }
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        lanes!(|l| self.0[l].sqrt())
    }
    #[inline(always)]
    pub fn abs(self) -> F4 {
        lanes!(|l| self.0[l].abs())
    }
    /// `f64::max` per lane (a NaN lane yields the other operand).
    #[inline(always)]
    pub fn max(self, o: F4) -> F4 {
        lanes!(|l| self.0[l].max(o.0[l]))
    }
    #[inline(always)]
    pub fn gt(self, o: F4) -> M4 {
        M4(per_lane!(|l| if self.0[l] > o.0[l] { !0 } else { 0 }))
    }
    #[inline(always)]
    pub fn lt(self, o: F4) -> M4 {
        M4(per_lane!(|l| if self.0[l] < o.0[l] { !0 } else { 0 }))
    }
}

impl M4 {
    #[inline(always)]
    pub fn and(self, o: M4) -> M4 {
        M4(per_lane!(|l| self.0[l] & o.0[l]))
    }
    /// `a` where the mask is set, else `b`, bit for bit.
    #[inline(always)]
    pub fn select(self, a: F4, b: F4) -> F4 {
        lanes!(|l| Real::from_bits(
            (a.0[l].to_bits() & self.0[l]) | (b.0[l].to_bits() & !self.0[l])
        ))
    }
    #[inline(always)]
    pub fn lane(self, l: usize) -> bool {
        self.0[l] != 0
    }
}

impl Lanes for F4 {
    type Mask = M4;
    #[inline(always)]
    fn splat(a: Real) -> F4 {
        F4::splat(a)
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        F4::abs(self)
    }
    #[inline(always)]
    fn max(self, o: F4) -> F4 {
        F4::max(self, o)
    }
    #[inline(always)]
    fn gt(self, o: F4) -> M4 {
        F4::gt(self, o)
    }
    #[inline(always)]
    fn lt(self, o: F4) -> M4 {
        F4::lt(self, o)
    }
    #[inline(always)]
    fn and(a: M4, b: M4) -> M4 {
        a.and(b)
    }
    #[inline(always)]
    fn select(m: M4, a: F4, b: F4) -> F4 {
        m.select(a, b)
    }
}

/// Lane-many 3-vectors, component-major.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V<L> {
    pub x: L,
    pub y: L,
    pub z: L,
}

/// Four 3-vectors.
pub type V4 = V<F4>;

impl V4 {
    #[inline(always)]
    pub fn from_lanes(v: [Vector; LANES]) -> V4 {
        V4 {
            x: lanes!(|l| v[l].x),
            y: lanes!(|l| v[l].y),
            z: lanes!(|l| v[l].z),
        }
    }
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Vector {
        Vector::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
}

impl<L: Lanes> V<L> {
    /// `a` where the mask is set, else `b`, per component.
    #[inline(always)]
    pub fn select(m: L::Mask, a: V<L>, b: V<L>) -> V<L> {
        V {
            x: L::select(m, a.x, b.x),
            y: L::select(m, a.y, b.y),
            z: L::select(m, a.z, b.z),
        }
    }
    /// Vector times a per-lane scalar (glam's `v * s`).
    #[inline(always)]
    pub fn scale(self, s: L) -> V<L> {
        V {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    pub fn dot(self, o: V<L>) -> L {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    pub fn length_squared(self) -> L {
        self.dot(self)
    }
    #[inline(always)]
    pub fn cross(self, o: V<L>) -> V<L> {
        V {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
}

impl<L: Lanes> Add for V<L> {
    type Output = V<L>;
    #[inline(always)]
    fn add(self, o: V<L>) -> V<L> {
        V {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<L: Lanes> Sub for V<L> {
    type Output = V<L>;
    #[inline(always)]
    fn sub(self, o: V<L>) -> V<L> {
        V {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<L: Lanes> Neg for V<L> {
    type Output = V<L>;
    #[inline(always)]
    fn neg(self) -> V<L> {
        V {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_is_bitwise() {
        let a = F4([1.0, -0.0, Real::NAN, 3.0]);
        let b = F4([2.0, 0.0, 5.0, Real::INFINITY]);
        let m = M4([!0, !0, 0, 0]);
        let s = m.select(a, b);
        assert_eq!(s.0[0], 1.0);
        assert!(s.0[1] == 0.0 && s.0[1].is_sign_negative());
        assert_eq!(s.0[2], 5.0);
        assert_eq!(s.0[3], Real::INFINITY);
    }

    #[test]
    fn vector_ops_match_glam_bitwise() {
        let a = [
            Vector::new(0.1, -2.3, 7.7),
            Vector::new(1e-9, 3.0, -0.3),
            Vector::new(5.5, 0.25, 1.0 / 3.0),
            Vector::new(-4.0, 2.0 / 7.0, 9.1),
        ];
        let b = [a[3] * 1.7, a[0] - a[2], a[1].cross(a[3]), a[2] * -0.9];
        let (va, vb) = (V4::from_lanes(a), V4::from_lanes(b));
        for l in 0..LANES {
            assert_eq!(va.dot(vb).0[l].to_bits(), a[l].dot(b[l]).to_bits());
            assert_eq!(va.cross(vb).lane(l), a[l].cross(b[l]));
            assert_eq!((va - vb).lane(l), a[l] - b[l]);
        }
    }
}
