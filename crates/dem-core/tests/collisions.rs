//! Binary collisions against closed forms.

use dem_core::contact::HERTZ_TC_FACTOR;
use dem_core::{ContactModel, Damping, SimConfig, Simulation, Vector};

/// Two spheres of diameter 1 in a 10^3 box without shear.
fn pair(cfg: SimConfig, x: [Vector; 2], v: [Vector; 2], w: [Vector; 2]) -> Simulation {
    let cfg = SimConfig {
        n: 2,
        shear_rate: 0.0,
        sample_interval: 1_000_000,
        ..cfg
    };
    Simulation::from_state(cfg, Vector::splat(10.0), &x, &v, &w, &[1.0, 1.0]).expect("pair state")
}

fn cfg(e: f64, mu: f64) -> SimConfig {
    SimConfig {
        damping: Damping::Restitution(e),
        mu,
        ..SimConfig::default()
    }
}

/// Step until the pair has touched and separated again; returns the number of
/// steps in contact.
fn collide(sim: &mut Simulation) -> u64 {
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
fn angular_momentum(sim: &Simulation) -> Vector {
    let p = sim.particles();
    (0..p.len()).fold(Vector::ZERO, |acc, i| {
        acc + p.x[i].cross(p.v[i]) * p.mass[i] + p.w[i] / p.inv_inertia[i]
    })
}

fn head_on(cfg: SimConfig, v0: f64) -> (f64, f64, f64) {
    // Gap of 0.01 d, approaching along x at relative speed v0.
    let x = [Vector::new(4.0, 5.0, 5.0), Vector::new(5.01, 5.0, 5.0)];
    let v = [
        Vector::new(0.5 * v0, 0.0, 0.0),
        Vector::new(-0.5 * v0, 0.0, 0.0),
    ];
    let mut sim = pair(cfg, x, v, [Vector::ZERO; 2]);
    let steps = collide(&mut sim);
    let p = sim.particles();
    let e = (p.v[1].x - p.v[0].x) / v0;
    (e, steps as f64 * sim.dt(), sim.collision_time())
}

#[test]
fn hooke_restitution_and_duration_match_closed_form() {
    for e in [0.3, 0.5, 0.7, 0.9, 1.0] {
        for (frac, tol_e) in [(1.0 / 50.0, 0.015), (1.0 / 400.0, 0.002)] {
            let (e_num, t_num, t_c) = head_on(
                SimConfig {
                    dt_over_tc: frac,
                    ..cfg(e, 0.0)
                },
                0.1,
            );
            // t_c = pi / sqrt(k/m_eff - gamma^2/4); the measured duration is counted
            // in whole steps, so it can be off by one step.
            let dt = frac * t_c;
            assert!(
                (t_num - t_c).abs() <= 1.01 * dt,
                "e={e} dt=t_c*{frac}: duration {t_num} vs {t_c}"
            );
            // The dashpot force jumps at first touch, so the restitution error is
            // first order in dt (see the next test); it vanishes as dt -> 0.
            assert!(
                (e_num - e).abs() < tol_e,
                "e={e} dt=t_c*{frac}: measured restitution {e_num}"
            );
        }
    }
}

#[test]
fn hooke_restitution_error_shrinks_with_dt() {
    let err = |frac: f64| {
        let (e_num, _, _) = head_on(
            SimConfig {
                dt_over_tc: frac,
                ..cfg(0.7, 0.0)
            },
            0.1,
        );
        (e_num - 0.7).abs()
    };
    let (coarse, fine) = (err(1.0 / 25.0), err(1.0 / 200.0));
    assert!(
        fine < coarse / 4.0,
        "restitution error {coarse} at t_c/25, {fine} at t_c/200"
    );
    assert!(fine < 2e-3);
}

#[test]
fn hooke_restitution_independent_of_impact_speed() {
    let c = SimConfig {
        dt_over_tc: 1.0 / 400.0,
        ..cfg(0.7, 0.0)
    };
    let (e1, t1, _) = head_on(c.clone(), 0.01);
    let (e2, t2, _) = head_on(c, 0.3);
    assert!(
        (e1 - e2).abs() < 0.003 && (t1 - t2).abs() < 0.01 * t1,
        "{e1} {e2} {t1} {t2}"
    );
}

#[test]
fn hertz_duration_matches_closed_form() {
    // Elastic Hertz: t_c = 2.9432 delta_max / v0, delta_max = (5 m_eff v0^2 / (4 K))^(2/5),
    // K = k_n / sqrt(d) for equal spheres (d_ij = 4 R_eff = d).
    let meff = std::f64::consts::PI / 12.0;
    for v0 in [0.01, 0.05, 0.2] {
        let c = SimConfig {
            contact: ContactModel::Hertz,
            dt_over_tc: 1.0 / 200.0,
            ..cfg(1.0, 0.0)
        };
        let (e_num, t_num, _) = head_on(c.clone(), v0);
        let dmax = (5.0 * meff * v0 * v0 / 4.0_f64).powf(0.4);
        let t_exact = HERTZ_TC_FACTOR * dmax / v0;
        let sim = pair(
            c,
            [Vector::new(4.0, 5.0, 5.0), Vector::new(5.5, 5.0, 5.0)],
            [Vector::ZERO; 2],
            [Vector::ZERO; 2],
        );
        let dt = sim.dt();
        assert!(
            (t_num - t_exact).abs() <= dt + 0.005 * t_exact,
            "v0={v0}: {t_num} vs {t_exact} (dt {dt})"
        );
        assert!(
            (e_num - 1.0).abs() < 2e-3,
            "elastic Hertz restitution {e_num}"
        );
    }
}

#[test]
fn hertz_damping_gives_requested_restitution_at_reference_speed() {
    // gamma_n is chosen so the collision that reaches delta_ref = 0.01 d has
    // restitution e; the reference impact speed follows from energy.
    let meff = std::f64::consts::PI / 12.0;
    let v_ref = (0.8 * 0.01_f64.powf(2.5) / meff).sqrt();
    let c = SimConfig {
        contact: ContactModel::Hertz,
        dt_over_tc: 1.0 / 200.0,
        ..cfg(0.7, 0.0)
    };
    let (e_num, _, _) = head_on(c.clone(), v_ref);
    assert!(
        (e_num - 0.7).abs() < 0.01,
        "Hertz e at reference speed: {e_num}"
    );
    // Hertz restitution falls with impact speed (Kuwabara-Kono-like trend).
    let (e_fast, _, _) = head_on(c, 5.0 * v_ref);
    assert!(e_fast < e_num, "{e_fast} should be below {e_num}");
}

#[test]
fn gamma_n_given_directly_is_used() {
    let c = SimConfig {
        damping: Damping::GammaN(0.2),
        mu: 0.0,
        ..SimConfig::default()
    };
    let m = dem_core::Material::from_config(&c).unwrap();
    let meff = std::f64::consts::PI / 12.0;
    let w = (1.0 / meff - 0.01_f64).sqrt();
    assert!((m.t_c - std::f64::consts::PI / w).abs() < 1e-12);
    assert!((m.restitution - (-0.1 * m.t_c).exp()).abs() < 1e-12);
}

/// Oblique impact: j comes in along -x with normal speed vn and tangential
/// speed vt along y. Speeds are small enough (vt t_c << d and vt^2 t_c << vn d)
/// that the normal barely turns during the contact, as Walton's analysis
/// assumes (Hooke contacts are scale-free, so small speeds lose nothing). Returns (normal impulse on i along -x, tangential impulse on i
/// along y, measured e, change of the tangential contact-point velocity,
/// angular momentum drift).
fn oblique(cfg: SimConfig, vn: f64, vt: f64) -> (f64, f64, f64, f64, f64) {
    let x = [
        Vector::new(4.0, 5.0, 5.0),
        Vector::new(5.0 + 2.0 * vn, 5.0, 5.0),
    ];
    let v = [Vector::ZERO, Vector::new(-vn, vt, 0.0)];
    let mut sim = pair(cfg, x, v, [Vector::ZERO; 2]);
    let l0 = angular_momentum(&sim);
    let contact_vt = |s: &dem_core::Simulation| {
        // Tangential (y) velocity of j's contact point relative to i's (n = -x from j to i... i sits at -x).
        let p = s.particles();
        let n = (p.x[1] - p.x[0]).normalize();
        let vrel = p.v[1] - p.v[0] - (p.w[1] * p.radius[1] + p.w[0] * p.radius[0]).cross(n);
        vrel.y
    };
    let vt0 = contact_vt(&sim);
    collide(&mut sim);
    let p = sim.particles();
    let jn = -p.v[0].x * p.mass[0];
    let jt = p.v[0].y * p.mass[0];
    let e = (p.v[1].x - p.v[0].x) / vn;
    let dl = (angular_momentum(&sim) - l0).length();
    (jn, jt, e, contact_vt(&sim) - vt0, dl)
}

#[test]
fn oblique_sticking_and_sliding_obey_coulomb_and_conserve_angular_momentum() {
    let mu = 0.5;
    for clamp in [false, true] {
        for vt_over_vn in [0.05, 0.3, 2.0, 10.0] {
            let c = SimConfig {
                clamp_normal_force: clamp,
                ..cfg(0.7, mu)
            };
            let vn = 1e-6;
            let (jn, jt, _e, _, dl) = oblique(c, vn, vn * vt_over_vn);
            assert!(jn > 0.0);
            // Angular momentum about any fixed point: the contact torques use the
            // overlap midpoint, so this holds to round-off.
            let scale = jn * 10.0;
            assert!(
                dl < 1e-10 * scale,
                "clamp={clamp} vt/vn={vt_over_vn}: |dL| = {dl}"
            );
            if clamp {
                // With a never-attractive normal force, |F_t| <= mu F_n at every
                // step implies the impulse bound (the normal turns by < 1e-4 rad).
                assert!(
                    jt.abs() <= mu * jn * 1.003,
                    "vt/vn={vt_over_vn}: J_t={jt} > mu J_n={}",
                    mu * jn
                );
            }
        }
    }
}

#[test]
fn sticking_impact_stays_below_the_walton_sliding_value() {
    // Below the gross-sliding threshold the spring reverses the tangential
    // contact velocity and the tangential impulse stays below mu J_n.
    let mu = 0.5;
    let vn = 1e-6;
    let c = SimConfig {
        clamp_normal_force: true,
        dt_over_tc: 1.0 / 200.0,
        ..cfg(0.7, mu)
    };
    let (jn, jt, e, dvt, _) = oblique(c, vn, 0.1 * vn);
    assert!(
        jt.abs() < 0.5 * mu * jn,
        "sticking impulse {jt} vs mu J_n {}",
        mu * jn
    );
    assert!(dvt.abs() < 3.5 * mu * (1.0 + e) * vn);
    assert!(
        dvt.abs() > 0.1 * vn,
        "tangential velocity should be reversed, changed by {dvt}"
    );
}

#[test]
fn gross_sliding_follows_walton() {
    // Walton: in gross sliding the tangential contact velocity changes by
    // (7/2) mu (1 + e) v_n for equal solid spheres, and e is unaffected by friction.
    let mu = 0.5;
    let vn = 1e-6;
    let c = SimConfig {
        clamp_normal_force: true,
        dt_over_tc: 1.0 / 200.0,
        ..cfg(0.7, mu)
    };
    let (_, _, e_fric, dvt, _) = oblique(c.clone(), vn, 20.0 * vn);
    let (_, _, e_free, _, _) = oblique(SimConfig { mu: 0.0, ..c }, vn, 20.0 * vn);
    let walton = 3.5 * mu * (1.0 + e_fric) * vn;
    assert!(
        (dvt.abs() - walton).abs() < 0.01 * walton,
        "dv_t = {dvt}, Walton {walton}"
    );
    assert!(
        (e_fric - e_free).abs() < 1e-3,
        "friction changed e: {e_fric} vs {e_free}"
    );
}

#[test]
fn unclamped_dashpot_exceeds_coulomb_impulse_by_known_amount() {
    // Without the clamp (Eq. 1, LAMMPS), the dashpot pulls at the end of the
    // contact while |F_t| <= mu |F_n| still allows friction, so in gross sliding
    // J_t / (mu J_n) = int |F_n| dt / int F_n dt, which for the linear
    // oscillator with e = 0.7 is 1.0214 (quadrature of the exact solution).
    // This documents the difference between the two modes.
    let mu = 0.5;
    let vn = 1e-6;
    let c = SimConfig {
        dt_over_tc: 1.0 / 400.0,
        ..cfg(0.7, mu)
    };
    let (jn, jt, _, _, _) = oblique(c, vn, 20.0 * vn);
    let ratio = jt.abs() / (mu * jn);
    assert!((ratio - 1.0214).abs() < 0.004, "J_t/(mu J_n) = {ratio}");
}

#[test]
fn frictionless_pair_gets_no_spin_and_no_history() {
    let x = [Vector::new(4.0, 5.0, 5.0), Vector::new(5.0, 5.0, 5.0)];
    let v = [Vector::ZERO, Vector::new(-0.01, 0.02, 0.0)];
    let mut sim = pair(cfg(0.7, 0.0), x, v, [Vector::ZERO; 2]);
    collide(&mut sim);
    assert!(sim.particles().w.iter().all(|w| *w == Vector::ZERO));
    assert!(sim.neighbor_list().history.is_empty());
}
