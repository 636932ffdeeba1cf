//! Sheared packings: energy and momentum balances, symmetry, determinism
//! across threads, checkpoint identity, and the edges where runs break.

mod common;
use common::*;
use dem_core::{ContactModel, DemError, Kernel, SimConfig, Simulation, Vector};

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
            ..cfg(1.0, 0.0)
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
fn thread_count_does_not_change_the_trajectory() {
    // Large enough for several force and particle chunks.
    let base = SimConfig {
        n: 3000,
        phi: 0.6,
        mu: 0.5,
        shear_rate: 5e-3,
        sample_interval: 37,
        seed: 13,
        ..SimConfig::default()
    };
    let run = |threads: usize| {
        let mut sim = Simulation::new(SimConfig {
            threads,
            ..base.clone()
        })
        .unwrap();
        // The case that needs care: several particle blocks, with pairs
        // crossing between them (their shares are summed last).
        let nl = sim.neighbor_list();
        assert!(
            nl.blocks.len() > 2 && nl.cross.len() > 100,
            "blocks {:?}, {} cross pairs",
            nl.blocks,
            nl.cross.len()
        );
        sim.run(1500).unwrap();
        (
            sim.state_hash(),
            sim.samples()
                .iter()
                .map(|s| s.p.to_bits())
                .collect::<Vec<_>>(),
        )
    };
    let one = run(1);
    assert_eq!(one, run(2), "2 threads differ from 1");
    assert_eq!(one, run(4), "4 threads differ from 1");
}

#[test]
fn kernel_build_does_not_change_the_trajectory() {
    // The four-lane kernel in its AVX2 and portable builds, frictional and
    // frictionless, mono- and polydisperse, Hooke and Hertz.
    for (mu, poly, contact) in [
        (0.5, 0.0, ContactModel::Hooke),
        (0.0, 0.2, ContactModel::Hooke),
        (0.3, 0.2, ContactModel::Hertz),
    ] {
        let cfg = SimConfig {
            n: 1200,
            phi: 0.62,
            mu,
            polydispersity: poly,
            contact,
            shear_rate: 5e-3,
            sample_interval: 29,
            seed: 5,
            ..SimConfig::default()
        };
        let run = |k: Kernel| {
            let mut sim = Simulation::new(cfg.clone()).unwrap();
            sim.set_kernel(k).unwrap();
            sim.run(800).unwrap();
            (
                sim.state_hash(),
                sim.samples()
                    .iter()
                    .map(|s| s.p.to_bits())
                    .collect::<Vec<_>>(),
            )
        };
        let portable = run(Kernel::Portable);
        if Kernel::Avx2.available() {
            assert_eq!(
                portable,
                run(Kernel::Avx2),
                "AVX2 kernel differs (mu {mu}, poly {poly})"
            );
        } else {
            let mut sim = Simulation::new(cfg.clone()).unwrap();
            assert!(
                sim.set_kernel(Kernel::Avx2).is_err(),
                "AVX2 accepted on a CPU without it"
            );
        }
    }
}

#[test]
fn run_call_boundaries_do_not_change_the_trajectory() {
    // Steps inside one `run` call share a pass between one step's closing kick
    // and the next step's opening; run(1) repeatedly never does. Both must
    // give the same bits, with and without threads, with samples between.
    for threads in [1, 2] {
        let cfg = SimConfig {
            n: 1500,
            phi: 0.62,
            shear_rate: 5e-3,
            sample_interval: 7,
            seed: 21,
            threads,
            ..SimConfig::default()
        };
        let mut whole = Simulation::new(cfg.clone()).unwrap();
        whole.run(300).unwrap();
        let mut pieces = Simulation::new(cfg).unwrap();
        for chunk in [1u64, 2, 3, 50, 1, 143, 100] {
            pieces.run(chunk).unwrap();
        }
        assert_eq!(pieces.step_count(), 300);
        assert_eq!(whole.state_hash(), pieces.state_hash(), "{threads} threads");
        let bits = |s: &Simulation| {
            s.samples()
                .iter()
                .map(|x| (x.p.to_bits(), x.tau.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&whole), bits(&pieces));
    }
}

#[test]
fn a_seed_fixes_the_run() {
    let c = SimConfig {
        n: 400,
        seed: 99,
        ..SimConfig::default()
    };
    let mut a = Simulation::new(c.clone()).unwrap();
    let mut b = Simulation::new(c.clone()).unwrap();
    a.run(500).unwrap();
    b.run(500).unwrap();
    assert_eq!(a.state_hash(), b.state_hash());
    let mut other = Simulation::new(SimConfig { seed: 100, ..c }).unwrap();
    other.run(500).unwrap();
    assert_ne!(a.state_hash(), other.state_hash());
}

#[test]
fn restart_continues_bitwise_identically() {
    for contact in [ContactModel::Hooke, ContactModel::Hertz] {
        let c = SimConfig {
            n: 600,
            phi: 0.6,
            mu: 0.5,
            contact,
            shear_rate: 1e-2,
            sample_interval: 25,
            seed: 17,
            ..SimConfig::default()
        };
        let mut a = Simulation::new(c).unwrap();
        a.run(1234).unwrap();
        let bytes = a.checkpoint_bytes();
        a.run(2000).unwrap();
        let mut b = Simulation::from_checkpoint_bytes(&bytes).unwrap();
        b.run(2000).unwrap();
        assert_eq!(
            a.state_hash(),
            b.state_hash(),
            "{contact:?}: restarted run diverged"
        );
        assert_eq!(a.samples(), b.samples());
        assert_eq!(
            a.shear_box().offset.to_bits(),
            b.shear_box().offset.to_bits()
        );
        // The histories were really there to be restored.
        assert!(a.contacts().iter().any(|c| c.4 != Vector::ZERO));
    }
}

#[test]
fn checkpoint_file_round_trip_and_refusals() {
    let c = SimConfig {
        n: 300,
        phi: 0.55,
        shear_rate: 1e-2,
        seed: 2,
        ..SimConfig::default()
    };
    let mut a = Simulation::new(c).unwrap();
    a.run(300).unwrap();
    let dir = std::env::temp_dir().join(format!("jamrheo-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("state.jrck");
    a.save_checkpoint(&path).unwrap();
    let b = Simulation::load_checkpoint(&path).unwrap();
    assert_eq!(a.state_hash(), b.state_hash());

    let good = std::fs::read(&path).unwrap();
    let refused = |bytes: &[u8]| {
        matches!(
            Simulation::from_checkpoint_bytes(bytes),
            Err(DemError::Checkpoint(_))
        )
    };
    assert!(refused(&good[..good.len() - 1]), "truncated file accepted");
    assert!(refused(&good[..good.len() / 2]), "half file accepted");
    assert!(refused(&good[..10]), "header-only file accepted");
    assert!(refused(b""), "empty file accepted");
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x10;
    assert!(refused(&flipped), "corrupted file accepted");
    assert!(
        refused(b"\x89PNG\r\n\x1a\n not a checkpoint at all"),
        "foreign file accepted"
    );
    let mut version = good.clone();
    version[8] = 99;
    assert!(refused(&version), "unknown version accepted");
    assert!(matches!(
        Simulation::load_checkpoint(dir.join("missing")),
        Err(DemError::Io(_))
    ));
    std::fs::remove_dir_all(&dir).ok();
}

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
            assert_eq!(sim.step_count(), step, "state left at the failing step");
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
