//! The configuration schema `dem_core::config::FIELDS` against `SimConfig`:
//! same names in the same order, same defaults, and `SimConfig::set` takes
//! every keyword.

use dem_core::config::{Kind, Value, FIELDS};
use dem_core::{ContactModel, Damping, SimConfig};

/// Every field away from its default (no `..`: a new field must be given).
fn non_default() -> SimConfig {
    SimConfig {
        n: 777,
        phi: 0.55,
        polydispersity: 0.2,
        diameter: 1.5,
        density: 2.5,
        contact: ContactModel::Hertz,
        kn: 3.0,
        kt_over_kn: 0.5,
        damping: Damping::GammaN(0.25),
        gamma_t: 0.125,
        mu: 0.75,
        shear_rate: -2e-4,
        dt_over_tc: 0.03,
        skin: 0.2,
        hertz_ref_overlap: 0.02,
        sample_interval: 7,
        max_overlap: 0.4,
        seed: 99,
        threads: 3,
        clamp_normal_force: true,
    }
}

#[test]
fn table_names_are_the_config_fields() {
    let names: Vec<_> = SimConfig::default()
        .values()
        .iter()
        .map(|(n, _)| *n)
        .collect();
    let table: Vec<_> = FIELDS.iter().map(|f| f.name).collect();
    assert_eq!(names, table);
    let mut unique = table.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), table.len(), "a name listed twice");
}

#[test]
fn table_defaults_are_the_default_config() {
    for (f, (name, v)) in FIELDS.iter().zip(SimConfig::default().values()) {
        assert_eq!(f.default, v, "default of `{name}`");
    }
}

#[test]
fn values_have_their_kind() {
    for (f, (_, v)) in FIELDS.iter().zip(non_default().values()) {
        let ok = matches!(
            (f.kind, v),
            (Kind::Int, Value::Int(_))
                | (Kind::Float, Value::Float(_))
                | (Kind::Bool, Value::Bool(_))
                | (Kind::Str, Value::Str(_))
                | (Kind::OptFloat, Value::Float(_) | Value::None)
        );
        assert!(ok, "`{}` is a {:?} but holds {v:?}", f.name, f.kind);
        assert!(
            !f.doc.is_empty() && !f.doc.contains('\n'),
            "doc of `{}`",
            f.name
        );
    }
}

#[test]
fn set_takes_every_keyword() {
    let want = non_default();
    let mut c = SimConfig::default();
    for (name, v) in want.values() {
        c.set(name, v).unwrap();
    }
    assert_eq!(c, want);
    // And back: restitution given after gamma_n switches the damping.
    for (name, v) in SimConfig::default().values() {
        c.set(name, v).unwrap();
    }
    assert_eq!(c, SimConfig::default());
    assert!(c.set("phi", Value::Int(1)).is_err());
    assert!(c.set("no_such_field", Value::Int(1)).is_err());
}
