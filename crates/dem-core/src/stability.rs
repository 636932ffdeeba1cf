//! The stability limit of the engine's time step, and the refusal of a
//! configuration beyond it (see [`stable_dt_over_tc`]).

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::config::{ContactModel, SimConfig};
use crate::contact::Material;
use crate::error::{DemError, Result};
use crate::math::Real;

/// Fraction of the binary-contact limit [`stable_dt_over_tc`] a Hookean run's
/// time step may use. The stiffest modes of a contact network outrun the
/// binary one, and the measured map (docs/stability.md, "Time step: the
/// measured edge"; `bench/dt_stability.py`, `bench/results/dt_stability.json`)
/// puts the edge of a dense frictional packing (mu = 0.5, phi 0.60-0.68,
/// gamma_hat = 1e-3; N = 500, and the same at 2000) at 0.42 (e = 0.1) to
/// 0.55 (e = 0.9) of the binary limit: past it the packing heats itself and
/// p falls by 25-50 % long before anything blows up. A near-elastic oblique
/// collision (e = 0.99, mu = 0.5) starts to create energy at 0.43. 0.3 keeps
/// a margin of at least 1.40 below every measured edge (1.40 at e = 0.1,
/// 1.44 at e = 0.99). The former 0.5, a guess, let e <= 0.3 run past it.
pub const STABILITY_SAFETY_HOOKE: Real = 0.3;

/// The same for a Hertzian run, whose limit is taken at the stiffest state a
/// run can reach (delta = max_overlap, default 0.3 d): real contacts are
/// softer, and the smallest measured edge is 0.80 of the limit (an oblique
/// e = 0.99 collision reaching 0.1 d; dense packings: 0.84 at mu = 0.5,
/// phi = 0.68, 0.86 there at 30 x the shear rate). 0.5 keeps a margin of at
/// least 1.59; the map backs the value it had.
pub const STABILITY_SAFETY_HERTZ: Real = 0.5;

/// [`STABILITY_SAFETY_HOOKE`] or [`STABILITY_SAFETY_HERTZ`].
pub fn stability_safety(model: ContactModel) -> Real {
    match model {
        ContactModel::Hooke => STABILITY_SAFETY_HOOKE,
        ContactModel::Hertz => STABILITY_SAFETY_HERTZ,
    }
}

/// The largest dt / t_c at which the engine's step stays stable on the
/// stiffest binary contact of a run.
///
/// The step is velocity Verlet with the dashpot on the half-step velocity:
/// v' = v + a dt/2, x' = x + v' dt, a' = -w^2 x' - g v', v'' = v' + a' dt/2.
/// On a linear spring-dashpot (relative coordinate, w^2 = k / m_eff, g the
/// damping rate) the map of (x, v' dt) has trace 2 - W^2 - G and determinant
/// 1 - G with W = w dt, G = g dt; the Jury conditions reduce to
/// W^2 + 2 G < 4, so dt < (sqrt(g^2 + 4 w^2) - g) / w^2 (undamped: w dt < 2).
/// The modes checked, for the smallest pair of the diameter distribution:
/// normal (w^2 = k_n / m_eff, g = gamma_n) and, with friction, tangential
/// with rotation (solid spheres: 1/m_t = 3.5 / m_eff, so w^2 = 3.5 k_t / m_eff,
/// g = 3.5 gamma_t). Hertz scales stiffness and damping by sqrt(delta / d);
/// the stiffest state a run can reach is delta = max_overlap d (a larger one
/// stops it), where the tangent normal stiffness is 1.5 k_n sqrt(max_overlap).
pub fn stable_dt_over_tc(c: &SimConfig, gamma_n: Real, t_c: Real) -> Real {
    let dmin = c.diameter * (1.0 - c.polydispersity);
    let meff = 0.5 * c.density * std::f64::consts::PI / 6.0 * dmin.powi(3);
    let (stiff_n, stiff_t, damp) = match c.contact {
        ContactModel::Hooke => (1.0, 1.0, 1.0),
        ContactModel::Hertz => {
            let f = c.max_overlap.sqrt();
            (1.5 * f, f, f)
        }
    };
    let limit = |w2: Real, g: Real| ((g * g + 4.0 * w2).sqrt() - g) / w2;
    let mut dt = limit(stiff_n * c.kn / meff, damp * gamma_n);
    let kt = c.kt_over_kn * c.kn;
    if c.frictional() && kt > 0.0 {
        dt = dt.min(limit(3.5 * stiff_t * kt / meff, 3.5 * damp * c.gamma_t));
    }
    dt / t_c
}

/// The derived contact constants of a configuration that a new run may use:
/// [`Material::from_config`] plus the stability check.
pub fn material(c: &SimConfig) -> Result<Material> {
    let m = Material::from_config(c)?;
    if !(m.t_c.is_finite() && m.dt.is_finite() && m.dt > 0.0 && m.gamma_n.is_finite()) {
        let name = match c.contact {
            ContactModel::Hertz => "hertz_ref_overlap",
            ContactModel::Hooke => "kn",
        };
        let value = match c.contact {
            ContactModel::Hertz => c.hertz_ref_overlap,
            ContactModel::Hooke => c.kn,
        };
        return Err(DemError::param(
            name,
            value,
            format!(
                "no finite collision time for these parameters (t_c = {}, dt = {})",
                m.t_c, m.dt
            ),
        ));
    }
    check(c, &m)?;
    Ok(m)
}

/// How many [`with_dt_refusal_lifted`] calls are running.
static DT_REFUSAL_LIFTS: AtomicUsize = AtomicUsize::new(0);

/// Run `f` with the two time-step refusals (this module's [`check`] and
/// [`crate::config::MAX_DT_OVER_TC`] in `SimConfig::validate`) lifted; every
/// other check stays. It exists to measure where the step really fails
/// (`bench/dt_stability.py`) and to test what a run does past that edge
/// (`tests/test_dt_edge.py`); a run made inside it is outside the engine's
/// promise. The lift is process-wide while `f` runs (a simulation validates
/// its configuration again on the thread pool that prepares it), so it is for
/// single-threaded bench and test code: a simulation built concurrently on
/// another thread would skip the refusals too. The refusals come back when
/// `f` returns or unwinds.
pub fn with_dt_refusal_lifted<T>(f: impl FnOnce() -> T) -> T {
    struct Restore;
    impl Drop for Restore {
        fn drop(&mut self) {
            DT_REFUSAL_LIFTS.fetch_sub(1, Ordering::SeqCst);
        }
    }
    DT_REFUSAL_LIFTS.fetch_add(1, Ordering::SeqCst);
    let _restore = Restore;
    f()
}

/// Whether a [`with_dt_refusal_lifted`] call is running.
pub fn dt_refusal_lifted() -> bool {
    DT_REFUSAL_LIFTS.load(Ordering::SeqCst) > 0
}

/// Refuse a time step beyond [`stability_safety`] of the stability limit.
pub fn check(c: &SimConfig, m: &Material) -> Result<()> {
    if dt_refusal_lifted() {
        return Ok(());
    }
    let limit = stable_dt_over_tc(c, m.gamma_n, m.t_c);
    let safety = stability_safety(c.contact);
    if c.dt_over_tc > safety * limit {
        return Err(DemError::param(
            "dt_over_tc",
            c.dt_over_tc,
            format!(
                "time step beyond the stability limit: dt/t_c must be <= {:.4} here, \
                 {safety} x the limit {limit:.4} of velocity Verlet for the stiffest \
                 binary contact ((omega_0 dt)^2 + 2 gamma dt < 4), the fraction a dense \
                 sheared packing was measured to bear with a margin (docs/stability.md)",
                safety * limit
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Damping, MAX_DT_OVER_TC};

    /// The closed form of the limit for equal Hookean spheres: with
    /// l = -ln e, dt/t_c < 2 (sqrt(pi^2 + 2 l^2) - l) / (pi^2 + l^2).
    #[test]
    fn hooke_limit_matches_the_closed_form() {
        for e in [1.0, 0.7, 0.3, 0.1, 0.001] {
            let c = SimConfig {
                damping: Damping::Restitution(e),
                mu: 0.0,
                dt_over_tc: 0.001,
                ..SimConfig::default()
            };
            let m = Material::from_config(&c).unwrap();
            let got = stable_dt_over_tc(&c, m.gamma_n, m.t_c);
            let l: Real = -(e as Real).ln();
            let pi2 = std::f64::consts::PI.powi(2);
            let want = 2.0 * ((pi2 + 2.0 * l * l).sqrt() - l) / (pi2 + l * l);
            assert!((got - want).abs() < 1e-12, "e = {e}: {got} vs {want}");
        }
    }

    /// The derived limit is where the engine's scheme, run on a persistent
    /// damped spring, turns from decaying to growing.
    #[test]
    fn the_scheme_turns_unstable_at_the_limit() {
        let c = SimConfig {
            damping: Damping::Restitution(0.05),
            mu: 0.0,
            dt_over_tc: 0.001,
            ..SimConfig::default()
        };
        let m = Material::from_config(&c).unwrap();
        let f = stable_dt_over_tc(&c, m.gamma_n, m.t_c);
        let meff = 0.5 * std::f64::consts::PI / 6.0;
        let grow = |frac: Real| {
            let dt = frac * f * m.t_c;
            let (mut x, mut v): (Real, Real) = (1e-3, 0.0);
            let mut a = -m.kn / meff * x;
            for _ in 0..5000 {
                v += 0.5 * dt * a;
                x += dt * v;
                a = -m.kn / meff * x - m.gamma_n * v;
                v += 0.5 * dt * a;
            }
            x.abs() / 1e-3
        };
        assert!(grow(0.99) < 1.0);
        assert!(grow(1.01) > 1e3);
    }

    /// The tests that lift the refusal, or count on it, one at a time (the
    /// lift is process-wide and unit tests run on parallel threads).
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn refused(c: &SimConfig) -> bool {
        matches!(
            material(c),
            Err(DemError::InvalidParameter {
                name: "dt_over_tc",
                ..
            })
        )
    }

    /// The smallest edge dt / t_c measured for each (contact, e) over the
    /// map's scenes (binary collisions; sheared phi 0.55-0.68, mu 0 and 0.5),
    /// from bench/results/dt_stability.json (docs/stability.md).
    const MEASURED_EDGES: [(ContactModel, Real, Real); 12] = [
        (ContactModel::Hooke, 0.1, 0.1232),
        (ContactModel::Hooke, 0.3, 0.1940),
        (ContactModel::Hooke, 0.5, 0.2510),
        (ContactModel::Hooke, 0.7, 0.2951),
        (ContactModel::Hooke, 0.9, 0.3283),
        (ContactModel::Hooke, 0.99, 0.2732),
        (ContactModel::Hertz, 0.1, 0.0466),
        (ContactModel::Hertz, 0.3, 0.0755),
        (ContactModel::Hertz, 0.5, 0.1101),
        (ContactModel::Hertz, 0.7, 0.1432),
        (ContactModel::Hertz, 0.9, 0.1702),
        (ContactModel::Hertz, 0.99, 0.1675),
    ];

    /// The refusal keeps every run at least 1.4 x below the measured edge: the
    /// largest accepted dt (the refusal's threshold, checked on both sides)
    /// against the map. Raising a safety fraction or the cap past the map
    /// fails here.
    #[test]
    fn the_refusal_stays_a_margin_below_the_measured_edges() {
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        for (contact, e, edge) in MEASURED_EDGES {
            for mu in [0.0, 0.5] {
                let at = |f: Real| SimConfig {
                    contact,
                    damping: Damping::Restitution(e),
                    mu,
                    dt_over_tc: f,
                    ..SimConfig::default()
                };
                let m = Material::from_config(&at(1e-3)).unwrap();
                let limit = stable_dt_over_tc(&at(1e-3), m.gamma_n, m.t_c);
                let allowed = MAX_DT_OVER_TC.min(stability_safety(contact) * limit);
                assert!(!refused(&at(allowed * (1.0 - 1e-9))));
                assert!(refused(&at(allowed * (1.0 + 1e-9))));
                assert!(
                    1.4 * allowed <= edge,
                    "{contact:?}, e = {e}, mu = {mu}: dt/t_c up to {allowed:.4} is accepted, \
                     the measured edge is {edge}"
                );
            }
        }
    }

    /// The lift lets a time step past both refusals through while the closure
    /// runs, nested or not, and restores them after it, also when it panics.
    #[test]
    fn lifting_the_refusal_is_scoped_to_the_closure() {
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let far = SimConfig {
            dt_over_tc: 0.5, // past MAX_DT_OVER_TC and the stability check
            ..SimConfig::default()
        };
        let near = SimConfig {
            damping: Damping::Restitution(0.1),
            dt_over_tc: 0.15, // within the cap, past the stability check (L = 0.293)
            ..SimConfig::default()
        };
        assert!(refused(&far) && refused(&near) && !dt_refusal_lifted());
        let inside = with_dt_refusal_lifted(|| {
            let nested = with_dt_refusal_lifted(|| material(&far).is_ok());
            (nested, material(&far), material(&near), dt_refusal_lifted())
        });
        assert!(inside.0 && inside.3);
        let m = inside.1.expect("lifted");
        assert!((m.dt - 0.5 * m.t_c).abs() < 1e-12);
        assert!(inside.2.is_ok());
        assert!(refused(&far) && refused(&near) && !dt_refusal_lifted());
        // Other checks stay.
        let bad = SimConfig {
            dt_over_tc: 0.5,
            phi: 0.9,
            ..SimConfig::default()
        };
        assert!(with_dt_refusal_lifted(|| matches!(
            material(&bad),
            Err(DemError::InvalidParameter { name: "phi", .. })
        )));
        let bad_dt = SimConfig {
            dt_over_tc: Real::NAN,
            ..SimConfig::default()
        };
        assert!(with_dt_refusal_lifted(|| refused(&bad_dt)));
        let unwound = std::panic::catch_unwind(|| with_dt_refusal_lifted(|| panic!("inside")));
        assert!(unwound.is_err());
        assert!(refused(&far) && !dt_refusal_lifted());
    }
}
