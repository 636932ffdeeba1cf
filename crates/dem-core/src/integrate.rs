//! Velocity-Verlet integration: half kicks, drift with the Lees-Edwards wrap,
//! and phase 2 of the force pass, where each block adds its cross-block
//! force shares and then kicks (and, fused, opens the next step) in the same
//! sweep over its particles.

// The AVX-512 kick and drift (`avx512`); see the SAFETY notes.
#![allow(unsafe_code)]

use crate::forces::Share;
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::{NeighborList, PARTICLE_CHUNK};
use crate::parallel::{chunk_bounds, ends_first, split_by, split_by_or_empty, split_by_ref, Team};
use crate::particles::Particles;

#[cfg(target_arch = "x86_64")]
mod avx512;

/// What an opening drift reports: the largest |u|^2 of the non-affine
/// displacement since the last rebuild (for the rebuild rule), and whether
/// any position or velocity went non-finite.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Drift {
    pub(crate) max_u2: Real,
    pub(crate) non_finite: bool,
}

impl Drift {
    /// Both chunks' results in one; a NaN maximum wins.
    pub(super) fn merge(self, o: Drift) -> Drift {
        Drift {
            max_u2: if self.max_u2 > o.max_u2 || self.max_u2.is_nan() {
                self.max_u2
            } else {
                o.max_u2
            },
            non_finite: self.non_finite | o.non_finite,
        }
    }
}

/// Phase 2 of the force pass, block by block (`block_finish`), on the team
/// when one is given: cross-block shares, then with `kick` the closing half
/// kick and, with `next_bx`, the next step's opening half kick and drift,
/// whose result it returns.
#[allow(clippy::too_many_arguments)] // the pass's inputs, kept apart as in `forces_blocks`
pub(crate) fn finish_blocks<const FR: bool>(
    team: Option<&Team>,
    p: &mut Particles,
    nl: &NeighborList,
    shares: &[Share],
    dt: Real,
    kick: bool,
    next_bx: Option<&ShearBox>,
    wide: bool,
) -> Option<Drift> {
    let blocks = &nl.blocks;
    let ctx = Finish {
        cross_in: &nl.cross_in,
        cross_in_start: &nl.cross_in_start,
        shares,
        inv_mass: &p.inv_mass,
        inv_inertia: &p.inv_inertia,
        dt,
        kick,
        next_bx,
        wide,
    };
    let torques = split_by_or_empty(FR, &mut p.torque[..], blocks);
    let spins = split_by_or_empty(FR, &mut p.w[..], blocks);
    let chunks = ends_first(
        split_by(&mut p.f[..], blocks)
            .into_iter()
            .zip(torques)
            .zip(split_by(&mut p.v[..], blocks))
            .zip(spins)
            .zip(split_by(&mut p.x[..], blocks))
            .zip(split_by(&mut p.drift[..], blocks))
            .map(|(((((f, t), v), w), x), u)| BlockState { f, t, v, w, x, u })
            .enumerate()
            .collect(),
    );
    let finish = |(blk, st)| block_finish::<FR>(blocks[blk], st, &ctx);
    let opened: Vec<Drift> = match team {
        Some(team) => team.map(chunks, finish),
        None => chunks.into_iter().map(finish).collect(),
    };
    next_bx.map(|_| opened.into_iter().fold(Drift::default(), Drift::merge))
}

/// A block's slices of the per-particle state that phase 2 updates: force,
/// torque, velocity, spin, position, non-affine drift.
struct BlockState<'a> {
    f: &'a mut [Vector],
    t: &'a mut [Vector],
    v: &'a mut [Vector],
    w: &'a mut [Vector],
    x: &'a mut [Vector],
    u: &'a mut [Vector],
}

/// What phase 2 reads, the same for every block: the cross pairs by second
/// particle (CSR, see `NeighborList::cross_in`) and their shares, the whole
/// inverse mass and inertia arrays, and what to do after the shares.
struct Finish<'a> {
    cross_in: &'a [u32],
    cross_in_start: &'a [u32],
    shares: &'a [Share],
    inv_mass: &'a [Real],
    inv_inertia: &'a [Real],
    dt: Real,
    kick: bool,
    next_bx: Option<&'a ShearBox>,
    /// Kicks and drift by the AVX-512 loop (`avx512::kick_drift8`).
    wide: bool,
}

/// Phase 2 for the block starting at `p0` (slices of its particles): each
/// particle adds its cross-block shares, then (with `kick`) gets the closing
/// half kick and, with `next_bx`, the next step's opening half kick and drift
/// (as `initial_integrate`), whose result it returns.
fn block_finish<const FR: bool>(
    p0: usize,
    BlockState { f, t, v, w, x, u }: BlockState,
    ctx: &Finish,
) -> Drift {
    let Finish {
        cross_in,
        cross_in_start,
        shares,
        ..
    } = *ctx;
    let (s0, s1) = (
        cross_in_start[p0] as usize,
        cross_in_start[p0 + f.len()] as usize,
    );
    if s0 < s1 {
        for o in 0..f.len() {
            let (s, e) = (
                cross_in_start[p0 + o] as usize,
                cross_in_start[p0 + o + 1] as usize,
            );
            if s < e {
                let (mut fc, mut tc) = (Vector::ZERO, Vector::ZERO);
                for &k in &cross_in[s..e] {
                    let sh = &shares[k as usize];
                    fc -= sh.f;
                    if FR {
                        tc -= sh.q;
                    }
                }
                f[o] += fc;
                if FR {
                    t[o] += tc;
                }
            }
        }
    }
    if !ctx.kick {
        return Drift::default();
    }
    let n = f.len();
    let chunk = Chunk {
        x,
        v,
        u,
        w,
        f,
        t,
        im: &ctx.inv_mass[p0..p0 + n],
        ii: &ctx.inv_inertia[p0..p0 + n],
    };
    // The opening kick follows the closing one in the same pass.
    kick_drift(
        FR,
        ctx.next_bx.is_some(),
        chunk,
        ctx.dt,
        ctx.next_bx,
        ctx.wide,
    )
}

/// The slices of one chunk of particles that a kick and drift update
/// (position, velocity, non-affine drift, spin) and read (force, torque,
/// inverse mass and inertia).
struct Chunk<'a> {
    x: &'a mut [Vector],
    v: &'a mut [Vector],
    u: &'a mut [Vector],
    w: &'a mut [Vector],
    f: &'a [Vector],
    t: &'a [Vector],
    im: &'a [Real],
    ii: &'a [Real],
}

/// For each particle of a chunk: a half kick (v += f dt / 2m and, with
/// friction, w += t dt / 2I), a second one if `twice`, then with `bx` the
/// drift (`drift_one`), whose result it returns (`Drift::default()` without
/// one). Zipped loops, so no bounds checks. With `wide`, eight particles at
/// a time (`avx512::kick_drift8`, the same operations per particle).
#[inline(always)]
fn kick_drift(
    friction: bool,
    twice: bool,
    c: Chunk,
    dt: Real,
    bx: Option<&ShearBox>,
    wide: bool,
) -> Drift {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` only when `Kernel::Avx512` is in use, i.e. the CPU
        // has AVX-512F/VL.
        return unsafe { avx512::kick_drift8(friction, twice, c, dt, bx) };
    }
    let _ = wide;
    kick_drift_scalar(friction, twice, c, dt, bx)
}

/// `kick_drift` one particle at a time.
#[inline(always)]
fn kick_drift_scalar(
    friction: bool,
    twice: bool,
    Chunk {
        x,
        v,
        u,
        w,
        f,
        t,
        im,
        ii,
    }: Chunk,
    dt: Real,
    bx: Option<&ShearBox>,
) -> Drift {
    let half = 0.5 * dt;
    if friction {
        for ((w, t), &ii) in w.iter_mut().zip(t).zip(ii) {
            *w += *t * (half * ii);
            if twice {
                *w += *t * (half * ii);
            }
        }
    }
    let Some(bx) = bx else {
        for ((v, f), &im) in v.iter_mut().zip(f).zip(im) {
            *v += *f * (half * im);
            if twice {
                *v += *f * (half * im);
            }
        }
        return Drift::default();
    };
    let mut m2: Real = 0.0;
    for ((((x, v), u), f), &im) in x
        .iter_mut()
        .zip(v.iter_mut())
        .zip(u.iter_mut())
        .zip(f)
        .zip(im)
    {
        *v += *f * (half * im);
        if twice {
            *v += *f * (half * im);
        }
        // NaN-propagating max: a non-finite x or v makes u non-finite.
        let d2 = drift_one(x, v, u, bx, dt);
        m2 = if d2 > m2 || d2.is_nan() { d2 } else { m2 };
    }
    Drift {
        max_u2: m2,
        non_finite: m2.is_nan() || m2.is_infinite(),
    }
}

/// Drift one particle by `v dt`, accumulate its non-affine displacement and
/// wrap it into the box; returns |u|^2 (non-finite if x or v is).
#[inline(always)]
fn drift_one(x: &mut Vector, v: &mut Vector, u: &mut Vector, bx: &ShearBox, dt: Real) -> Real {
    let step = *v * dt;
    // Non-affine part of this step's displacement, at the mid-step height.
    let zmid = x.z + 0.5 * step.z;
    let mut du = step;
    du.x -= bx.streaming_vx(zmid) * dt;
    *u += du;
    *x += step;
    bx.wrap(x, v);
    u.length_squared()
}

/// Half kick, drift, Lees-Edwards wrap. Only a step whose opening was not
/// fused into the previous step's force pass needs it (see
/// `Simulation::one_step`).
pub(crate) fn initial_integrate(
    p: &mut Particles,
    bx: &ShearBox,
    dt: Real,
    friction: bool,
    team: Option<&Team>,
    wide: bool,
) -> Drift {
    let (x, v, u, w) = (&mut p.x[..], &mut p.v[..], &mut p.drift[..], &mut p.w[..]);
    let (f, t, im, ii) = (&p.f[..], &p.torque[..], &p.inv_mass[..], &p.inv_inertia[..]);
    let Some(team) = team else {
        let all = Chunk {
            x,
            v,
            u,
            w,
            f,
            t,
            im,
            ii,
        };
        return kick_drift(friction, false, all, dt, Some(bx), wide);
    };
    // One phase: spins and translation of a chunk together.
    let b = chunk_bounds(x.len(), PARTICLE_CHUNK);
    let chunks: Vec<Chunk> = split_by(x, &b)
        .into_iter()
        .zip(split_by(v, &b))
        .zip(split_by(u, &b))
        .zip(split_by(w, &b))
        .zip(split_by_ref(f, &b))
        .zip(split_by_ref(t, &b))
        .zip(split_by_ref(im, &b))
        .zip(split_by_ref(ii, &b))
        .map(|(((((((x, v), u), w), f), t), im), ii)| Chunk {
            x,
            v,
            u,
            w,
            f,
            t,
            im,
            ii,
        })
        .collect();
    team.map(chunks, |c| {
        kick_drift(friction, false, c, dt, Some(bx), wide)
    })
    .into_iter()
    .fold(Drift::default(), Drift::merge)
}
