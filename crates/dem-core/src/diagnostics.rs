//! Looking at a state from outside the step: the touching pairs with their
//! overlaps, an O(N^2) contact search to check the neighbour list against,
//! and a hash of the state's bits.

use crate::math::{Real, Vector};
use crate::simulation::Simulation;

/// A touching pair as [`Simulation::contacts`] lists it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The pair's particles, `i < j`.
    pub i: u32,
    pub j: u32,
    /// Overlap r_i + r_j - |r_i - r_j| (minimum image), > 0.
    pub delta: Real,
    /// Unit vector from j to i.
    pub normal: Vector,
    /// Tangential spring displacement (zero without friction).
    pub history: Vector,
}

impl Simulation {
    /// Touching pairs (i < j) found by an O(N^2) scan: the reference that the
    /// neighbour list must reproduce.
    pub fn brute_force_contacts(&self) -> Vec<(u32, u32)> {
        let p = &self.particles;
        let mut out = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let (d, _) = self.bx.separation(p.x[i], p.x[j]);
                let rs = p.radius[i] + p.radius[j];
                if d.length_squared() < rs * rs {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    /// Touching pairs according to the neighbour list.
    pub fn list_contacts(&self) -> Vec<(u32, u32)> {
        let p = &self.particles;
        (0..self.nlist.len())
            .filter_map(|k| {
                let (i, j) = (self.nlist.pi[k], self.nlist.pj[k]);
                let (d, _) = self.bx.separation(p.x[i as usize], p.x[j as usize]);
                let rs = p.radius[i as usize] + p.radius[j as usize];
                (d.length_squared() < rs * rs).then_some((i, j))
            })
            .collect()
    }

    /// Touching pairs (i < j) according to the neighbour list, with their
    /// overlap, normal and tangential spring.
    pub fn contacts(&self) -> Vec<Contact> {
        let p = &self.particles;
        let mut out = Vec::new();
        for k in 0..self.nlist.len() {
            let (i, j) = (self.nlist.pi[k] as usize, self.nlist.pj[k] as usize);
            let (d, _) = self.bx.separation(p.x[i], p.x[j]);
            let rs = p.radius[i] + p.radius[j];
            let r2 = d.length_squared();
            if r2 < rs * rs {
                let r = r2.sqrt();
                let u = if self.nlist.history.is_empty() {
                    Vector::ZERO
                } else {
                    self.nlist.history[k]
                };
                out.push(Contact {
                    i: i as u32,
                    j: j as u32,
                    delta: rs - r,
                    normal: d / r,
                    history: u,
                });
            }
        }
        out
    }

    /// FNV-1a hash of the bits of every position, velocity and spin (particle
    /// by particle) and of every nonzero tangential history: two runs are
    /// bitwise the same exactly when their hashes agree (up to collisions),
    /// which is how the tests and `shear_bench` compare thread counts, kernel
    /// builds and checkpoint restarts.
    pub fn state_hash(&self) -> u64 {
        let p = &self.particles;
        let mut h = crate::checkpoint::FNV1A_OFFSET;
        let mut eat = |a: Vector| {
            for x in a.to_array() {
                h = crate::checkpoint::fnv1a_extend(h, &x.to_bits().to_le_bytes());
            }
        };
        for i in 0..p.len() {
            eat(p.x[i]);
            eat(p.v[i]);
            eat(p.w[i]);
        }
        for (_, _, u) in self.nlist.contact_histories() {
            eat(u);
        }
        h
    }
}
