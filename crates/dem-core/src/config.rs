//! What a run is: every parameter of the model with the paper's defaults
//! (d = rho_s = k_n = 1, so the dimensionless shear rate equals `shear_rate`),
//! and its validation. Derived contact constants live in [`crate::contact::Material`].

// `!(x > 0.0)` on purpose throughout: unlike `x <= 0.0` it also catches NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{DemError, Result};
use crate::math::Real;

/// Normal-force shape function f(delta/d) of Eqs. 1-2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactModel {
    /// Linear spring-dashpot, f = 1.
    Hooke,
    /// Hertzian, f = sqrt(delta / d_ij) with d_ij = 4 R_eff (= d for equal spheres).
    Hertz,
}

impl ContactModel {
    pub fn name(self) -> &'static str {
        match self {
            ContactModel::Hooke => "hooke",
            ContactModel::Hertz => "hertz",
        }
    }
    pub fn from_name(s: &str) -> Result<Self> {
        match s {
            "hooke" | "lsd" | "linear" => Ok(ContactModel::Hooke),
            "hertz" => Ok(ContactModel::Hertz),
            _ => Err(DemError::param("contact", s, "expected 'hooke' or 'hertz'")),
        }
    }
}

/// How the normal damping is specified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// Coefficient of restitution e in (0, 1]; gamma_n follows from it (see `Material`).
    Restitution(Real),
    /// gamma_n directly (per unit effective mass, as in Eq. 1 and LAMMPS), >= 0.
    GammaN(Real),
}

#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Number of spheres.
    pub n: usize,
    /// Solid volume fraction.
    pub phi: Real,
    /// Relative half-width w of the uniform diameter distribution d in [1-w, 1+w] (0 = monodisperse).
    pub polydispersity: Real,
    /// Mean diameter (length unit).
    pub diameter: Real,
    /// Solid density rho_s.
    pub density: Real,
    pub contact: ContactModel,
    /// Normal stiffness k_n.
    pub kn: Real,
    /// k_t / k_n (paper: 2/7).
    pub kt_over_kn: Real,
    pub damping: Damping,
    /// Tangential damping gamma_t (per unit effective mass; paper: 0).
    pub gamma_t: Real,
    /// Interparticle friction coefficient.
    pub mu: Real,
    /// Imposed shear rate d v_x / d z.
    pub shear_rate: Real,
    /// Time step as a fraction of the binary collision time t_c (paper-style default 1/50).
    pub dt_over_tc: Real,
    /// Verlet skin as a fraction of the mean diameter.
    pub skin: Real,
    /// Hertz only: overlap delta/d of the reference collision that defines t_c (and e).
    pub hertz_ref_overlap: Real,
    /// Steps between observations.
    pub sample_interval: u64,
    /// A run stops with `Unstable` when any overlap exceeds this fraction of the pair diameter.
    pub max_overlap: Real,
    pub seed: u64,
    /// Worker threads (0 = all cores). Never changes the answer.
    pub threads: usize,
    /// Clamp the normal force at zero so the dashpot never pulls. Off by default
    /// (Eq. 1 and LAMMPS do not clamp, and the paper's e(gamma_n) assumes no
    /// clamp); on, Coulomb's law holds for impulses exactly (see the tests).
    pub clamp_normal_force: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            n: 2000,
            phi: 0.60,
            polydispersity: 0.0,
            diameter: 1.0,
            density: 1.0,
            contact: ContactModel::Hooke,
            kn: 1.0,
            kt_over_kn: 2.0 / 7.0,
            damping: Damping::Restitution(0.7),
            gamma_t: 0.0,
            mu: 0.5,
            shear_rate: 1e-3,
            dt_over_tc: 1.0 / 50.0,
            skin: 0.1,
            hertz_ref_overlap: 0.01,
            sample_interval: 100,
            max_overlap: 0.3,
            seed: 1,
            threads: 1,
            clamp_normal_force: false,
        }
    }
}

/// Largest allowed dt / t_c. Velocity Verlet on the undamped oscillator is stable
/// for omega dt < 2, i.e. dt < 0.64 t_c; the tangential-rotational mode has the
/// same frequency for k_t/k_n = 2/7 and solid spheres, and larger k_t/k_n raise it.
/// We refuse anything above 1/5 so that a valid configuration is well inside.
pub const MAX_DT_OVER_TC: Real = 0.2;

fn finite(name: &'static str, v: Real) -> Result<Real> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DemError::param(name, v, "must be finite"))
    }
}

impl SimConfig {
    /// Checks every parameter's own domain (the box-size check needs the
    /// particles and is done when the box is built).
    pub fn validate(&self) -> Result<()> {
        if self.n < 2 {
            return Err(DemError::param("n", self.n, "need at least 2 particles"));
        }
        if self.n > u32::MAX as usize / 2 {
            return Err(DemError::param(
                "n",
                self.n,
                "too many particles for 32-bit indices",
            ));
        }
        let phi = finite("phi", self.phi)?;
        if !(phi > 0.0 && phi < 0.74) {
            return Err(DemError::param("phi", phi, "must lie in (0, 0.74)"));
        }
        let w = finite("polydispersity", self.polydispersity)?;
        if !(0.0..=0.5).contains(&w) {
            return Err(DemError::param(
                "polydispersity",
                w,
                "relative half-width must lie in [0, 0.5]",
            ));
        }
        for (name, v) in [
            ("diameter", self.diameter),
            ("density", self.density),
            ("kn", self.kn),
        ] {
            if !(finite(name, v)? > 0.0) {
                return Err(DemError::param(name, v, "must be positive"));
            }
        }
        if !(finite("kt_over_kn", self.kt_over_kn)? >= 0.0) {
            return Err(DemError::param(
                "kt_over_kn",
                self.kt_over_kn,
                "must be >= 0",
            ));
        }
        if self.kt_over_kn > 1.0 {
            // Above k_n the tangential-rotational mode outruns the normal one and
            // dt = t_c/50 no longer means what it says.
            return Err(DemError::param(
                "kt_over_kn",
                self.kt_over_kn,
                "must be <= 1 (stability of the tangential mode)",
            ));
        }
        match self.damping {
            Damping::Restitution(e) => {
                let e = finite("restitution", e)?;
                if !(e > 0.0 && e <= 1.0) {
                    return Err(DemError::param("restitution", e, "must lie in (0, 1]"));
                }
            }
            Damping::GammaN(g) => {
                if !(finite("gamma_n", g)? >= 0.0) {
                    return Err(DemError::param("gamma_n", g, "must be >= 0"));
                }
            }
        }
        if !(finite("gamma_t", self.gamma_t)? >= 0.0) {
            return Err(DemError::param("gamma_t", self.gamma_t, "must be >= 0"));
        }
        if !(finite("mu", self.mu)? >= 0.0) {
            return Err(DemError::param("mu", self.mu, "must be >= 0"));
        }
        finite("shear_rate", self.shear_rate)?;
        let f = finite("dt_over_tc", self.dt_over_tc)?;
        if !(f > 0.0) {
            return Err(DemError::param("dt_over_tc", f, "must be positive"));
        }
        if f > MAX_DT_OVER_TC {
            return Err(DemError::param(
                "dt_over_tc",
                f,
                format!(
                    "time step beyond the stability limit (dt/t_c must be <= {MAX_DT_OVER_TC})"
                ),
            ));
        }
        let s = finite("skin", self.skin)?;
        if !(s > 0.0 && s <= 1.0) {
            return Err(DemError::param(
                "skin",
                s,
                "must lie in (0, 1] (fraction of the diameter)",
            ));
        }
        let h = finite("hertz_ref_overlap", self.hertz_ref_overlap)?;
        if !(h > 0.0 && h < 0.5) {
            return Err(DemError::param(
                "hertz_ref_overlap",
                h,
                "must lie in (0, 0.5)",
            ));
        }
        if self.sample_interval == 0 {
            return Err(DemError::param("sample_interval", 0, "must be at least 1"));
        }
        let m = finite("max_overlap", self.max_overlap)?;
        if !(m > 0.0 && m < 1.0) {
            return Err(DemError::param("max_overlap", m, "must lie in (0, 1)"));
        }
        if self.threads > 1024 {
            return Err(DemError::param(
                "threads",
                self.threads,
                "must be <= 1024 (0 = all cores)",
            ));
        }
        Ok(())
    }

    /// For a random initial state (`Simulation::new`): is the cubic box these
    /// parameters imply at least 3 cutoffs wide? Uses the expected volume of
    /// the diameter distribution, E[d^3] = d^3 (1 + w^2) for the uniform
    /// distribution of half-width w; `prepare` checks the drawn diameters again.
    pub fn check_random_box(&self) -> Result<()> {
        self.validate()?;
        let (d, w) = (self.diameter, self.polydispersity);
        let solid = self.n as Real * std::f64::consts::PI / 6.0 * d * d * d * (1.0 + w * w);
        let l = (solid / self.phi).cbrt();
        let reach = (1.0 + w) * d + self.skin * d;
        if l < 3.0 * reach {
            return Err(DemError::param(
                "n",
                self.n,
                format!("box too small for the cutoff: L = {l:.3} < 3 x (2 r_max + skin) = {:.3}; use more particles", 3.0 * reach),
            ));
        }
        Ok(())
    }

    /// True when the run needs tangential springs and rotation at all.
    pub fn frictional(&self) -> bool {
        self.mu > 0.0
    }
}
