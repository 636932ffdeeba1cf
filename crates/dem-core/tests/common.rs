//! Shared helpers for the integration tests (included with `mod common;`).
#![allow(dead_code)]

use dem_core::{Damping, SimConfig, Simulation, Vector};

/// Two spheres of diameter 1 in a 10^3 box without shear.
pub fn pair(cfg: SimConfig, x: [Vector; 2], v: [Vector; 2], w: [Vector; 2]) -> Simulation {
    let cfg = SimConfig {
        n: 2,
        shear_rate: 0.0,
        sample_interval: 1_000_000,
        ..cfg
    };
    Simulation::from_state(cfg, Vector::splat(10.0), &x, &v, &w, &[1.0, 1.0]).expect("pair state")
}

pub fn cfg(e: f64, mu: f64) -> SimConfig {
    SimConfig {
        damping: Damping::Restitution(e),
        mu,
        ..SimConfig::default()
    }
}

/// Step until the pair has touched and separated again; returns the number of
/// steps in contact.
pub fn collide(sim: &mut Simulation) -> u64 {
    let mut touching = 0u64;
    let mut started = false;
    for _ in 0..200_000 {
        sim.run(1).expect("step");
        let now = !sim.contacts().is_empty();
        if now {
            started = true;
            touching += 1;
        } else if started {
            return touching;
        }
    }
    panic!("collision never ended");
}

/// Total angular momentum about the origin (orbital + spin), unwrapped box.
pub fn angular_momentum(sim: &Simulation) -> Vector {
    let p = sim.particles();
    (0..p.len()).fold(Vector::ZERO, |acc, i| {
        acc + p.x[i].cross(p.v[i]) * p.mass[i] + p.w[i] / p.inv_inertia[i]
    })
}
