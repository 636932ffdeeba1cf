//! Physics balances of sheared packings: energy conservation and its dt^2
//! error, work against dissipation, momentum, stress symmetry and sign, and
//! that a frictionless packing carries no tangential state.

use dem_core::{Damping, SimConfig, Simulation, Vector};

#[test]
fn energy_is_conserved_at_e_1_and_the_error_scales_as_dt_squared() {
    // Frictionless elastic gas with random velocities: kinetic plus spring
    // energy is conserved up to the integrator's O(dt^2) error.
    let run = |frac: f64, seed: u64| {
        let base = SimConfig {
            n: 300,
            phi: 0.35,
            mu: 0.0,
            shear_rate: 0.0,
            dt_over_tc: frac,
            seed,
            damping: Damping::Restitution(1.0),
            ..SimConfig::default()
        };
        let prepared = Simulation::new(base.clone()).unwrap();
        let p = prepared.particles();
        let mut rng = dem_core::rng::Rng::new(2);
        let v: Vec<Vector> = (0..p.len())
            .map(|_| Vector::new(rng.normal(), rng.normal(), rng.normal()) * 0.05)
            .collect();
        let d: Vec<f64> = p.radius.iter().map(|r| 2.0 * r).collect();
        let mut sim = Simulation::from_state(
            base,
            prepared.shear_box().l,
            &p.x,
            &v,
            &vec![Vector::ZERO; p.len()],
            &d,
        )
        .unwrap();
        let e0 = sim.total_energy();
        let t_end = 400.0 * sim.collision_time();
        let nsteps = (t_end / sim.dt()).round() as u64;
        let mut worst: f64 = 0.0;
        let chunk = (nsteps / 400).max(1);
        let mut done = 0;
        while done < nsteps {
            sim.run(chunk).unwrap();
            done += chunk;
            worst = worst.max((sim.total_energy() - e0).abs() / e0);
        }
        worst
    };
    // Contacts open and close between steps (a kink in the force), so the
    // asymptotic dt^2 regime starts below t_c/50: measure the order between
    // t_c/50 and t_c/200 (two halvings). The gas is chaotic and each
    // collision's error has a random sign, so one trajectory's worst error is
    // a random walk (single seeds give orders from 1.5 to 2.4): the order is
    // taken from the mean over four seeds.
    let seeds = [11u64, 12, 13, 14];
    let mean = |frac: f64| {
        let errs: Vec<f64> = seeds.iter().map(|&s| run(frac, s)).collect();
        for e in &errs {
            assert!(
                *e < 1e-3,
                "energy error {e} at dt = t_c * {frac} over 400 collision times"
            );
        }
        errs.iter().sum::<f64>() / errs.len() as f64
    };
    let coarse = mean(1.0 / 50.0);
    let fine = mean(1.0 / 200.0);
    let order = (coarse / fine).log2() / 2.0;
    assert!(
        (1.6..2.6).contains(&order),
        "error ratio {coarse}/{fine} gives order {order}"
    );
}

#[test]
fn steady_shear_work_equals_dissipation() {
    // tau * rate * V (the work of the boundaries) against the dissipation the
    // engine tallies (dashpots, Coulomb sliding, springs lost when contacts open).
    let c = SimConfig {
        n: 500,
        phi: 0.58,
        mu: 0.5,
        shear_rate: 1e-2,
        sample_interval: 10,
        seed: 21,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    let steps_per_strain = sim.steps_for_strain(1.0).unwrap();
    sim.run(3 * steps_per_strain).unwrap();
    sim.take_samples();
    sim.run(10 * steps_per_strain).unwrap();
    let s = sim.samples();
    let input: f64 = s.iter().map(|s| s.power_input).sum::<f64>() / s.len() as f64;
    let diss: f64 = s.iter().map(|s| s.dissipation).sum::<f64>() / s.len() as f64;
    assert!(input > 0.0);
    assert!(
        (input - diss).abs() < 0.02 * input,
        "work {input} vs dissipation {diss}"
    );
}

#[test]
fn momentum_is_conserved_in_the_sheared_frame() {
    let c = SimConfig {
        n: 500,
        phi: 0.6,
        mu: 0.5,
        shear_rate: 1e-2,
        seed: 5,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    let peculiar = |s: &Simulation| {
        let p = s.particles();
        (0..p.len()).fold(Vector::ZERO, |a, i| {
            a + (p.v[i] - Vector::new(s.shear_box().streaming_vx(p.x[i].z), 0.0, 0.0)) * p.mass[i]
        })
    };
    let scale: f64 = {
        let p = sim.particles();
        p.mass.iter().sum::<f64>() * sim.shear_box().jump()
    };
    let m0 = peculiar(&sim);
    for _ in 0..20 {
        sim.run(500).unwrap();
        let m = sim.momentum();
        // y and z: no boundary term at all.
        assert!(
            m.y.abs() < 1e-12 * scale && m.z.abs() < 1e-12 * scale,
            "P = {m}"
        );
        // x about the streaming profile: changes only by -rate P_z dt, which is 0.
        assert!(
            (peculiar(&sim) - m0).x.abs() < 1e-10 * scale,
            "peculiar P_x drifted"
        );
    }
}

#[test]
fn stress_is_symmetric_without_friction_and_positive_in_compression() {
    let c = SimConfig {
        n: 500,
        phi: 0.62,
        mu: 0.0,
        shear_rate: 1e-3,
        sample_interval: 50,
        seed: 8,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    sim.run(5000).unwrap();
    for s in sim.samples() {
        let t = &s.stress;
        let scale = s.p.abs().max(1e-300);
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            assert!(
                (t[a][b] - t[b][a]).abs() < 1e-12 * scale,
                "sigma_{a}{b} != sigma_{b}{a}"
            );
        }
        assert!(s.p > 0.0);
    }
    let late = &sim.samples()[sim.samples().len() / 2..];
    let tau: f64 = late.iter().map(|s| s.tau).sum::<f64>() / late.len() as f64;
    assert!(
        tau > 0.0,
        "tau must be positive for a positive shear rate, got {tau}"
    );
}

#[test]
fn mu_zero_carries_no_tangential_state() {
    let c = SimConfig {
        n: 300,
        phi: 0.6,
        mu: 0.0,
        seed: 4,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    sim.run(500).unwrap();
    assert!(sim.neighbor_list().history.is_empty());
    assert!(sim.particles().w.iter().all(|w| *w == Vector::ZERO));
    assert!(sim.particles().torque.iter().all(|t| *t == Vector::ZERO));
}
