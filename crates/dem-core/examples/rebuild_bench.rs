//! Time one neighbour-list rebuild of the standard scene (N = 2000, phi 0.60,
//! mu 0.5, rate 1e-3) after 2000 steps of shear, on one thread: the best of
//! ten rounds of 200 rebuilds.
//!
//!     cargo run --release -p dem-core --example rebuild_bench
use dem_core::{SimConfig, Simulation};
use std::time::Instant;

fn main() {
    let cfg = SimConfig {
        n: 2000,
        phi: 0.60,
        mu: 0.5,
        shear_rate: 1e-3,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(cfg).expect("standard scene");
    sim.run(2000).expect("shear");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    let mut p = sim.particles().clone();
    let bx = sim.shear_box().clone();
    let mut nl = sim.neighbor_list().clone();
    pool.install(|| {
        let mut best = f64::MAX;
        for _ in 0..10 {
            let t = Instant::now();
            for _ in 0..200 {
                nl.rebuild(&mut p, &bx, 0.0, true);
            }
            best = best.min(t.elapsed().as_secs_f64() / 200.0);
        }
        println!("rebuild_us={:.1} pairs={}", best * 1e6, nl.len());
    });
}
