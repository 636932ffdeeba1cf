//! The edges: bad parameters are refused by name, blow-ups stop with the
//! step and the cause, and the densest preparations still shear.

use dem_core::{ContactModel, DemError, SimConfig, Simulation, Vector};

fn param_name(r: Result<Simulation, DemError>) -> &'static str {
    match r {
        Err(DemError::InvalidParameter { name, .. }) => name,
        Err(e) => panic!("expected InvalidParameter, got {e}"),
        Ok(_) => panic!("expected an error"),
    }
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let d = SimConfig {
        n: 200,
        ..SimConfig::default()
    };
    let cases: Vec<(&str, SimConfig)> = vec![
        (
            "phi",
            SimConfig {
                phi: 0.0,
                ..d.clone()
            },
        ),
        (
            "phi",
            SimConfig {
                phi: 0.74,
                ..d.clone()
            },
        ),
        (
            "phi",
            SimConfig {
                phi: f64::NAN,
                ..d.clone()
            },
        ),
        (
            "mu",
            SimConfig {
                mu: -0.1,
                ..d.clone()
            },
        ),
        (
            "restitution",
            SimConfig {
                damping: dem_core::Damping::Restitution(0.0),
                ..d.clone()
            },
        ),
        (
            "restitution",
            SimConfig {
                damping: dem_core::Damping::Restitution(1.2),
                ..d.clone()
            },
        ),
        (
            "gamma_n",
            SimConfig {
                damping: dem_core::Damping::GammaN(-1.0),
                ..d.clone()
            },
        ),
        (
            "gamma_n",
            SimConfig {
                damping: dem_core::Damping::GammaN(10.0),
                ..d.clone()
            },
        ),
        (
            "kn",
            SimConfig {
                kn: 0.0,
                ..d.clone()
            },
        ),
        (
            "density",
            SimConfig {
                density: -1.0,
                ..d.clone()
            },
        ),
        (
            "diameter",
            SimConfig {
                diameter: 0.0,
                ..d.clone()
            },
        ),
        (
            "kt_over_kn",
            SimConfig {
                kt_over_kn: -0.5,
                ..d.clone()
            },
        ),
        (
            "dt_over_tc",
            SimConfig {
                dt_over_tc: 0.5,
                ..d.clone()
            },
        ),
        (
            "dt_over_tc",
            SimConfig {
                dt_over_tc: 0.0,
                ..d.clone()
            },
        ),
        (
            "shear_rate",
            SimConfig {
                shear_rate: f64::INFINITY,
                ..d.clone()
            },
        ),
        (
            "skin",
            SimConfig {
                skin: 0.0,
                ..d.clone()
            },
        ),
        (
            "polydispersity",
            SimConfig {
                polydispersity: 0.9,
                ..d.clone()
            },
        ),
        (
            "sample_interval",
            SimConfig {
                sample_interval: 0,
                ..d.clone()
            },
        ),
        ("n", SimConfig { n: 1, ..d.clone() }),
        ("n", SimConfig { n: 20, ..d.clone() }), // box too small for the cutoff
        (
            "phi",
            SimConfig {
                phi: 0.72,
                ..d.clone()
            },
        ), // beyond what preparation supports
    ];
    for (name, c) in cases {
        assert_eq!(param_name(Simulation::new(c.clone())), name, "for {c:?}");
    }
    // The box check is also available without building anything.
    let small = SimConfig { n: 20, ..d.clone() };
    assert!(matches!(
        small.check_random_box(),
        Err(DemError::InvalidParameter { name: "n", .. })
    ));
    assert!(d.check_random_box().is_ok());
}

#[test]
fn blow_ups_stop_with_the_step_and_the_cause() {
    // Two spheres thrown at each other far too fast for the contact stiffness.
    let x = [Vector::new(4.0, 5.0, 5.0), Vector::new(5.05, 5.0, 5.0)];
    let v = [Vector::new(2.0, 0.0, 0.0), Vector::new(-2.0, 0.0, 0.0)];
    let cfg = SimConfig {
        n: 2,
        shear_rate: 0.0,
        ..SimConfig::default()
    };
    let mut sim = Simulation::from_state(
        cfg.clone(),
        Vector::splat(10.0),
        &x,
        &v,
        &[Vector::ZERO; 2],
        &[1.0, 1.0],
    )
    .unwrap();
    match sim.run(1000) {
        Err(DemError::Unstable { step, cause }) => {
            assert!(step > 0 && step < 1000);
            assert!(cause.contains("overlap"), "{cause}");
            // The overlap is found inside the step it names, before its count.
            assert_eq!(
                sim.step_count() + 1,
                step,
                "state left inside the failing step"
            );
        }
        other => panic!("expected Unstable, got {other:?}"),
    }
    // A state that starts beyond the threshold is refused at once.
    let x = [Vector::new(4.0, 5.0, 5.0), Vector::new(4.4, 5.0, 5.0)];
    let r = Simulation::from_state(
        cfg.clone(),
        Vector::splat(10.0),
        &x,
        &[Vector::ZERO; 2],
        &[Vector::ZERO; 2],
        &[1.0, 1.0],
    );
    assert!(
        matches!(r, Err(DemError::Unstable { step: 0, .. })),
        "{r:?}"
    );
    // Coincident centres (a NaN force) are refused before anything runs.
    let same = [Vector::new(4.0, 5.0, 5.0); 2];
    let r = Simulation::from_state(
        cfg.clone(),
        Vector::splat(10.0),
        &same,
        &[Vector::ZERO; 2],
        &[Vector::ZERO; 2],
        &[1.0, 1.0],
    );
    assert!(
        matches!(r, Err(DemError::Unstable { step: 0, .. })),
        "{r:?}"
    );
    // Non-finite input is refused by name.
    let r = Simulation::from_state(
        cfg,
        Vector::splat(10.0),
        &[Vector::new(f64::NAN, 0.0, 0.0), x[1]],
        &[Vector::ZERO; 2],
        &[Vector::ZERO; 2],
        &[1.0, 1.0],
    );
    assert!(
        matches!(
            r,
            Err(DemError::InvalidState {
                name: "positions",
                ..
            })
        ),
        "{r:?}"
    );
}

#[test]
fn preparation_reaches_0_70_and_shears_without_blowing_up() {
    for (phi, contact) in [
        (0.05, ContactModel::Hooke),
        (0.64, ContactModel::Hooke),
        (0.70, ContactModel::Hooke),
        (0.70, ContactModel::Hertz),
    ] {
        let c = SimConfig {
            n: 500,
            phi,
            contact,
            mu: 0.5,
            sample_interval: 50,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(c).unwrap();
        assert!((sim.volume_fraction() - phi).abs() < 1e-12);
        sim.run(2000).unwrap();
        let s = sim.samples().last().unwrap();
        assert!(
            s.p.is_finite() && s.tau.is_finite() && s.max_overlap < 0.3,
            "phi={phi}: {s:?}"
        );
        if phi >= 0.64 {
            assert!(
                s.z > 4.0,
                "phi={phi}: jammed packing should be well connected, Z = {}",
                s.z
            );
        }
    }
}

/// Lengths scale with the diameter: a tiny or a large mean diameter prepares
/// the same packing in its own units (found by the fuzz campaign: an absolute
/// preparation skin made a 1e-9 box ask for gigabytes).
#[test]
fn preparation_is_scale_free() {
    for d in [2f64.powi(-30), 1e-3, 1.0] {
        let c = SimConfig {
            n: 277,
            diameter: d,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(c).expect("a valid packing");
        sim.run(20).unwrap_or_else(|e| panic!("d = {d}: {e}"));
        let phi = sim.volume_fraction();
        assert!((phi - 0.6).abs() < 1e-9, "d = {d}: phi = {phi}");
    }
}
