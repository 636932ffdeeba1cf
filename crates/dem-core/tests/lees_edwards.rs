//! Lees-Edwards boundaries: image consistency, exact neighbour lists, and the
//! free-streaming kinetic stress.

use dem_core::{ContactModel, Damping, SimConfig, Simulation, Vector};

#[test]
fn straddling_pair_sees_bulk_separation_and_relative_velocity() {
    let l = Vector::new(7.0, 6.0, 8.0);
    let rate = 0.37;
    let mut bx = dem_core::ShearBox::new(l, rate);
    for t in [0.0, 1.3, 17.9, 123.4] {
        bx.offset = (rate * l.z * t).rem_euclid(l.x);
        for (dx, dy, dz) in [(0.3, -0.2, 0.5), (-0.6, 0.1, 0.4), (0.05, 0.7, 0.2)] {
            // i just below the top face, j's true position just above the bottom
            // face, where the image of j above sits at (x_j + offset, y_j, z_j + L_z).
            let xi = Vector::new(3.1, 2.0, l.z - 0.1);
            let x_img = xi - Vector::new(dx, dy, dz);
            let mut xj = x_img - Vector::new(bx.offset, 0.0, l.z);
            xj.x = xj.x.rem_euclid(l.x);
            let vi = Vector::new(bx.streaming_vx(xi.z) + 0.01, 0.02, -0.03);
            // Same peculiar velocity for j in both pictures.
            let pec = Vector::new(-0.04, 0.01, 0.05);
            let vj = pec + Vector::new(bx.streaming_vx(xj.z), 0.0, 0.0);
            let vj_img = pec + Vector::new(bx.streaming_vx(x_img.z), 0.0, 0.0);
            let (d, dvx) = bx.separation(xi, xj);
            let dv = vi - vj + Vector::new(dvx, 0.0, 0.0);
            let d_bulk = xi - x_img;
            let dv_bulk = vi - vj_img;
            assert!((d - d_bulk).length() < 1e-12, "t={t}: {d} vs {d_bulk}");
            assert!((dv - dv_bulk).length() < 1e-12, "t={t}: {dv} vs {dv_bulk}");
            // And the reverse pair is the exact negative.
            let (d2, dvx2) = bx.separation(xj, xi);
            assert_eq!(d2, -d);
            assert_eq!(dvx2, -dvx);
        }
    }
}

/// The same frictional collision, once in the bulk and once straddling the
/// z faces of a sheared box: the relative motion must agree.
#[test]
fn collision_across_the_boundary_matches_bulk_collision() {
    let l = Vector::new(8.0, 8.0, 8.0);
    let rate = 0.05;
    let cfg = SimConfig {
        n: 2,
        shear_rate: rate,
        mu: 0.5,
        sample_interval: 1_000_000,
        ..SimConfig::default()
    };
    let run = |z0: f64| {
        // Pair separated mainly along z, centred at height z0.
        let xa = Vector::new(4.0, 4.0, z0 + 0.52);
        let xb = Vector::new(3.8, 4.1, z0 - 0.52);
        let s = |x: Vector| Vector::new(rate * (x.z - 0.5 * l.z), 0.0, 0.0);
        let pec_a = Vector::new(0.0, 0.0, -0.02);
        let pec_b = Vector::new(0.01, 0.0, 0.02);
        let mut sim = Simulation::from_state(
            cfg.clone(),
            l,
            &[xa, xb],
            &[pec_a + s(xa), pec_b + s(xb)],
            &[Vector::ZERO; 2],
            &[1.0, 1.0],
        )
        .unwrap();
        let mut out = Vec::new();
        for _ in 0..150 {
            sim.run(1).unwrap();
            let p = sim.particles();
            let (d, dvx) = sim.shear_box().separation(p.x[0], p.x[1]);
            out.push((
                d,
                p.v[0] - p.v[1] + Vector::new(dvx, 0.0, 0.0),
                p.w[0],
                p.w[1],
            ));
        }
        out
    };
    let bulk = run(4.0);
    let edge = run(0.0); // b starts below z = 0 and is wrapped to the top
    for (k, (a, b)) in bulk.iter().zip(&edge).enumerate() {
        assert!(
            (a.0 - b.0).length() < 1e-9,
            "step {k}: separation {} vs {}",
            a.0,
            b.0
        );
        assert!(
            (a.1 - b.1).length() < 1e-9,
            "step {k}: relative velocity {} vs {}",
            a.1,
            b.1
        );
        assert!(
            (a.2 - b.2).length() < 1e-8 && (a.3 - b.3).length() < 1e-8,
            "step {k}: spins differ"
        );
    }
    assert!(
        bulk.iter().any(|s| s.0.length() < 1.0),
        "the pair never touched"
    );
}

fn assert_lists_exact(cfg: SimConfig, steps: usize) {
    let mut sim = Simulation::new(cfg).unwrap();
    let rebuilds0 = sim.neighbor_list().rebuilds;
    let mut crossings_seen = false;
    for s in 0..steps {
        sim.run(1).unwrap();
        let mut a = sim.list_contacts();
        let mut b = sim.brute_force_contacts();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b, "contact sets differ at step {s}");
        let lz = sim.shear_box().l.z;
        crossings_seen |= sim
            .particles()
            .x
            .iter()
            .any(|x| x.z < 0.05 || x.z > lz - 0.05);
    }
    assert!(
        sim.neighbor_list().rebuilds > rebuilds0 + 3,
        "test too short: the list was hardly rebuilt"
    );
    assert!(crossings_seen);
}

#[test]
fn neighbour_list_finds_exactly_the_brute_force_contacts_hooke() {
    assert_lists_exact(
        SimConfig {
            n: 400,
            phi: 0.62,
            shear_rate: 0.02,
            seed: 3,
            ..SimConfig::default()
        },
        3000,
    );
}

#[test]
fn neighbour_list_finds_exactly_the_brute_force_contacts_polydisperse_hertz() {
    let c = SimConfig {
        n: 400,
        phi: 0.55,
        polydispersity: 0.3,
        contact: ContactModel::Hertz,
        shear_rate: 0.01,
        skin: 0.05,
        seed: 4,
        ..SimConfig::default()
    };
    assert_lists_exact(c, 3000);
}

#[test]
fn neighbour_list_exact_in_a_fast_dilute_gas() {
    // Large rate: the offset sweeps the box quickly and pairs meet across the faces.
    let c = SimConfig {
        n: 300,
        phi: 0.2,
        shear_rate: 0.03,
        mu: 0.0,
        seed: 5,
        ..SimConfig::default()
    };
    assert_lists_exact(c, 2000);
}

#[test]
fn free_streaming_kinetic_stress_follows_exact_evolution() {
    // Spheres so sparse that none ever touches; then every particle keeps its
    // lab velocity and the peculiar velocity changes only by -rate v_z t.
    let n = 10;
    let l = Vector::new(10.0, 10.0, 10.0);
    let rate = 0.5;
    let mut rng = dem_core::rng::Rng::new(9);
    let x: Vec<Vector> = (0..n)
        .map(|_| {
            Vector::new(
                rng.uniform() * l.x,
                rng.uniform() * l.y,
                rng.uniform() * l.z,
            )
        })
        .collect();
    let v: Vec<Vector> = x
        .iter()
        .map(|x| {
            Vector::new(
                rate * (x.z - 0.5 * l.z) + rng.normal(),
                rng.normal(),
                rng.normal(),
            )
        })
        .collect();
    let cfg = SimConfig {
        n,
        shear_rate: rate,
        mu: 0.0,
        sample_interval: 200,
        diameter: 0.05,
        dt_over_tc: 0.15, // long steps (no contact ever forms), inside the refusal
        ..SimConfig::default()
    };
    let d = vec![0.05; n];
    let mut sim = Simulation::from_state(cfg, l, &x, &v, &vec![Vector::ZERO; n], &d).unwrap();
    let vol = l.x * l.y * l.z;
    let (k0, _, _) = sim.kinetic_sums();
    let p0 = |a: usize, b: usize| k0[a][b] / vol;
    let steps = 40_000;
    sim.run(steps).unwrap();
    let mut crossings = 0;
    for s in sim.samples() {
        assert_eq!(
            s.n_contacts, 0,
            "a collision spoils the free-streaming check"
        );
        let gt = rate * s.time;
        let pxz = p0(0, 2) - gt * p0(2, 2);
        let pxx = p0(0, 0) - 2.0 * gt * p0(0, 2) + gt * gt * p0(2, 2);
        let k = &s.kinetic_stress;
        let scale = p0(2, 2);
        assert!(
            (k[0][2] - pxz).abs() < 1e-9 * scale * (1.0 + gt * gt),
            "t={}: P_xz {} vs {}",
            s.time,
            k[0][2],
            pxz
        );
        assert!(
            (k[0][0] - pxx).abs() < 1e-9 * scale * (1.0 + gt * gt),
            "t={}: P_xx {} vs {}",
            s.time,
            k[0][0],
            pxx
        );
        assert!((k[2][2] - p0(2, 2)).abs() < 1e-12 * scale);
        crossings += 1;
    }
    // Many boundary crossings happened: mean |v_z| t / L_z (mean |v_z| = sqrt(2/pi)).
    let t_end = sim.time();
    assert!(
        t_end * 0.8 / l.z > 5.0,
        "too few boundary crossings to test anything (t = {t_end})"
    );
    assert!(crossings > 100);
}

#[test]
fn damping_given_as_gamma_n_shears_too() {
    let c = SimConfig {
        n: 300,
        phi: 0.5,
        damping: Damping::GammaN(0.3),
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    sim.run(1000).unwrap();
    assert!(sim.samples().iter().all(|s| s.p.is_finite() && s.p >= 0.0));
}
