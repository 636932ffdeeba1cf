//! Bitwise determinism: the same trajectory whatever the thread count, the
//! contact-kernel build or the way the steps are cut into `run` calls, the
//! same trajectory for the same seed, and one trajectory pinned to its bits.

use dem_core::{ContactModel, Kernel, SimConfig, Simulation};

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
        for k in [Kernel::Avx2, Kernel::Avx512] {
            if k.available() {
                assert_eq!(
                    portable,
                    run(k),
                    "{k:?} kernel differs (mu {mu}, poly {poly})"
                );
            } else {
                let mut sim = Simulation::new(cfg.clone()).unwrap();
                assert!(
                    sim.set_kernel(k).is_err(),
                    "{k:?} accepted on a CPU without it"
                );
            }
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

/// The bits of one short sheared run, pinned. The other tests here compare two
/// runs of the same build; this one compares the build with its past, so a
/// change meant to leave trajectories alone (a refactor, a speed-up) must
/// leave this constant alone. It may change only with a deliberate change of
/// the trajectory bits (the contact law, the integrator, the preparation, the
/// order of a sum): then run
///   cargo test --release -p dem-core --test determinism golden
/// copy the hash from the failure message into `GOLDEN` (the same scene is
///   cargo run --release -p dem-core --example shear_bench -- --n 500 --phi 0.6 --mu 0.5 --rate 1e-2 --steps 300 --seed 7
/// whose `state_hash=` line must agree), and say in the commit why the bits
/// changed. Pinned on x86-64 Linux: the preparation (cbrt, and ln and cos in
/// the random velocities) and the material constants (ln, exp) go through
/// the platform's libm, whose last bits may differ elsewhere, so the test
/// runs there only.
#[test]
#[cfg_attr(
    not(all(target_arch = "x86_64", target_os = "linux")),
    ignore = "golden hash pinned on x86-64 Linux"
)]
fn golden_state_hash_of_a_short_sheared_run() {
    const GOLDEN: u64 = 0x40218cb9ebf36a78;
    let cfg = SimConfig {
        n: 500,
        phi: 0.60,
        mu: 0.5,
        shear_rate: 1e-2,
        seed: 7,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(cfg).unwrap();
    sim.run(300).unwrap();
    let h = sim.state_hash();
    assert_eq!(
        h, GOLDEN,
        "state_hash {h:016x}, pinned {GOLDEN:016x}: the trajectory bits changed (see the doc comment)"
    );
}
