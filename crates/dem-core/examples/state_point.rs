//! Measure one state point of homogeneous shear and print a JSON summary with
//! block standard errors, in the same form as bench/lammps/results/*.json.
//!
//! cargo run --release -p dem-core --example state_point -- --phi 0.6 --mu 0.5 --rate 1e-3 --strain 15 --discard 3
//!
//! The summary carries the run's derived contact constants (`material`); with
//! `--constants-only 1` only they are printed, without preparing a packing
//! (bench/compare_lammps.py hands them to the LAMMPS deck).

use dem_core::contact::{hertz_collision, HERTZ_TC_FACTOR};
use dem_core::{ContactModel, Damping, Material, SimConfig, Simulation};
use std::time::Instant;

fn main() {
    let mut c = SimConfig::default();
    let (mut strain, mut discard, mut blocks) = (10.0_f64, 3.0_f64, 10usize);
    let mut constants_only = false;
    let args: Vec<String> = std::env::args().skip(1).collect();
    for pair in args.chunks(2) {
        let v = pair.get(1).map(String::as_str).unwrap_or("");
        let num = |v: &str| -> f64 {
            v.parse().unwrap_or_else(|_| {
                eprintln!("bad value for {}: {v:?}", pair[0]);
                std::process::exit(2)
            })
        };
        match pair[0].as_str() {
            "--n" => c.n = num(v) as usize,
            "--phi" => c.phi = num(v),
            "--mu" => c.mu = num(v),
            "--rate" => c.shear_rate = num(v),
            "--e" => c.damping = Damping::Restitution(num(v)),
            "--seed" => c.seed = num(v) as u64,
            "--threads" => c.threads = num(v) as usize,
            "--dt-over-tc" => c.dt_over_tc = num(v),
            "--sample" => c.sample_interval = num(v) as u64,
            "--strain" => strain = num(v),
            "--discard" => discard = num(v),
            "--blocks" => blocks = num(v) as usize,
            "--constants-only" => constants_only = num(v) != 0.0,
            "--contact" => {
                c.contact = ContactModel::from_name(v).unwrap_or_else(|e| die(&e.to_string()))
            }
            o => die(&format!("unknown option {o}")),
        }
    }
    let mat = Material::from_config(&c).unwrap_or_else(|e| die(&e.to_string()));
    if constants_only {
        println!("{{\n  \"material\": {}\n}}", material_json(&c, &mat));
        return;
    }
    let mut sim = Simulation::new(c.clone()).unwrap_or_else(|e| die(&e.to_string()));
    let t0 = Instant::now();
    let warm = sim
        .steps_for_strain(discard)
        .unwrap_or_else(|e| die(&e.to_string()));
    let total = sim
        .steps_for_strain(strain)
        .unwrap_or_else(|e| die(&e.to_string()));
    sim.run(warm).unwrap_or_else(|e| die(&e.to_string()));
    sim.take_samples();
    sim.run(total.saturating_sub(warm))
        .unwrap_or_else(|e| die(&e.to_string()));
    let wall = t0.elapsed().as_secs_f64();
    let s = sim.samples();
    let stat = |f: &dyn Fn(&dem_core::Sample) -> f64| {
        let x: Vec<f64> = s.iter().map(f).collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let b = x.len() / blocks;
        let bm: Vec<f64> = (0..blocks)
            .map(|k| x[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
            .collect();
        let bmean = bm.iter().sum::<f64>() / blocks as f64;
        let se = (bm.iter().map(|v| (v - bmean).powi(2)).sum::<f64>()
            / (blocks * (blocks - 1)) as f64)
            .sqrt();
        format!("{{\"mean\": {mean:e}, \"se\": {se:e}, \"std\": {std:e}}}")
    };
    println!("{{");
    println!(
        "  \"engine\": \"jamrheo dem-core {}\",\n  \"state_point\": {{\"n\": {}, \"phi\": {}, \"mu\": {}, \"rate\": {}, \"contact\": \"{}\", \"dt_over_tc\": {}, \"seed\": {}}},",
        dem_core::VERSION,
        c.n,
        c.phi,
        c.mu,
        c.shear_rate,
        c.contact.name(),
        c.dt_over_tc,
        c.seed
    );
    println!(
        "  \"run\": {{\"total_strain\": {strain}, \"discarded_strain\": {discard}, \"samples\": {}, \"blocks\": {blocks}, \"steps\": {}, \"wall_s\": {wall:.3}, \"particle_steps_per_s\": {:.0}}},",
        s.len(),
        sim.step_count(),
        c.n as f64 * sim.step_count() as f64 / wall
    );
    println!("  \"material\": {},", material_json(&c, sim.material()));
    println!(
        "  \"stats\": {{\"p\": {}, \"tau\": {}, \"z\": {}, \"mean_overlap\": {}}}",
        stat(&|x| x.p),
        stat(&|x| x.tau),
        stat(&|x| x.z),
        stat(&|x| x.mean_overlap)
    );
    println!("}}");
}

/// The derived contact constants as JSON; for Hertz also the reference
/// collision (impact speed, and the restitution and duration of the damped
/// collision integrated by `hertz_collision`).
fn material_json(c: &SimConfig, m: &Material) -> String {
    let mut s = format!(
        "{{\"contact\": \"{}\", \"kn\": {:e}, \"kt\": {:e}, \"gamma_n\": {:e}, \"gamma_t\": {:e}, \"mu\": {:e}, \"t_c\": {:e}, \"dt\": {:e}, \"restitution\": {:e}, \"clamp_normal\": {}",
        m.model.name(),
        m.kn,
        m.kt,
        m.gamma_n,
        m.gamma_t,
        m.mu,
        m.t_c,
        m.dt,
        m.restitution,
        m.clamp_normal
    );
    if m.model == ContactModel::Hertz {
        let d = c.diameter;
        let meff = 0.5 * c.density * std::f64::consts::PI / 6.0 * d.powi(3);
        let dref = c.hertz_ref_overlap * d;
        // t_c = HERTZ_TC_FACTOR delta_ref / v_0 (contact.rs) gives back the reference speed.
        let v0 = HERTZ_TC_FACTOR * dref / m.t_c;
        let (e, dur) = hertz_collision(m.gamma_n, m.kn / d.sqrt(), meff, v0, m.t_c);
        s += &format!(
            ", \"reference_collision\": {{\"delta_ref\": {dref:e}, \"v0\": {v0:e}, \"meff\": {meff:e}, \"restitution\": {e:e}, \"duration\": {dur:e}}}"
        );
    }
    s + "}"
}

fn die(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2)
}
