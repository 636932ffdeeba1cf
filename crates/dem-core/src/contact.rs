//! Contact law of Eqs. 1-2: normal spring-dashpot (Hooke or Hertz), tangential
//! spring on the elastic shear displacement with Coulomb sliding. The law is
//! chosen once per run through the `Shape` type parameter and the `FRICTION`
//! constant, so the hot loop has no per-pair dispatch and a frictionless run
//! carries no tangential history at all.

use crate::config::{ContactModel, Damping, SimConfig};
use crate::error::{DemError, Result};
use crate::lanes::{F4, V4};
use crate::math::{Real, Vector};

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

/// f(delta / d_ij) of Eqs. 1-2.
pub trait Shape: Copy + Send + Sync + 'static {
    fn f(delta: Real, dij: Real) -> Real;
    /// `f` lane by lane.
    fn f4(delta: F4, dij: F4) -> F4;
}

#[derive(Clone, Copy)]
pub struct HookeShape;
#[derive(Clone, Copy)]
pub struct HertzShape;

impl Shape for HookeShape {
    #[inline(always)]
    fn f(_delta: Real, _dij: Real) -> Real {
        1.0
    }
    #[inline(always)]
    fn f4(_delta: F4, _dij: F4) -> F4 {
        F4::splat(1.0)
    }
}
impl Shape for HertzShape {
    #[inline(always)]
    fn f(delta: Real, dij: Real) -> Real {
        (delta / dij).sqrt()
    }
    #[inline(always)]
    fn f4(delta: F4, dij: F4) -> F4 {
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

/// Everything the kernel needs to know about one particle.
#[derive(Clone, Copy)]
pub struct Body {
    pub x: Vector,
    pub v: Vector,
    pub w: Vector,
    pub r: Real,
    pub m: Real,
}

/// Result of one touching pair: force on i (j gets minus it), `c = n x F_t`
/// and half the overlap, so that torque_k = -(r_k - delta/2) c.
///
/// The lever arm r_k - delta/2 puts the contact point in the middle of the
/// overlap (as LAMMPS's newer `granular` pair style does; `gran/*/history` uses
/// r_k): the two lever arms then add up to the centre distance, the contact
/// torques cancel the moment of the pair force, and angular momentum is
/// conserved exactly.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairForce {
    pub f: Vector,
    pub c: Vector,
    pub half_delta: Real,
}

/// What an observation step wants from a pair besides the force.
#[derive(Clone, Copy, Debug, Default)]
pub struct PairExtra {
    pub delta: Real,
    /// Normal + tangential dashpot power (>= 0).
    pub dashpot_power: Real,
    /// Elastic tangential energy destroyed by the Coulomb cap this step.
    pub slip_loss: Real,
}

/// Force of a touching pair. `d` is `r_i - r_j` (minimum image), `dvx` the
/// Lees-Edwards velocity correction, `rsq = |d|^2 < (r_i + r_j)^2`.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the kernel's inputs, kept apart for inlining
pub fn pair_force<S: Shape, const FRICTION: bool, const MONO: bool>(
    mat: &Material,
    mono: &Mono,
    bi: &Body,
    bj: &Body,
    d: Vector,
    dvx: Real,
    rsq: Real,
    hist: &mut Vector,
) -> (PairForce, PairExtra) {
    let rinv = 1.0 / rsq.sqrt();
    let r = rsq * rinv;
    let n = d * rinv;
    let radsum = bi.r + bj.r;
    let delta = radsum - r;
    let (meff, reff) = if MONO {
        (mono.meff, mono.reff)
    } else {
        // One division for both reduced quantities (reff is dead code for Hooke).
        let msum = bi.m + bj.m;
        let inv = 1.0 / (msum * radsum);
        (bi.m * bj.m * radsum * inv, bi.r * bj.r * msum * inv)
    };
    let f = S::f(delta, 4.0 * reff);

    let mut vrel = bi.v - bj.v;
    vrel.x += dvx;
    let vn_mag = vrel.dot(n);
    // Normal force on i (Eq. 1): spring along n, dashpot against v_n. By default
    // not clamped: like Eq. 1 and LAMMPS, the dashpot may pull during unloading
    // (that is what makes e = exp(-gamma pi / sqrt(4k/m - gamma^2)) exact).
    let mut fn_mag = f * (mat.kn * delta - mat.gamma_n * meff * vn_mag);
    if mat.clamp_normal && fn_mag < 0.0 {
        fn_mag = 0.0;
    }
    let mut force = n * fn_mag;
    let mut extra = PairExtra {
        delta,
        dashpot_power: f * mat.gamma_n * meff * vn_mag * vn_mag,
        slip_loss: 0.0,
    };
    let mut c = Vector::ZERO;

    if FRICTION {
        // Velocity of i's contact point relative to j's: spins enter through
        // -(r_i w_i + r_j w_j) x n.
        let hd = 0.5 * delta;
        let vt = vrel - n * vn_mag - (bi.w * (bi.r - hd) + bj.w * (bj.r - hd)).cross(n);
        // Keep the stored displacement in the current tangent plane as the
        // contact turns, by projection (as LAMMPS gran/*/history does). The
        // magnitude lost is O((rotation per step)^2) relative, below 1e-8 per
        // step at dt = t_c/50 here, and saves a division and a sqrt per contact.
        let u = *hist;
        let mut u = u - n * u.dot(n);
        u += vt * mat.dt;
        // gamma_t = 0 (the paper's choice) is a predictable branch, not 6 flops.
        let ft = if mat.gamma_t == 0.0 {
            -(u * (mat.kt * f))
        } else {
            -(u * mat.kt + vt * (mat.gamma_t * meff)) * f
        };
        let ft2 = ft.length_squared();
        let cap = mat.mu * fn_mag.abs();
        let ft = if ft2 > cap * cap {
            // Coulomb sliding: cap the force and shrink the spring so that it
            // carries exactly the capped force.
            let scale = cap / ft2.sqrt();
            let ftc = ft * scale;
            let unew = if mat.gamma_t == 0.0 {
                // F_t = -k_t f u exactly, so the spring shrinks by the same factor.
                u * scale
            } else if mat.kt > 0.0 && f > 0.0 {
                (ftc + vt * (mat.gamma_t * meff * f)) * (-1.0 / (mat.kt * f))
            } else {
                Vector::ZERO
            };
            // Energy the cap removes from the spring, less the 1/2 k_t |v_t dt|^2
            // that the trial increment adds and the force never delivered: in
            // steady sliding this leaves exactly |F_t| |v_t| dt.
            let inc = vt * mat.dt;
            extra.slip_loss = 0.5
                * mat.kt
                * f
                * (u.length_squared() - unew.length_squared() - inc.length_squared()).max(0.0);
            u = unew;
            ftc
        } else {
            extra.dashpot_power += f * mat.gamma_t * meff * vt.length_squared();
            ft
        };
        *hist = u;
        force += ft;
        c = n.cross(ft);
    }
    (
        PairForce {
            f: force,
            c,
            half_delta: 0.5 * delta,
        },
        extra,
    )
}

/// Four particles, one per lane.
#[derive(Clone, Copy, Default)]
pub struct Body4 {
    pub x: V4,
    pub v: V4,
    pub w: V4,
    pub r: F4,
    pub m: F4,
}

/// `PairForce` and `PairExtra` of four pairs.
#[derive(Clone, Copy, Default)]
pub struct PairForce4 {
    pub f: V4,
    pub c: V4,
    pub half_delta: F4,
    pub delta: F4,
    pub dashpot_power: F4,
    pub slip_loss: F4,
}

impl PairForce4 {
    #[inline(always)]
    pub fn lane(&self, l: usize) -> (PairForce, PairExtra) {
        (
            PairForce {
                f: self.f.lane(l),
                c: self.c.lane(l),
                half_delta: self.half_delta.0[l],
            },
            PairExtra {
                delta: self.delta.0[l],
                dashpot_power: self.dashpot_power.0[l],
                slip_loss: self.slip_loss.0[l],
            },
        )
    }
}

/// `pair_force` for four pairs at once: the same operations in the same
/// order, branches turned into lane selects, so every lane is bitwise what
/// `pair_force` returns for that pair (a unit test checks it). Only the
/// material-wide choices (gamma_t = 0, the normal clamp) stay branches.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn pair_force4<S: Shape, const FRICTION: bool, const MONO: bool>(
    mat: &Material,
    mono: &Mono,
    bi: &Body4,
    bj: &Body4,
    d: V4,
    dvx: F4,
    rsq: F4,
    hist: &mut V4,
) -> PairForce4 {
    let rinv = F4::splat(1.0) / rsq.sqrt();
    let r = rsq * rinv;
    let n = d.scale(rinv);
    let radsum = bi.r + bj.r;
    let delta = radsum - r;
    let (meff, reff) = if MONO {
        (F4::splat(mono.meff), F4::splat(mono.reff))
    } else {
        let msum = bi.m + bj.m;
        let inv = F4::splat(1.0) / (msum * radsum);
        (bi.m * bj.m * radsum * inv, bi.r * bj.r * msum * inv)
    };
    let f = S::f4(delta, F4::splat(4.0) * reff);

    let mut vrel = bi.v - bj.v;
    vrel.x = vrel.x + dvx;
    let vn_mag = vrel.dot(n);
    let (kn, gn) = (F4::splat(mat.kn), F4::splat(mat.gamma_n));
    let mut fn_mag = f * (kn * delta - gn * meff * vn_mag);
    let zero = F4::splat(0.0);
    if mat.clamp_normal {
        fn_mag = fn_mag.lt(zero).select(zero, fn_mag);
    }
    let mut out = PairForce4 {
        f: n.scale(fn_mag),
        half_delta: F4::splat(0.5) * delta,
        delta,
        dashpot_power: f * gn * meff * vn_mag * vn_mag,
        ..Default::default()
    };

    if FRICTION {
        let hd = F4::splat(0.5) * delta;
        let vt = vrel - n.scale(vn_mag) - (bi.w.scale(bi.r - hd) + bj.w.scale(bj.r - hd)).cross(n);
        let u = *hist;
        let mut u = u - n.scale(u.dot(n));
        let dt = F4::splat(mat.dt);
        u = u + vt.scale(dt);
        let kt = F4::splat(mat.kt);
        let gt = F4::splat(mat.gamma_t);
        let ft = if mat.gamma_t == 0.0 {
            -(u.scale(kt * f))
        } else {
            (-(u.scale(kt) + vt.scale(gt * meff))).scale(f)
        };
        let ft2 = ft.length_squared();
        let cap = F4::splat(mat.mu) * fn_mag.abs();
        let slide = ft2.gt(cap * cap);
        // Sliding lanes: capped force, shrunk spring, slip loss.
        let scale = cap / ft2.sqrt();
        let ftc = ft.scale(scale);
        let unew = if mat.gamma_t == 0.0 {
            u.scale(scale)
        } else {
            let ok = F4::splat(0.0).lt(kt).and(zero.lt(f));
            let g = (ftc + vt.scale(gt * meff * f)).scale(F4::splat(-1.0) / (kt * f));
            ok.select_v(g, V4::default())
        };
        let inc = vt.scale(dt);
        let loss = F4::splat(0.5)
            * kt
            * f
            * (u.length_squared() - unew.length_squared() - inc.length_squared()).max(zero);
        out.slip_loss = slide.select(loss, zero);
        out.dashpot_power = slide.select(
            out.dashpot_power,
            out.dashpot_power + f * gt * meff * vt.length_squared(),
        );
        let ft = slide.select_v(ftc, ft);
        *hist = slide.select_v(unew, u);
        out.f = out.f + ft;
        out.c = n.cross(ft);
    }
    out
}

#[cfg(test)]
mod lane_tests {
    use super::*;
    use crate::config::ContactModel;
    use crate::lanes::LANES;
    use crate::rng::Rng;

    fn random_body(g: &mut Rng, mono: Option<&Mono>) -> Body {
        let mut v3 = |s: Real| Vector::new(s * g.normal(), s * g.normal(), s * g.normal());
        let (x, v, w) = (v3(1.0), v3(0.05), v3(0.05));
        let (r, m) = match mono {
            Some(mo) => (mo.r, mo.m),
            None => {
                let r = 0.5 * (0.7 + 0.6 * g.uniform());
                (r, std::f64::consts::PI / 6.0 * 8.0 * r * r * r)
            }
        };
        Body { x, v, w, r, m }
    }

    /// Every lane of `pair_force4` is bitwise `pair_force` of that pair, in
    /// sticking and sliding, for both shapes, with and without gamma_t and the
    /// normal clamp, monodisperse or not.
    #[test]
    fn four_lanes_equal_the_scalar_kernel_bitwise() {
        let mut g = Rng::new(7);
        let mut checked = [0usize; 2]; // [sticking, sliding]
        for model in [ContactModel::Hooke, ContactModel::Hertz] {
            for gamma_t in [0.0, 0.3] {
                for clamp in [false, true] {
                    for mu in [0.0, 0.5, 1e-3] {
                        for poly in [false, true] {
                            let cfg = SimConfig {
                                contact: model,
                                gamma_t,
                                clamp_normal_force: clamp,
                                mu,
                                ..SimConfig::default()
                            };
                            let mat = Material::from_config(&cfg).unwrap();
                            let mono = Mono {
                                meff: 0.25 * std::f64::consts::PI / 6.0 * 2.0,
                                reff: 0.25,
                                r: 0.5,
                                m: std::f64::consts::PI / 6.0,
                            };
                            for _ in 0..200 {
                                let mut bi = [Body {
                                    x: Vector::ZERO,
                                    v: Vector::ZERO,
                                    w: Vector::ZERO,
                                    r: 0.0,
                                    m: 0.0,
                                }; LANES];
                                let mut bj = bi;
                                let mut hist = [Vector::ZERO; LANES];
                                for l in 0..LANES {
                                    bi[l] = random_body(&mut g, (!poly).then_some(&mono));
                                    bj[l] = random_body(&mut g, (!poly).then_some(&mono));
                                    // Place j touching i with an overlap up to 5 % of the pair size.
                                    let dir =
                                        Vector::new(g.normal(), g.normal(), g.normal()).normalize();
                                    let ov = 0.05 * g.uniform() * (bi[l].r + bj[l].r);
                                    bj[l].x = bi[l].x - dir * (bi[l].r + bj[l].r - ov);
                                    hist[l] = Vector::new(g.normal(), g.normal(), g.normal())
                                        * 0.02
                                        * g.uniform();
                                }
                                let pack = |b: &[Body; LANES]| Body4 {
                                    x: V4::from_lanes(std::array::from_fn(|l| b[l].x)),
                                    v: V4::from_lanes(std::array::from_fn(|l| b[l].v)),
                                    w: V4::from_lanes(std::array::from_fn(|l| b[l].w)),
                                    r: F4(std::array::from_fn(|l| b[l].r)),
                                    m: F4(std::array::from_fn(|l| b[l].m)),
                                };
                                let d: [Vector; LANES] = std::array::from_fn(|l| bi[l].x - bj[l].x);
                                let dvx = F4(std::array::from_fn(|l| 0.01 * l as Real));
                                let d4 = V4::from_lanes(d);
                                let mut h4 = V4::from_lanes(hist);
                                let fr = mu > 0.0;
                                macro_rules! both {
                                    ($s:ty, $mo:literal) => {{
                                        if fr {
                                            both!($s, $mo, true)
                                        } else {
                                            both!($s, $mo, false)
                                        }
                                    }};
                                    ($s:ty, $mo:literal, $fr:literal) => {{
                                        let out = pair_force4::<$s, $fr, $mo>(
                                            &mat,
                                            &mono,
                                            &pack(&bi),
                                            &pack(&bj),
                                            d4,
                                            dvx,
                                            d4.length_squared(),
                                            &mut h4,
                                        );
                                        for l in 0..LANES {
                                            let mut h = hist[l];
                                            let (pf, ex) = pair_force::<$s, $fr, $mo>(
                                                &mat,
                                                &mono,
                                                &bi[l],
                                                &bj[l],
                                                d[l],
                                                dvx.0[l],
                                                d[l].length_squared(),
                                                &mut h,
                                            );
                                            let (pf4, ex4) = out.lane(l);
                                            let bits = |v: Vector| v.to_array().map(Real::to_bits);
                                            assert_eq!(bits(pf.f), bits(pf4.f));
                                            assert_eq!(bits(pf.c), bits(pf4.c));
                                            assert_eq!(bits(h), bits(h4.lane(l)));
                                            assert_eq!(
                                                pf.half_delta.to_bits(),
                                                pf4.half_delta.to_bits()
                                            );
                                            assert_eq!(ex.delta.to_bits(), ex4.delta.to_bits());
                                            assert_eq!(
                                                ex.dashpot_power.to_bits(),
                                                ex4.dashpot_power.to_bits()
                                            );
                                            assert_eq!(
                                                ex.slip_loss.to_bits(),
                                                ex4.slip_loss.to_bits()
                                            );
                                            checked[(ex.slip_loss > 0.0) as usize] += 1;
                                        }
                                    }};
                                }
                                match (model, poly) {
                                    (ContactModel::Hooke, false) => both!(HookeShape, true),
                                    (ContactModel::Hooke, true) => both!(HookeShape, false),
                                    (ContactModel::Hertz, false) => both!(HertzShape, true),
                                    (ContactModel::Hertz, true) => both!(HertzShape, false),
                                }
                            }
                        }
                    }
                }
            }
        }
        // Both branches of the Coulomb cap were exercised (mu = 0 runs the
        // frictionless kernel and counts as sticking).
        assert!(checked[0] > 1000 && checked[1] > 1000, "{checked:?}");
    }
}
