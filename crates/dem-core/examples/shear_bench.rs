//! Shear benchmark of the standard scene: prepares, then times the shear stage
//! only. Last line: `particle_steps_per_s=<number>`.
//!
//! cargo run --release -p dem-core --example shear_bench -- --n 2000 --phi 0.60 --mu 0.5 --rate 1e-3 --steps 20000 --threads 1
//! (`--kernel portable|avx2|avx512` forces a build of the contact kernel; same results.)

use dem_core::{ContactModel, Kernel, SimConfig, Simulation};
use std::time::Instant;

fn main() {
    let mut c = SimConfig::default();
    let mut steps: u64 = 20_000;
    let mut kernel = Kernel::best();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut k = 0;
    while k < args.len() {
        let val = args.get(k + 1).cloned().unwrap_or_default();
        let num = |v: &str| -> f64 {
            v.parse().unwrap_or_else(|_| {
                eprintln!("bad value for {}: {v:?}", args[k]);
                std::process::exit(2)
            })
        };
        match args[k].as_str() {
            "--n" => c.n = num(&val) as usize,
            "--phi" => c.phi = num(&val),
            "--mu" => c.mu = num(&val),
            "--rate" => c.shear_rate = num(&val),
            "--steps" => steps = num(&val) as u64,
            "--threads" => c.threads = num(&val) as usize,
            "--seed" => c.seed = num(&val) as u64,
            "--e" => c.damping = dem_core::Damping::Restitution(num(&val)),
            "--skin" => c.skin = num(&val),
            "--poly" => c.polydispersity = num(&val),
            "--gamma-t" => c.gamma_t = num(&val),
            "--sample" => c.sample_interval = num(&val) as u64,
            "--kernel" => {
                kernel = match val.as_str() {
                    "portable" => Kernel::Portable,
                    "avx2" => Kernel::Avx2,
                    "avx512" => Kernel::Avx512,
                    _ => {
                        eprintln!("--kernel: expected portable, avx2 or avx512");
                        std::process::exit(2)
                    }
                }
            }
            "--contact" => {
                c.contact = ContactModel::from_name(&val).unwrap_or_else(|e| {
                    eprintln!("{e}");
                    std::process::exit(2)
                })
            }
            other => {
                eprintln!("unknown option {other}");
                std::process::exit(2)
            }
        }
        k += 2;
    }
    let t0 = Instant::now();
    let mut sim = Simulation::new(c.clone()).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let prep = t0.elapsed().as_secs_f64();
    if let Err(e) = sim.set_kernel(kernel) {
        eprintln!("error: {e}");
        std::process::exit(2)
    }
    let rss0 = rss_kib();
    let t1 = Instant::now();
    if let Err(e) = sim.run(steps) {
        eprintln!("error: {e}");
        std::process::exit(1)
    }
    let wall = t1.elapsed().as_secs_f64();
    let st = sim.stage_times();
    let s = sim.samples();
    let tail = &s[s.len() / 2..];
    let mean = |f: &dyn Fn(&dem_core::Sample) -> f64| {
        tail.iter().map(f).sum::<f64>() / tail.len().max(1) as f64
    };
    println!(
        "n={} phi={} mu={} rate={} contact={} threads={} kernel={:?} dt={:.5} t_c={:.5}",
        c.n,
        c.phi,
        c.mu,
        c.shear_rate,
        c.contact.name(),
        c.threads,
        sim.kernel(),
        sim.dt(),
        sim.collision_time()
    );
    println!(
        "prep_s={prep:.2} shear_s={wall:.3} steps={steps} rebuilds={} pairs={} blocks={} cross_pairs={}",
        sim.neighbor_list().rebuilds,
        sim.neighbor_list().len(),
        sim.neighbor_list().blocks.len() - 1,
        sim.neighbor_list().cross.len()
    );
    // Pairs per force block (the work each block is, for load balance).
    let nl = sim.neighbor_list();
    let per_block: Vec<String> = nl
        .blocks
        .windows(2)
        .map(|b| (nl.row_start[b[1]] - nl.row_start[b[0]]).to_string())
        .collect();
    println!("block_pairs={}", per_block.join(","));
    println!(
        "stage_s: forces={:.3} neighbors={:.3} integrate={:.3} observe={:.3}",
        st.forces.as_secs_f64(),
        st.neighbors.as_secs_f64(),
        st.integrate.as_secs_f64(),
        st.observe.as_secs_f64()
    );
    println!(
        "second-half means: p={:.4e} tau={:.4e} Z={:.3} overlap={:.4e}",
        mean(&|x| x.p),
        mean(&|x| x.tau),
        mean(&|x| x.z),
        mean(&|x| x.mean_overlap)
    );
    if let (Some(a), Some(b)) = (rss0, rss_kib()) {
        println!(
            "rss_kib={} bytes_per_particle={:.0}",
            b.max(a),
            b.max(a) as f64 * 1024.0 / c.n as f64
        );
    }
    // The bits of the final state: a change that claims to leave the
    // trajectory alone must leave this line alone.
    println!("state_hash={:016x}", sim.state_hash());
    println!(
        "particle_steps_per_s={:.0}",
        c.n as f64 * steps as f64 / wall
    );
}

/// Resident set size from /proc (Linux); None elsewhere.
fn rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}
