//! The contact law of Eqs. 1-2 for one pair at a time, in plain scalar code
//! (test builds only): the oracle that every lane of `pair_forces` must match
//! bit for bit. It is written without the lane types, with ordinary branches
//! where the lanes select, and decides shape, friction and monodispersity at
//! run time, so that it shares no code with the kernel it checks; only the
//! order of the floating-point operations is the same, which is what makes
//! the comparison bitwise.

use super::{pair_forces, Body4, HertzShape, HookeShape, Material, Mono, PairForce4, Shape};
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

/// Bit patterns of everything a pair's result holds.
fn bits_of(p: &Pair) -> Vec<u64> {
    let mut b = Vec::new();
    for v in [p.f, p.c] {
        b.extend(v.to_array().map(Real::to_bits));
    }
    for x in [p.half_delta, p.delta, p.dashpot_power, p.slip_loss] {
        b.push(x.to_bits());
    }
    b
}

/// Lane `l` of a four-pair result, as a scalar one.
fn lane4(out: &PairForce4, l: usize) -> Pair {
    Pair {
        f: out.f.lane(l),
        c: out.c.lane(l),
        half_delta: out.half_delta.0[l],
        delta: out.delta.0[l],
        dashpot_power: out.dashpot_power.0[l],
        slip_loss: out.slip_loss.0[l],
    }
}

/// Eight pairs: the inputs of one test batch.
struct Batch<'a> {
    mat: &'a Material,
    mono: &'a Mono,
    bi: &'a [Body],
    bj: &'a [Body],
    d: &'a [Vector],
    dvx: &'a [Real],
    hist: &'a [Vector],
}

/// The four-lane kernel on pairs `at..at + 4` of the batch: per-lane
/// results and updated springs.
fn four_lanes<S: Shape, const FR: bool, const MO: bool>(
    t: &Batch,
    at: usize,
) -> Vec<(Pair, Vector)> {
    let r = at..at + LANES;
    let pack = |b: &[Body]| Body4 {
        x: V4::from_lanes(std::array::from_fn(|l| b[l].x)),
        v: V4::from_lanes(std::array::from_fn(|l| b[l].v)),
        w: V4::from_lanes(std::array::from_fn(|l| b[l].w)),
        r: F4(std::array::from_fn(|l| b[l].r)),
        m: F4(std::array::from_fn(|l| b[l].m)),
    };
    let d4 = V4::from_lanes(std::array::from_fn(|l| t.d[at + l]));
    let mut h4 = V4::from_lanes(std::array::from_fn(|l| t.hist[at + l]));
    let out = pair_forces::<F4, S, FR, MO>(
        t.mat,
        t.mono,
        &pack(&t.bi[r.clone()]),
        &pack(&t.bj[r]),
        d4,
        F4(std::array::from_fn(|l| t.dvx[at + l])),
        d4.length_squared(),
        &mut h4,
    );
    (0..LANES).map(|l| (lane4(&out, l), h4.lane(l))).collect()
}

/// The eight-lane AVX-512 kernel on the batch.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl")]
fn eight_lanes<S: Shape, const FR: bool, const MO: bool>(t: &Batch) -> Vec<(Pair, Vector)> {
    use crate::lanes::avx512::{F8, V8};
    let f8 = |f: &dyn Fn(usize) -> Real| F8::from_array(std::array::from_fn(f));
    let v8 = |f: &dyn Fn(usize) -> Vector| V8::from_lanes(std::array::from_fn(f));
    let pack = |b: &[Body]| super::Body {
        x: v8(&|l| b[l].x),
        v: v8(&|l| b[l].v),
        w: v8(&|l| b[l].w),
        r: f8(&|l| b[l].r),
        m: f8(&|l| b[l].m),
    };
    let d8 = v8(&|l| t.d[l]);
    let mut h8 = v8(&|l| t.hist[l]);
    let out = pair_forces::<F8, S, FR, MO>(
        t.mat,
        t.mono,
        &pack(t.bi),
        &pack(t.bj),
        d8,
        f8(&|l| t.dvx[l]),
        d8.length_squared(),
        &mut h8,
    );
    let (f, c, h) = (out.f.to_rows(), out.c.to_rows(), h8.to_rows());
    let (hd, de) = (out.half_delta.to_array(), out.delta.to_array());
    let (dp, sl) = (out.dashpot_power.to_array(), out.slip_loss.to_array());
    (0..8)
        .map(|l| {
            let p = Pair {
                f: f[l],
                c: c[l],
                half_delta: hd[l],
                delta: de[l],
                dashpot_power: dp[l],
                slip_loss: sl[l],
            };
            (p, h[l])
        })
        .collect()
}

/// Does this CPU run the eight-lane kernel?
fn have_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        crate::forces::Kernel::Avx512.available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Every lane of `pair_forces` is bitwise `pair_force` of that pair, in
/// sticking and sliding, for both shapes, with and without gamma_t and the
/// normal clamp, monodisperse or not: in the four-lane build (portable or
/// AVX2, whichever the test binary was built for) and in the eight-lane
/// AVX-512 build (skipped where the CPU lacks AVX-512F/VL).
#[test]
#[allow(unsafe_code)] // the call into the AVX-512 build, after detection
fn lanes_equal_the_scalar_kernel_bitwise() {
    const N: usize = 8;
    let wide = have_avx512();
    if !wide {
        eprintln!("eight-lane kernel skipped: no AVX-512F/VL on this CPU");
    }
    let mut g = Rng::new(7);
    let mut checked = [0usize; 2]; // [sticking, sliding]
    let mut checked_wide = 0usize;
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
                        for _ in 0..100 {
                            let mut bi = Vec::new();
                            let mut bj = Vec::new();
                            let mut hist = Vec::new();
                            for _ in 0..N {
                                let a = random_body(&mut g, mono_arg);
                                let mut b = random_body(&mut g, mono_arg);
                                // Place j touching i with an overlap up to 5 % of the pair size.
                                let dir =
                                    Vector::new(g.normal(), g.normal(), g.normal()).normalize();
                                let ov = 0.05 * g.uniform() * (a.r + b.r);
                                b.x = a.x - dir * (a.r + b.r - ov);
                                bi.push(a);
                                bj.push(b);
                                hist.push(
                                    Vector::new(g.normal(), g.normal(), g.normal())
                                        * 0.02
                                        * g.uniform(),
                                );
                            }
                            let d: Vec<Vector> = (0..N).map(|l| bi[l].x - bj[l].x).collect();
                            let dvx: Vec<Real> = (0..N).map(|l| 0.01 * l as Real).collect();
                            let t = Batch {
                                mat: &mat,
                                mono: &mono,
                                bi: &bi,
                                bj: &bj,
                                d: &d,
                                dvx: &dvx,
                                hist: &hist,
                            };
                            macro_rules! run {
                                ($s:ty, $mo:literal) => {{
                                    if mu > 0.0 {
                                        run!($s, $mo, true)
                                    } else {
                                        run!($s, $mo, false)
                                    }
                                }};
                                ($s:ty, $mo:literal, $fr:literal) => {{
                                    let mut four = four_lanes::<$s, $fr, $mo>(&t, 0);
                                    four.extend(four_lanes::<$s, $fr, $mo>(&t, LANES));
                                    #[cfg(target_arch = "x86_64")]
                                    // SAFETY: AVX-512F/VL (and AVX2, FMA) detected.
                                    let eight =
                                        wide.then(|| unsafe { eight_lanes::<$s, $fr, $mo>(&t) });
                                    #[cfg(not(target_arch = "x86_64"))]
                                    let eight: Option<Vec<(Pair, Vector)>> = None;
                                    (four, eight)
                                }};
                            }
                            let (four, eight) = match (model, poly) {
                                (ContactModel::Hooke, false) => run!(HookeShape, true),
                                (ContactModel::Hooke, true) => run!(HookeShape, false),
                                (ContactModel::Hertz, false) => run!(HertzShape, true),
                                (ContactModel::Hertz, true) => run!(HertzShape, false),
                            };
                            let bits = |v: Vector| v.to_array().map(Real::to_bits);
                            for l in 0..N {
                                let mut h = hist[l];
                                let pair = pair_force(
                                    &mat, mono_arg, &bi[l], &bj[l], d[l], dvx[l], &mut h,
                                );
                                assert_eq!(bits_of(&pair), bits_of(&four[l].0), "four lanes");
                                assert_eq!(bits(h), bits(four[l].1), "four lanes");
                                if let Some(eight) = &eight {
                                    assert_eq!(bits_of(&pair), bits_of(&eight[l].0), "eight lanes");
                                    assert_eq!(bits(h), bits(eight[l].1), "eight lanes");
                                    checked_wide += 1;
                                }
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
    assert!(!wide || checked_wide == checked[0] + checked[1]);
}
