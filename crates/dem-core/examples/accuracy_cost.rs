//! Cost against error as the time step grows: for each dt/t_c, the error of
//! the binary-collision restitution (closed form), the energy error of an
//! elastic gas (exact conservation), the bias of p and tau at a sheared state
//! point (against the finest step), and the cost of a unit of strain of the
//! standard scene. Prints a table and writes CSV to stdout after `--csv`.
//!
//! cargo run --release -p dem-core --example accuracy_cost [-- --csv]

use dem_core::{Damping, SimConfig, Simulation, Vector};
use std::time::Instant;

/// Relative error of the Hooke head-on restitution (e = 0.7), averaged over 8
/// impact phases (where in a step the contact begins), so the curve shows the
/// trend rather than one phase.
fn restitution_error(frac: f64) -> f64 {
    let mut sum = 0.0;
    for k in 0..8 {
        let cfg = SimConfig {
            n: 2,
            shear_rate: 0.0,
            mu: 0.0,
            dt_over_tc: frac,
            sample_interval: 1 << 40,
            ..SimConfig::default()
        };
        let gap = 0.01 + 0.1 * frac * 1.6177 * (k as f64 / 8.0);
        let x = [Vector::new(4.0, 5.0, 5.0), Vector::new(5.0 + gap, 5.0, 5.0)];
        let v = [Vector::new(0.05, 0.0, 0.0), Vector::new(-0.05, 0.0, 0.0)];
        let mut sim = Simulation::from_state(
            cfg,
            Vector::splat(10.0),
            &x,
            &v,
            &[Vector::ZERO; 2],
            &[1.0, 1.0],
        )
        .unwrap();
        let mut started = false;
        loop {
            sim.run(1).unwrap();
            let touching = !sim.contacts().is_empty();
            if touching {
                started = true;
            } else if started {
                break;
            }
        }
        let p = sim.particles();
        sum += ((p.v[1].x - p.v[0].x) / 0.1 - 0.7).abs() / 0.7;
    }
    sum / 8.0
}

fn energy_error(frac: f64) -> f64 {
    let base = SimConfig {
        n: 300,
        phi: 0.35,
        mu: 0.0,
        shear_rate: 0.0,
        dt_over_tc: frac,
        seed: 11,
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
    let steps = (200.0 / frac).round() as u64; // 200 collision times
    let chunk = (steps / 200).max(1);
    let mut worst: f64 = 0.0;
    let mut done = 0;
    while done < steps {
        sim.run(chunk).unwrap();
        done += chunk;
        worst = worst.max((sim.total_energy() - e0).abs() / e0);
    }
    worst
}

/// (p, se_p, tau, se_tau) at phi, mu = 0.5, rate = 1e-2, N = 500.
fn stresses(frac: f64, phi: f64) -> (f64, f64, f64, f64) {
    let c = SimConfig {
        n: 500,
        phi,
        mu: 0.5,
        shear_rate: 1e-2,
        dt_over_tc: frac,
        sample_interval: ((0.5 / frac) as u64).max(1),
        seed: 7,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    let warm = sim.steps_for_strain(2.0).unwrap();
    sim.run(warm).unwrap();
    sim.take_samples();
    sim.run(sim.steps_for_strain(10.0).unwrap()).unwrap();
    let s = sim.samples();
    let blocks = 10;
    let b = s.len() / blocks;
    let stat = |f: &dyn Fn(&dem_core::Sample) -> f64| {
        let bm: Vec<f64> = (0..blocks)
            .map(|k| s[k * b..(k + 1) * b].iter().map(f).sum::<f64>() / b as f64)
            .collect();
        let m = bm.iter().sum::<f64>() / blocks as f64;
        let se = (bm.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (blocks * (blocks - 1)) as f64)
            .sqrt();
        (m, se)
    };
    let (p, sp) = stat(&|x| x.p);
    let (t, st) = stat(&|x| x.tau);
    (p, sp, t, st)
}

/// CPU seconds per unit strain of the standard scene (N = 2000, phi = 0.6, rate 1e-3).
fn cost_per_strain(frac: f64) -> f64 {
    let c = SimConfig {
        dt_over_tc: frac,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(c).unwrap();
    sim.run(500).unwrap();
    let steps = 3000;
    let t0 = Instant::now();
    sim.run(steps).unwrap();
    let per_step = t0.elapsed().as_secs_f64() / steps as f64;
    per_step * sim.steps_for_strain(1.0).unwrap() as f64
}

fn main() {
    let csv = std::env::args().any(|a| a == "--csv");
    let fracs = [
        1.0 / 8.0,
        1.0 / 12.0,
        1.0 / 25.0,
        1.0 / 50.0,
        1.0 / 100.0,
        1.0 / 200.0,
    ];
    let rows: Vec<_> = fracs
        .iter()
        .map(|&f| {
            (
                f,
                restitution_error(f),
                energy_error(f),
                stresses(f, 0.50),
                stresses(f, 0.62),
                cost_per_strain(f),
            )
        })
        .collect();
    let last = rows.last().unwrap();
    let (r50, r62) = (last.3, last.4);
    let bias = |s: (f64, f64, f64, f64), r: (f64, f64, f64, f64)| {
        let z = (s.0 - r.0) / (s.1 * s.1 + r.1 * r.1).sqrt();
        format!("{:>+7.2}% ({:>+4.1})", 100.0 * (s.0 / r.0 - 1.0), z)
    };
    println!("p bias is against dt = t_c/200 at the same seed (in brackets: in combined standard errors)");
    println!(
        "{:>8} {:>10} {:>10} {:>18} {:>18} {:>13}",
        "dt/t_c", "e rel.err", "E rel.err", "p bias phi=0.50", "p bias phi=0.62", "s per strain"
    );
    for (f, de, en, s50, s62, cost) in &rows {
        println!(
            "{:>8} {:>10.2e} {:>10.2e} {:>18} {:>18} {:>13.2}",
            format!("1/{:.0}", 1.0 / f),
            de,
            en,
            bias(*s50, r50),
            bias(*s62, r62),
            cost
        );
    }
    if csv {
        println!("\ndt_over_tc,restitution_rel_err,energy_rel_err,p50,p50_se,tau50,tau50_se,p62,p62_se,tau62,tau62_se,cpu_s_per_strain");
        for (f, de, en, a, b, cost) in &rows {
            println!(
                "{f},{de},{en},{},{},{},{},{},{},{},{},{cost}",
                a.0, a.1, a.2, a.3, b.0, b.1, b.2, b.3
            );
        }
    }
}
