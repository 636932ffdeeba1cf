//! dem-core: discrete element simulation of soft frictional spheres in
//! homogeneous simple shear (Lees-Edwards), after Section II of Chialvo, Sun &
//! Sundaresan, Phys. Rev. E 85, 021305 (2012). No Python in here.
//!
//! Units: the mean diameter d, the solid density rho_s and the normal
//! stiffness k_n are 1 by default, so the dimensionless shear rate
//! gamma_hat = gamma_dot d / sqrt(k_n / (rho_s d)) equals `shear_rate`.

pub mod checkpoint;
pub mod config;
pub mod contact;
pub mod diagnostics;
pub mod error;
pub mod forces;
mod integrate;
pub mod lanes;
pub mod lees_edwards;
pub mod math;
pub mod neighbor;
pub mod observe;
pub mod parallel;
pub mod particles;
pub mod prepare;
pub mod rng;
pub mod simulation;
pub mod stability;

pub use config::{ContactModel, Damping, SimConfig};
pub use contact::Material;
pub use diagnostics::Contact;
pub use error::{DemError, Result};
pub use forces::Kernel;
pub use lees_edwards::ShearBox;
pub use math::{Real, Tensor, Vector};
pub use observe::Sample;
pub use particles::Particles;
pub use simulation::{GivenState, Simulation, Stage, StageTimes, StateExtras};

pub const VERSION: &str = env!("CARGO_PKG_VERSION");
