//! Contact law of Eqs. 1-2: normal spring-dashpot (Hooke or Hertz), tangential
//! spring on the elastic shear displacement with Coulomb sliding. The law is
//! chosen once per run through the `Shape` type parameter and the `FRICTION`
//! constant, so the hot loop has no per-pair dispatch and a frictionless run
//! carries no tangential history at all.

use crate::config::{ContactModel, Damping, SimConfig};
use crate::error::{DemError, Result};
use crate::lanes::{Lanes, F4, V};
use crate::math::Real;

/// Derived contact constants of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub model: ContactModel,
    pub kn: Real,
    pub kt: Real,
    /// Normal damping per unit effective mass (Eq. 1: F = -f gamma_n m_eff v_n).
    pub gamma_n: Real,
    pub gamma_t: Real,
    pub mu: Real,
    /// Binary collision time of two mean spheres (Hertz: of the reference collision).
    pub t_c: Real,
    pub dt: Real,
    /// Restitution of the mean pair's (reference) collision.
    pub restitution: Real,
    /// Clamp the normal force at zero (no dashpot pull while unloading).
    pub clamp_normal: bool,
    /// Overlap delta / (r_i + r_j) beyond which a run stops.
    pub max_overlap: Real,
}

/// Integral 2 * int_0^1 dx / sqrt(1 - x^(5/2)) = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10):
/// the Hertz elastic collision lasts `HERTZ_TC_FACTOR * delta_max / v_0`.
pub const HERTZ_TC_FACTOR: Real = 2.943_205_016_014_177;

impl Material {
    pub fn from_config(c: &SimConfig) -> Result<Self> {
        c.validate()?;
        let m = c.density * std::f64::consts::PI / 6.0 * c.diameter.powi(3);
        let meff = 0.5 * m;
        let kn = c.kn;
        let kt = c.kt_over_kn * kn;
        let (gamma_n, t_c, e) = match c.contact {
            ContactModel::Hooke => {
                let gamma_n = match c.damping {
                    // Invert e = exp(-g pi / sqrt(4 k/m - g^2)).
                    Damping::Restitution(e) => {
                        let le = e.ln();
                        (4.0 * kn / meff * le * le / (std::f64::consts::PI.powi(2) + le * le))
                            .sqrt()
                    }
                    Damping::GammaN(g) => g,
                };
                let w2 = kn / meff - 0.25 * gamma_n * gamma_n;
                if w2 <= 0.0 {
                    return Err(DemError::param(
                        "gamma_n",
                        gamma_n,
                        "overdamped: no collision time (gamma_n >= 2 sqrt(k_n/m_eff))",
                    ));
                }
                let t_c = std::f64::consts::PI / w2.sqrt();
                (gamma_n, t_c, (-0.5 * gamma_n * t_c).exp())
            }
            ContactModel::Hertz => {
                let d = c.diameter;
                let dref = c.hertz_ref_overlap * d;
                let kh = kn / d.sqrt();
                // Elastic impact speed that reaches delta_ref: m v^2/2 = (2/5) K delta^(5/2).
                let v0 = (0.8 * kh * dref.powf(2.5) / meff).sqrt();
                let t_c = HERTZ_TC_FACTOR * dref / v0;
                let gamma_n = match c.damping {
                    Damping::Restitution(e) => hertz_gamma_for_restitution(e, kh, meff, v0, t_c)?,
                    Damping::GammaN(g) => g,
                };
                let e = hertz_collision(gamma_n, kh, meff, v0, t_c).0;
                (gamma_n, t_c, e)
            }
        };
        Ok(Material {
            model: c.contact,
            kn,
            kt,
            gamma_n,
            gamma_t: c.gamma_t,
            mu: c.mu,
            t_c,
            dt: c.dt_over_tc * t_c,
            restitution: e,
            clamp_normal: c.clamp_normal_force,
            max_overlap: c.max_overlap,
        })
    }
}

/// Integrate the 1D damped Hertz collision m x'' = -sqrt(x) (K x + g m x') with
/// RK4 (fine step, fixed count) and return (restitution, duration).
pub fn hertz_collision(g: Real, kh: Real, meff: Real, v0: Real, t_c_guess: Real) -> (Real, Real) {
    let h = t_c_guess / 20_000.0;
    let acc = |x: Real, v: Real| -> Real {
        if x <= 0.0 {
            0.0
        } else {
            -x.sqrt() * (kh * x / meff + g * v)
        }
    };
    let (mut x, mut v, mut t) = (0.0, v0, 0.0);
    for _ in 0..400_000 {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 && t > 0.0 {
            // Linear interpolation of the exit time and speed.
            let frac = x / (x - xn);
            return (-(v + frac * (vn - v)) / v0, t + frac * h);
        }
        x = xn;
        v = vn;
        t += h;
    }
    (0.0, t)
}

/// gamma_n such that the reference Hertz collision has restitution e (bisection;
/// e falls monotonically with gamma_n).
fn hertz_gamma_for_restitution(e: Real, kh: Real, meff: Real, v0: Real, t_c: Real) -> Result<Real> {
    if e >= 1.0 {
        return Ok(0.0);
    }
    let mut hi = 1.0 / t_c;
    while hertz_collision(hi, kh, meff, v0, t_c).0 > e {
        hi *= 2.0;
        if hi > 1e6 / t_c {
            return Err(DemError::param(
                "restitution",
                e,
                "no Hertz damping reaches this restitution",
            ));
        }
    }
    let mut lo = 0.0;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if hertz_collision(mid, kh, meff, v0, t_c).0 > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The normal-force shape f(delta / d_ij) of Eqs. 1-2, for a batch of pairs
/// at a time (`dij` = 4 r_eff).
pub trait Shape: Copy + Send + Sync + 'static {
    fn f<L: Lanes>(delta: L, dij: L) -> L;
}

#[derive(Clone, Copy)]
pub struct HookeShape;
#[derive(Clone, Copy)]
pub struct HertzShape;

impl Shape for HookeShape {
    #[inline(always)]
    fn f<L: Lanes>(_delta: L, _dij: L) -> L {
        L::splat(1.0)
    }
}
impl Shape for HertzShape {
    #[inline(always)]
    fn f<L: Lanes>(delta: L, dij: L) -> L {
        (delta / dij).sqrt()
    }
}

/// Reduced mass and radius shared by every pair of a monodisperse packing:
/// such a run skips their per-contact division.
#[derive(Clone, Copy, Debug, Default)]
pub struct Mono {
    pub meff: Real,
    pub reff: Real,
    /// The common radius and mass.
    pub r: Real,
    pub m: Real,
}

/// Particles, one per lane.
#[derive(Clone, Copy, Default)]
pub struct Body<L> {
    pub x: V<L>,
    pub v: V<L>,
    pub w: V<L>,
    pub r: L,
    pub m: L,
}

/// Four particles.
pub type Body4 = Body<F4>;

/// Result of a batch of touching pairs: per lane the force on i (j gets minus it),
/// `c = n x F_t` and half the overlap, so that torque_k = -(r_k - delta/2) c,
/// and what an observation step wants besides.
///
/// The lever arm r_k - delta/2 puts the contact point in the middle of the
/// overlap (as LAMMPS's newer `granular` pair style does; `gran/*/history` uses
/// r_k): the two lever arms then add up to the centre distance, the contact
/// torques cancel the moment of the pair force, and angular momentum is
/// conserved exactly.
#[derive(Clone, Copy, Default)]
pub struct PairForce<L> {
    pub f: V<L>,
    pub c: V<L>,
    pub half_delta: L,
    pub delta: L,
    /// Normal + tangential dashpot power (>= 0).
    pub dashpot_power: L,
    /// Elastic tangential energy destroyed by the Coulomb cap this step.
    pub slip_loss: L,
}

/// Result of four touching pairs.
pub type PairForce4 = PairForce<F4>;

/// Forces of a batch of touching pairs, one per lane (`F4`: four, the
/// portable and AVX2 builds; `F8`: eight, the AVX-512 build). `d` is `r_i - r_j` (minimum
/// image), `dvx` the Lees-Edwards velocity correction, `rsq = |d|^2 <
/// (r_i + r_j)^2`, `hist` the tangential springs (updated). Per-pair
/// branches are lane selects, so every lane is bitwise what the plain scalar
/// law in `contact/reference.rs` gives for that pair (its unit test checks
/// it); only the material-wide choices (gamma_t = 0, the normal clamp) stay
/// branches.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the kernel's inputs, kept apart for inlining
pub fn pair_forces<L: Lanes, S: Shape, const FRICTION: bool, const MONO: bool>(
    mat: &Material,
    mono: &Mono,
    bi: &Body<L>,
    bj: &Body<L>,
    d: V<L>,
    dvx: L,
    rsq: L,
    hist: &mut V<L>,
) -> PairForce<L> {
    let rinv = L::splat(1.0) / rsq.sqrt();
    let r = rsq * rinv;
    let n = d.scale(rinv);
    let radsum = bi.r + bj.r;
    let delta = radsum - r;
    let (meff, reff) = if MONO {
        (L::splat(mono.meff), L::splat(mono.reff))
    } else {
        // One division for both reduced quantities (reff is dead code for Hooke).
        let msum = bi.m + bj.m;
        let inv = L::splat(1.0) / (msum * radsum);
        (bi.m * bj.m * radsum * inv, bi.r * bj.r * msum * inv)
    };
    let f = S::f(delta, L::splat(4.0) * reff);

    let mut vrel = bi.v - bj.v;
    vrel.x = vrel.x + dvx;
    let vn_mag = vrel.dot(n);
    // Normal force on i (Eq. 1): spring along n, dashpot against v_n. By default
    // not clamped: like Eq. 1 and LAMMPS, the dashpot may pull during unloading
    // (that is what makes e = exp(-gamma pi / sqrt(4k/m - gamma^2)) exact).
    let (kn, gn) = (L::splat(mat.kn), L::splat(mat.gamma_n));
    let mut fn_mag = f * (kn * delta - gn * meff * vn_mag);
    let zero = L::splat(0.0);
    if mat.clamp_normal {
        fn_mag = L::select(fn_mag.lt(zero), zero, fn_mag);
    }
    let mut out = PairForce {
        f: n.scale(fn_mag),
        half_delta: L::splat(0.5) * delta,
        delta,
        dashpot_power: f * gn * meff * vn_mag * vn_mag,
        ..Default::default()
    };

    if FRICTION {
        // Velocity of i's contact point relative to j's: spins enter through
        // -(r_i w_i + r_j w_j) x n.
        let hd = L::splat(0.5) * delta;
        let vt = vrel - n.scale(vn_mag) - (bi.w.scale(bi.r - hd) + bj.w.scale(bj.r - hd)).cross(n);
        // Keep the stored displacement in the current tangent plane as the
        // contact turns, by projection (as LAMMPS gran/*/history does). The
        // magnitude lost is O((rotation per step)^2) relative, below 1e-8 per
        // step at dt = t_c/50, and saves a division and a sqrt per contact.
        let u = *hist;
        let mut u = u - n.scale(u.dot(n));
        let dt = L::splat(mat.dt);
        u = u + vt.scale(dt);
        let kt = L::splat(mat.kt);
        let gt = L::splat(mat.gamma_t);
        // gamma_t = 0 (the paper's choice) is a predictable branch, not 6 flops.
        let ft = if mat.gamma_t == 0.0 {
            -(u.scale(kt * f))
        } else {
            (-(u.scale(kt) + vt.scale(gt * meff))).scale(f)
        };
        let ft2 = ft.length_squared();
        let cap = L::splat(mat.mu) * fn_mag.abs();
        let slide = ft2.gt(cap * cap);
        // A batch in which no lane slides (a build may not look: `may_any`)
        // skips the cap's square root and division; every select below would
        // take its second operand there, so the lanes keep their bits.
        let mut ft = ft;
        if L::may_any(slide) {
            // Coulomb sliding lanes: cap the force and shrink the spring so that it
            // carries exactly the capped force.
            let scale = cap / ft2.sqrt();
            let ftc = ft.scale(scale);
            let unew = if mat.gamma_t == 0.0 {
                // F_t = -k_t f u exactly, so the spring shrinks by the same factor.
                u.scale(scale)
            } else {
                let ok = L::and(L::splat(0.0).lt(kt), zero.lt(f));
                let g = (ftc + vt.scale(gt * meff * f)).scale(L::splat(-1.0) / (kt * f));
                V::select(ok, g, V::default())
            };
            // Energy the cap removes from the spring, less the 1/2 k_t |v_t dt|^2
            // that the trial increment adds and the force never delivered: in
            // steady sliding this leaves exactly |F_t| |v_t| dt.
            let inc = vt.scale(dt);
            let loss = L::splat(0.5)
                * kt
                * f
                * (u.length_squared() - unew.length_squared() - inc.length_squared()).max(zero);
            out.slip_loss = L::select(slide, loss, zero);
            out.dashpot_power = L::select(
                slide,
                out.dashpot_power,
                out.dashpot_power + f * gt * meff * vt.length_squared(),
            );
            ft = V::select(slide, ftc, ft);
            *hist = V::select(slide, unew, u);
        } else {
            out.dashpot_power = out.dashpot_power + f * gt * meff * vt.length_squared();
            *hist = u;
        }
        out.f = out.f + ft;
        out.c = n.cross(ft);
    }
    out
}

#[cfg(test)]
mod reference;
