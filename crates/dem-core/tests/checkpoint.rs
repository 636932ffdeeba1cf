//! Checkpoints: a restarted run continues bitwise identically, and a
//! truncated, corrupted, foreign or missing file is refused.

use dem_core::{ContactModel, DemError, SimConfig, Simulation, Vector};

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
        assert!(a.contacts().iter().any(|c| c.history != Vector::ZERO));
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
