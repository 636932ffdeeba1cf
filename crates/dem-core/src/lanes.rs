//! Four-lane f64 arithmetic for the batched contact kernel.
//!
//! Every operation is the scalar IEEE operation applied lane by lane, in the
//! same association as glam's `DVec3`, so a lane computes exactly the bits the
//! scalar kernel (`contact::pair_force`) computes. LLVM turns the lane loops
//! into vector instructions: SSE2 pairs by default, four-wide when the caller
//! is compiled for AVX2 (see `forces::pairs::batch_forces`). Rust never fuses a
//! multiply and an add on its own, so enabling FMA changes no result.

use crate::math::{Real, Vector};
use std::ops::{Add, Mul, Neg, Sub};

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

impl std::ops::Div for F4 {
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
    pub fn select_v(self, a: V4, b: V4) -> V4 {
        V4 {
            x: self.select(a.x, b.x),
            y: self.select(a.y, b.y),
            z: self.select(a.z, b.z),
        }
    }
    #[inline(always)]
    pub fn lane(self, l: usize) -> bool {
        self.0[l] != 0
    }
}

/// Four 3-vectors, component-major.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V4 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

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
    /// Vector times a per-lane scalar (glam's `v * s`).
    #[inline(always)]
    pub fn scale(self, s: F4) -> V4 {
        V4 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    pub fn dot(self, o: V4) -> F4 {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    pub fn length_squared(self) -> F4 {
        self.dot(self)
    }
    #[inline(always)]
    pub fn cross(self, o: V4) -> V4 {
        V4 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
}

impl Add for V4 {
    type Output = V4;
    #[inline(always)]
    fn add(self, o: V4) -> V4 {
        V4 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V4 {
    type Output = V4;
    #[inline(always)]
    fn sub(self, o: V4) -> V4 {
        V4 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Neg for V4 {
    type Output = V4;
    #[inline(always)]
    fn neg(self) -> V4 {
        V4 {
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
