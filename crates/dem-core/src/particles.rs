//! Particle state in tight arrays (hot: x, v, w, f, torque; cold: per-particle
//! constants). Positions live in the primary box [0, L).

use crate::math::{Real, Vector};

#[derive(Clone, Debug, PartialEq)]
pub struct Particles {
    pub x: Vec<Vector>,
    pub v: Vec<Vector>,
    pub w: Vec<Vector>,
    pub f: Vec<Vector>,
    pub torque: Vec<Vector>,
    pub radius: Vec<Real>,
    pub mass: Vec<Real>,
    pub inv_mass: Vec<Real>,
    pub inv_inertia: Vec<Real>,
    /// Non-affine displacement since the last neighbour rebuild (see `neighbor`).
    pub drift: Vec<Vector>,
}

impl Particles {
    pub fn new(diameters: &[Real], density: Real) -> Self {
        let n = diameters.len();
        let radius: Vec<Real> = diameters.iter().map(|d| 0.5 * d).collect();
        let mass: Vec<Real> = diameters
            .iter()
            .map(|d| density * std::f64::consts::PI / 6.0 * d * d * d)
            .collect();
        let inv_mass = mass.iter().map(|m| 1.0 / m).collect();
        // Solid sphere: I = (2/5) m r^2.
        let inv_inertia = mass
            .iter()
            .zip(&radius)
            .map(|(m, r)| 1.0 / (0.4 * m * r * r))
            .collect();
        Particles {
            x: vec![Vector::ZERO; n],
            v: vec![Vector::ZERO; n],
            w: vec![Vector::ZERO; n],
            f: vec![Vector::ZERO; n],
            torque: vec![Vector::ZERO; n],
            radius,
            mass,
            inv_mass,
            inv_inertia,
            drift: vec![Vector::ZERO; n],
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn max_radius(&self) -> Real {
        self.radius.iter().cloned().fold(0.0, Real::max)
    }

    /// Reorder every per-particle array: new index k holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[usize]) {
        fn p<T: Copy>(a: &mut Vec<T>, order: &[usize]) {
            *a = order.iter().map(|&i| a[i]).collect();
        }
        p(&mut self.x, order);
        p(&mut self.v, order);
        p(&mut self.w, order);
        p(&mut self.f, order);
        p(&mut self.torque, order);
        p(&mut self.radius, order);
        p(&mut self.mass, order);
        p(&mut self.inv_mass, order);
        p(&mut self.inv_inertia, order);
        p(&mut self.drift, order);
    }
}
