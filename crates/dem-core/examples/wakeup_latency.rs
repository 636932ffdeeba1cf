//! How long a rayon parallel region takes to start on this machine, back to
//! back and after the pool has been idle: the latency the step's parallel
//! phases would pay with fork-join (see `parallel.rs`).
//!
//! cargo run --release -p dem-core --example wakeup_latency

use std::time::Instant;

fn spin_us(us: f64) {
    let t = Instant::now();
    while t.elapsed().as_secs_f64() * 1e6 < us {}
}

fn main() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    pool.install(|| {
        for gap in [0.0, 5.0, 20.0, 100.0] {
            let reps = 3000;
            let mut total = 0.0;
            for _ in 0..reps {
                spin_us(gap);
                let t = Instant::now();
                rayon::broadcast(|ctx| {
                    std::hint::black_box(ctx.index());
                });
                total += t.elapsed().as_secs_f64();
            }
            println!(
                "idle gap {gap:>5} us before the region: empty 2-thread broadcast {:.2} us",
                total / reps as f64 * 1e6
            );
        }
    });
}
