//! The contact law of Eqs. 1-2 for one pair at a time, in plain scalar code
//! (test builds only): the oracle that every lane of `pair_force4` must match
//! bit for bit. It is written without the lane types, with ordinary branches
//! where the lanes select, and decides shape, friction and monodispersity at
//! run time, so that it shares no code with the kernel it checks; only the
//! order of the floating-point operations is the same, which is what makes
//! the comparison bitwise.

use super::{Body4, HertzShape, HookeShape, Material, Mono, PairForce4};
use crate::config::{ContactModel, SimConfig};
use crate::lanes::{F4, LANES, V4};
use crate::math::{Real, Vector};
use crate::rng::Rng;

/// One particle as the law sees it.
#[derive(Clone, Copy)]
struct Body {
    x: Vector,
    v: Vector,
    w: Vector,
    r: Real,
    m: Real,
}

/// What the law gives for one touching pair: the force on i, `c = n x F_t`,
/// the overlap and the two dissipation terms (see `PairForce4`).
struct Pair {
    f: Vector,
    c: Vector,
    half_delta: Real,
    delta: Real,
    dashpot_power: Real,
    slip_loss: Real,
}

/// Force of a touching pair. `d` is `r_i - r_j` (minimum image), `dvx` the
/// Lees-Edwards velocity correction, `hist` the tangential spring (updated).
/// Friction is on for mu > 0; `mono` gives the reduced mass and radius of a
/// monodisperse packing instead of computing them.
fn pair_force(
    mat: &Material,
    mono: Option<&Mono>,
    bi: &Body,
    bj: &Body,
    d: Vector,
    dvx: Real,
    hist: &mut Vector,
) -> Pair {
    let rsq = d.length_squared();
    let rinv = 1.0 / rsq.sqrt();
    let r = rsq * rinv;
    let n = d * rinv;
    let radsum = bi.r + bj.r;
    let delta = radsum - r;
    let (meff, reff) = match mono {
        Some(mono) => (mono.meff, mono.reff),
        None => {
            let msum = bi.m + bj.m;
            let inv = 1.0 / (msum * radsum);
            (bi.m * bj.m * radsum * inv, bi.r * bj.r * msum * inv)
        }
    };
    let f = match mat.model {
        ContactModel::Hooke => 1.0,
        ContactModel::Hertz => (delta / (4.0 * reff)).sqrt(),
    };

    let mut vrel = bi.v - bj.v;
    vrel.x += dvx;
    let vn_mag = vrel.dot(n);
    let mut fn_mag = f * (mat.kn * delta - mat.gamma_n * meff * vn_mag);
    if mat.clamp_normal && fn_mag < 0.0 {
        fn_mag = 0.0;
    }
    let mut out = Pair {
        f: n * fn_mag,
        c: Vector::ZERO,
        half_delta: 0.5 * delta,
        delta,
        dashpot_power: f * mat.gamma_n * meff * vn_mag * vn_mag,
        slip_loss: 0.0,
    };
    if mat.mu > 0.0 {
        let hd = 0.5 * delta;
        let vt = vrel - n * vn_mag - (bi.w * (bi.r - hd) + bj.w * (bj.r - hd)).cross(n);
        let u = *hist;
        let mut u = u - n * u.dot(n);
        u += vt * mat.dt;
        let ft = if mat.gamma_t == 0.0 {
            -(u * (mat.kt * f))
        } else {
            -(u * mat.kt + vt * (mat.gamma_t * meff)) * f
        };
        let ft2 = ft.length_squared();
        let cap = mat.mu * fn_mag.abs();
        let ft = if ft2 > cap * cap {
            // Sliding: capped force, spring shrunk to carry it, slip loss.
            let scale = cap / ft2.sqrt();
            let ftc = ft * scale;
            let unew = if mat.gamma_t == 0.0 {
                u * scale
            } else if mat.kt > 0.0 && f > 0.0 {
                (ftc + vt * (mat.gamma_t * meff * f)) * (-1.0 / (mat.kt * f))
            } else {
                Vector::ZERO
            };
            let inc = vt * mat.dt;
            out.slip_loss = 0.5
                * mat.kt
                * f
                * (u.length_squared() - unew.length_squared() - inc.length_squared()).max(0.0);
            u = unew;
            ftc
        } else {
            out.dashpot_power += f * mat.gamma_t * meff * vt.length_squared();
            ft
        };
        *hist = u;
        out.f += ft;
        out.c = n.cross(ft);
    }
    out
}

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

/// Lane `l` of a four-pair result against the scalar one, bit for bit.
fn assert_lane_equal(out: &PairForce4, l: usize, pair: &Pair) {
    let bits = |v: Vector| v.to_array().map(Real::to_bits);
    assert_eq!(bits(pair.f), bits(out.f.lane(l)));
    assert_eq!(bits(pair.c), bits(out.c.lane(l)));
    assert_eq!(pair.half_delta.to_bits(), out.half_delta.0[l].to_bits());
    assert_eq!(pair.delta.to_bits(), out.delta.0[l].to_bits());
    assert_eq!(
        pair.dashpot_power.to_bits(),
        out.dashpot_power.0[l].to_bits()
    );
    assert_eq!(pair.slip_loss.to_bits(), out.slip_loss.0[l].to_bits());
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
                        let mono_arg = (!poly).then_some(&mono);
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
                                bi[l] = random_body(&mut g, mono_arg);
                                bj[l] = random_body(&mut g, mono_arg);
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
                            let (b4i, b4j) = (pack(&bi), pack(&bj));
                            macro_rules! lanes {
                                ($s:ty, $mo:literal) => {{
                                    if mu > 0.0 {
                                        lanes!($s, $mo, true)
                                    } else {
                                        lanes!($s, $mo, false)
                                    }
                                }};
                                ($s:ty, $mo:literal, $fr:literal) => {
                                    super::pair_force4::<$s, $fr, $mo>(
                                        &mat,
                                        &mono,
                                        &b4i,
                                        &b4j,
                                        d4,
                                        dvx,
                                        d4.length_squared(),
                                        &mut h4,
                                    )
                                };
                            }
                            let out = match (model, poly) {
                                (ContactModel::Hooke, false) => lanes!(HookeShape, true),
                                (ContactModel::Hooke, true) => lanes!(HookeShape, false),
                                (ContactModel::Hertz, false) => lanes!(HertzShape, true),
                                (ContactModel::Hertz, true) => lanes!(HertzShape, false),
                            };
                            for l in 0..LANES {
                                let mut h = hist[l];
                                let pair = pair_force(
                                    &mat, mono_arg, &bi[l], &bj[l], d[l], dvx.0[l], &mut h,
                                );
                                assert_lane_equal(&out, l, &pair);
                                let bits = |v: Vector| v.to_array().map(Real::to_bits);
                                assert_eq!(bits(h), bits(h4.lane(l)));
                                checked[(pair.slip_loss > 0.0) as usize] += 1;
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
