//! Observables of Eq. 3 and friends, sampled every `sample_interval` steps
//! (`Sample`, built from the pair sums of that step's force pass and the
//! kinetic sums), and the whole-state totals the conservation checks use
//! (`Simulation::momentum`, `Simulation::total_energy`).
//!
//! Sign convention: `stress` is Eq. 3 as written, sigma_ab = (1/V) [sum_pairs
//! r_ij,a F_ij,b + sum_i m_i v'_i,a v'_i,b], which is positive in compression
//! (p > 0). The shear stress is reported as tau = -(sigma_xz + sigma_zx)/2, so
//! tau > 0 for a positive shear rate (v_x increasing with z). The two
//! off-diagonal components differ instantaneously by the contact torques and
//! agree on average.

use crate::config::ContactModel;
use crate::diagnostics::Contact;
use crate::math::{Real, Tensor, Vector, ZERO_TENSOR};
use crate::simulation::Simulation;

#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub step: u64,
    pub time: Real,
    pub strain: Real,
    /// Full stress tensor (contact + kinetic), compression positive.
    pub stress: Tensor,
    /// Kinetic part alone (about the streaming velocity).
    pub kinetic_stress: Tensor,
    pub p: Real,
    pub tau: Real,
    /// Coordination number Z = 2 N_c / N.
    pub z: Real,
    pub n_contacts: u64,
    /// Mean and largest overlap delta / d_ij over touching pairs (d_ij = r_i + r_j).
    pub mean_overlap: Real,
    pub max_overlap: Real,
    /// Translational kinetic energy about the streaming profile, per particle.
    pub ke_fluct: Real,
    /// Rotational kinetic energy per particle.
    pub ke_rot: Real,
    /// Rate of energy dissipation (dashpots + Coulomb sliding + springs lost at
    /// contact break), whole box.
    pub dissipation: Real,
    /// Rate of work done by the Lees-Edwards boundaries, tau * rate * V.
    pub power_input: Real,
}

/// Sums gathered over the pairs on an observation step.
#[derive(Clone, Debug, Default)]
pub struct PairSums {
    pub virial: Tensor,
    pub n_contacts: u64,
    pub sum_overlap: Real,
    pub max_overlap: Real,
    pub dashpot_power: Real,
    /// Energy (not rate) lost this step by Coulomb caps and broken springs.
    pub lost_energy: Real,
}

impl PairSums {
    #[inline(always)]
    pub fn add_virial(&mut self, d: Vector, f: Vector) {
        let fa = f.to_array();
        for (row, da) in self.virial.iter_mut().zip(d.to_array()) {
            for (v, fb) in row.iter_mut().zip(fa) {
                *v += da * fb;
            }
        }
    }
}

impl Default for Sample {
    fn default() -> Self {
        Sample {
            step: 0,
            time: 0.0,
            strain: 0.0,
            stress: ZERO_TENSOR,
            kinetic_stress: ZERO_TENSOR,
            p: 0.0,
            tau: 0.0,
            z: 0.0,
            n_contacts: 0,
            mean_overlap: 0.0,
            max_overlap: 0.0,
            ke_fluct: 0.0,
            ke_rot: 0.0,
            dissipation: 0.0,
            power_input: 0.0,
        }
    }
}

impl Sample {
    /// Number of scalar fields in [`Sample::to_row`].
    pub const ROW_LEN: usize = 4 + 9 + 9 + 9;

    /// Flat row of every field (for checkpoints and array exports).
    pub fn to_row(&self) -> Vec<Real> {
        let mut r = vec![
            self.step as Real,
            self.time,
            self.strain,
            self.n_contacts as Real,
        ];
        r.extend(self.stress.iter().flatten());
        r.extend(self.kinetic_stress.iter().flatten());
        r.extend([
            self.p,
            self.tau,
            self.z,
            self.mean_overlap,
            self.max_overlap,
            self.ke_fluct,
            self.ke_rot,
            self.dissipation,
            self.power_input,
        ]);
        r
    }

    pub fn from_row(r: &[Real]) -> Option<Self> {
        if r.len() != Self::ROW_LEN {
            return None;
        }
        let t = |o: usize| -> Tensor {
            let mut m = ZERO_TENSOR;
            for a in 0..3 {
                for b in 0..3 {
                    m[a][b] = r[o + 3 * a + b];
                }
            }
            m
        };
        Some(Sample {
            step: r[0] as u64,
            time: r[1],
            strain: r[2],
            n_contacts: r[3] as u64,
            stress: t(4),
            kinetic_stress: t(13),
            p: r[22],
            tau: r[23],
            z: r[24],
            mean_overlap: r[25],
            max_overlap: r[26],
            ke_fluct: r[27],
            ke_rot: r[28],
            dissipation: r[29],
            power_input: r[30],
        })
    }
}

impl Simulation {
    /// Kinetic stress sum_i m v' v' (not divided by V) and the kinetic energies.
    pub fn kinetic_sums(&self) -> (Tensor, Real, Real) {
        let p = &self.particles;
        let mut k = ZERO_TENSOR;
        let (mut ke, mut kr) = (0.0, 0.0);
        for i in 0..p.len() {
            let mut v = p.v[i];
            v.x -= self.bx.streaming_vx(p.x[i].z);
            let va = v.to_array();
            for a in 0..3 {
                for b in 0..3 {
                    k[a][b] += p.mass[i] * va[a] * va[b];
                }
            }
            ke += 0.5 * p.mass[i] * v.length_squared();
            kr += 0.5 * p.w[i].length_squared() / p.inv_inertia[i];
        }
        (k, ke, kr)
    }

    pub(crate) fn observe(&self, sums: &PairSums) -> Sample {
        let vol = self.bx.volume();
        let n = self.particles.len() as Real;
        let (kin, ke, kr) = self.kinetic_sums();
        let mut stress = ZERO_TENSOR;
        let mut kinetic = ZERO_TENSOR;
        for a in 0..3 {
            for b in 0..3 {
                kinetic[a][b] = kin[a][b] / vol;
                stress[a][b] = (sums.virial[a][b] + kin[a][b]) / vol;
            }
        }
        let p = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
        let tau = -0.5 * (stress[0][2] + stress[2][0]);
        let nc = sums.n_contacts;
        Sample {
            step: self.step,
            time: self.time,
            strain: self.strain,
            stress,
            kinetic_stress: kinetic,
            p,
            tau,
            z: 2.0 * nc as Real / n,
            n_contacts: nc,
            mean_overlap: if nc > 0 {
                sums.sum_overlap / nc as Real
            } else {
                0.0
            },
            max_overlap: sums.max_overlap,
            ke_fluct: ke / n,
            ke_rot: kr / n,
            dissipation: sums.dashpot_power + sums.lost_energy / self.material.dt,
            power_input: tau * self.bx.rate * vol,
        }
    }

    /// Total linear momentum in the lab frame, for conservation checks.
    pub fn momentum(&self) -> Vector {
        let p = &self.particles;
        (0..p.len()).fold(Vector::ZERO, |acc, i| acc + p.v[i] * p.mass[i])
    }

    /// Kinetic (translational + rotational) plus elastic energy of the normal
    /// springs, lab frame. Exact for frictionless Hooke and Hertz contacts.
    pub fn total_energy(&self) -> Real {
        let p = &self.particles;
        let mut e = 0.0;
        for i in 0..p.len() {
            e += 0.5 * p.mass[i] * p.v[i].length_squared()
                + 0.5 * p.w[i].length_squared() / p.inv_inertia[i];
        }
        for Contact {
            i,
            j,
            delta,
            history: u,
            ..
        } in self.contacts()
        {
            let (ri, rj) = (p.radius[i as usize], p.radius[j as usize]);
            let dij = 4.0 * ri * rj / (ri + rj);
            e += match self.material.model {
                ContactModel::Hooke => {
                    0.5 * self.material.kn * delta * delta
                        + 0.5 * self.material.kt * u.length_squared()
                }
                ContactModel::Hertz => {
                    0.4 * self.material.kn * delta.powf(2.5) / dij.sqrt()
                        + 0.5 * self.material.kt * (delta / dij).sqrt() * u.length_squared()
                }
            };
        }
        e
    }
}
