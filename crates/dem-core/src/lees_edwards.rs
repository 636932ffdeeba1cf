//! The sheared periodic box: flow along x, gradient along z, Lees-Edwards
//! images. The image box above (z + L_z) is displaced by `offset` along x and
//! moves faster by `rate * L_z`; the streaming velocity is
//! `u_x(z) = rate * (z - L_z / 2)`, so the mean momentum is zero.

use crate::lanes::{Lanes, V};
use crate::math::{Real, Vector};

#[derive(Clone, Debug, PartialEq)]
pub struct ShearBox {
    pub l: Vector,
    pub rate: Real,
    /// x displacement of the upper image, kept in [0, L_x).
    pub offset: Real,
}

impl ShearBox {
    pub fn new(l: Vector, rate: Real) -> Self {
        ShearBox {
            l,
            rate,
            offset: 0.0,
        }
    }

    pub fn volume(&self) -> Real {
        self.l.x * self.l.y * self.l.z
    }

    /// Velocity jump across the z faces.
    #[inline(always)]
    pub fn jump(&self) -> Real {
        self.rate * self.l.z
    }

    #[inline(always)]
    pub fn streaming_vx(&self, z: Real) -> Real {
        self.rate * (z - 0.5 * self.l.z)
    }

    /// Advance the image offset by one step.
    pub fn advance(&mut self, dt: Real) {
        self.offset = (self.offset + self.jump() * dt).rem_euclid(self.l.x);
    }

    /// Minimum-image separation `r_i - r_j` and the velocity correction to add
    /// to `v_i - v_j`. Valid for pairs closer than half the box in each direction.
    #[inline(always)]
    pub fn separation(&self, xi: Vector, xj: Vector) -> (Vector, Real) {
        let mut d = xi - xj;
        let mut dvx = 0.0;
        // z first: crossing a z face shifts x by the offset and v_x by the jump.
        if d.z > 0.5 * self.l.z {
            d.z -= self.l.z;
            d.x -= self.offset;
            dvx = -self.jump();
        } else if d.z < -0.5 * self.l.z {
            d.z += self.l.z;
            d.x += self.offset;
            dvx = self.jump();
        }
        // Branches instead of round(): baseline x86-64 has no rounding
        // instruction, and list pairs almost never need the second fold.
        d.x = fold(d.x, self.l.x);
        d.y = fold(d.y, self.l.y);
        (d, dvx)
    }

    /// `separation` for a batch of pairs (four or eight lanes): the branches
    /// become lane selects between the same candidate values, so each lane is
    /// bitwise the scalar result.
    #[inline(always)]
    pub fn separation4<L: Lanes>(&self, xi: V<L>, xj: V<L>) -> (V<L>, L) {
        let mut d = xi - xj;
        let (lx, ly, lz) = (L::splat(self.l.x), L::splat(self.l.y), L::splat(self.l.z));
        let hz = L::splat(0.5 * self.l.z);
        let (off, jump) = (L::splat(self.offset), L::splat(self.jump()));
        let up = d.z.gt(hz);
        let down = d.z.lt(-hz);
        let zero = L::splat(0.0);
        d.z = L::select(up, d.z - lz, L::select(down, d.z + lz, d.z));
        let x = L::select(up, d.x - off, L::select(down, d.x + off, d.x));
        let dvx = L::select(up, -jump, L::select(down, jump, zero));
        d.x = fold4(fold4(x, lx), lx);
        d.y = fold4(fold4(d.y, ly), ly);
        (d, dvx)
    }

    /// Wrap a particle back into the primary box after a drift, applying the
    /// Lees-Edwards shift to x and the jump to v_x when it crosses a z face.
    #[inline(always)]
    pub fn wrap(&self, x: &mut Vector, v: &mut Vector) {
        if x.z >= self.l.z {
            x.z -= self.l.z;
            x.x -= self.offset;
            v.x -= self.jump();
        } else if x.z < 0.0 {
            x.z += self.l.z;
            x.x += self.offset;
            v.x += self.jump();
        }
        x.x = into_box(x.x, self.l.x);
        x.y = into_box(x.y, self.l.y);
        if x.z >= self.l.z || x.z < 0.0 {
            x.z = into_box(x.z, self.l.z);
        }
    }
}

/// Fold a coordinate difference in (-2L, 2L) into [-L/2, L/2].
#[inline(always)]
fn fold(mut a: Real, l: Real) -> Real {
    let h = 0.5 * l;
    if a > h {
        a -= l;
        if a > h {
            a -= l;
        }
    } else if a < -h {
        a += l;
        if a < -h {
            a += l;
        }
    }
    a
}

/// One conditional shift by L; applied twice it is `fold` (after one shift
/// of a value in (-2L, 2L) the second can only go the same way).
#[inline(always)]
fn fold4<L: Lanes>(a: L, l: L) -> L {
    let h = L::splat(0.5) * l;
    L::select(a.gt(h), a - l, L::select(a.lt(-h), a + l, a))
}

/// Map a coordinate into [0, L). One step almost always suffices (a particle
/// moves far less than L per step; the offset is below L), so branch first and
/// fall back to rem_euclid (a slow libm fmod) only for far-out values.
#[inline(always)]
fn into_box(mut a: Real, l: Real) -> Real {
    if a >= l {
        a -= l;
    } else if a < 0.0 {
        a += l;
    }
    if !(0.0..l).contains(&a) {
        a = a.rem_euclid(l);
        // rem_euclid can return L itself for tiny negative inputs.
        if a >= l {
            a = 0.0;
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{LANES, V4};
    use crate::rng::Rng;

    /// Lanes of `separation4` equal `separation` bit for bit, across every
    /// face and with differences up to two box lengths.
    #[test]
    fn four_lane_separation_is_the_scalar_one() {
        let mut g = Rng::new(3);
        let mut bx = ShearBox::new(Vector::new(7.0, 5.5, 6.25), 0.37);
        for t in 0..2000 {
            bx.offset = 7.0 * g.uniform();
            let pt = |g: &mut Rng, s: Real| {
                Vector::new(
                    s * 7.0 * (2.0 * g.uniform() - 1.0),
                    s * 5.5 * (2.0 * g.uniform() - 1.0),
                    6.25 * g.uniform(),
                )
            };
            let xi: [Vector; LANES] =
                std::array::from_fn(|_| pt(&mut g, if t % 2 == 0 { 0.5 } else { 1.0 }));
            let xj: [Vector; LANES] =
                std::array::from_fn(|_| pt(&mut g, if t % 2 == 0 { 0.5 } else { 1.0 }));
            let (d4, v4) = bx.separation4(V4::from_lanes(xi), V4::from_lanes(xj));
            for l in 0..LANES {
                let (d, v) = bx.separation(xi[l], xj[l]);
                assert_eq!(
                    d.to_array().map(Real::to_bits),
                    d4.lane(l).to_array().map(Real::to_bits)
                );
                assert_eq!(v.to_bits(), v4.0[l].to_bits());
            }
        }
    }
}
