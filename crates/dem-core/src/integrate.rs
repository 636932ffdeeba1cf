//! Velocity-Verlet integration: half kicks, drift with the Lees-Edwards wrap,
//! and phase 2 of the force pass, where each block adds its cross-block
//! force shares and then kicks (and, fused, opens the next step) in the same
//! sweep over its particles.

use crate::forces::Share;
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::{NeighborList, PARTICLE_CHUNK};
use crate::parallel::{chunk_bounds, ends_first, split_by, split_by_or_empty, split_by_ref, Team};
use crate::particles::Particles;

/// Phase 2 of the force pass, block by block (`block_finish`), on the team
/// when one is given: cross-block shares, then with `kick` the closing half
/// kick and, with `next_bx`, the next step's opening half kick and drift,
/// whose result it returns.
pub(crate) fn finish_blocks<const FR: bool>(
    team: Option<&Team>,
    p: &mut Particles,
    nl: &NeighborList,
    shares: &[Share],
    dt: Real,
    kick: bool,
    next_bx: Option<&ShearBox>,
) -> Option<(Real, bool)> {
    let blocks = &nl.blocks;
    let (im, ii) = (&p.inv_mass[..], &p.inv_inertia[..]);
    let cin = (&nl.cross_in[..], &nl.cross_in_start[..]);
    let sh = shares;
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
    let finish =
        |(blk, st)| block_finish::<FR>(blocks[blk], st, (im, ii), cin, sh, dt, kick, next_bx);
    let opened: Vec<(Real, bool)> = match team {
        Some(team) => team.map(chunks, finish),
        None => chunks.into_iter().map(finish).collect(),
    };
    next_bx.map(|_| opened.into_iter().fold((0.0, false), merge_drift))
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

/// Phase 2 for the block starting at `p0` (slices of its particles): each
/// particle adds its cross-block shares, then (with `kick`) gets the closing half kick
/// (the expression of `final_integrate`) and, with `next_bx`, the next
/// step's opening half kick and drift (as `initial_integrate`). Returns
/// (max |u|^2, non-finite seen) of the drift, as `initial_integrate`.
#[allow(clippy::too_many_arguments)]
fn block_finish<const FR: bool>(
    p0: usize,
    BlockState { f, t, v, w, x, u }: BlockState,
    (im, ii): (&[Real], &[Real]),
    (cross_in, cross_in_start): (&[u32], &[u32]),
    shares: &[Share],
    dt: Real,
    kick: bool,
    next_bx: Option<&ShearBox>,
) -> (Real, bool) {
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
    if !kick {
        return (0.0, false);
    }
    let (im, ii) = (&im[p0..p0 + f.len()], &ii[p0..p0 + f.len()]);
    // The opening kick follows the closing one in the same pass.
    kick_drift(
        FR,
        next_bx.is_some(),
        (x, v, u, w),
        (f, t, im, ii),
        dt,
        next_bx,
    )
}

/// For each particle of a chunk: a half kick (v += f dt / 2m and, with
/// friction, w += t dt / 2I), a second one if `twice`, then with `bx` the
/// drift (`drift_one`). Returns (max |u|^2, non-finite seen) of the drift,
/// (0, false) without one. Zipped loops, so no bounds checks.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn kick_drift(
    friction: bool,
    twice: bool,
    (x, v, u, w): (&mut [Vector], &mut [Vector], &mut [Vector], &mut [Vector]),
    (f, t, im, ii): (&[Vector], &[Vector], &[Real], &[Real]),
    dt: Real,
    bx: Option<&ShearBox>,
) -> (Real, bool) {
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
        return (0.0, false);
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
    (m2, m2.is_nan() || m2.is_infinite())
}

/// Combine (max drift^2, non-finite seen) of two chunks; NaN wins.
fn merge_drift(a: (Real, bool), b: (Real, bool)) -> (Real, bool) {
    (if a.0 > b.0 || a.0.is_nan() { a.0 } else { b.0 }, a.1 | b.1)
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

/// Half kick, drift, Lees-Edwards wrap; returns (max |u|^2 of the non-affine
/// drift since the last rebuild, any non-finite value seen). Only a `run`
/// call's first step needs it: later steps open in `block_finish`.
pub(crate) fn initial_integrate(
    p: &mut Particles,
    bx: &ShearBox,
    dt: Real,
    friction: bool,
    team: Option<&Team>,
) -> (Real, bool) {
    let (x, v, u, w) = (&mut p.x[..], &mut p.v[..], &mut p.drift[..], &mut p.w[..]);
    let (f, im, torque, ii) = (&p.f[..], &p.inv_mass[..], &p.torque[..], &p.inv_inertia[..]);
    let Some(team) = team else {
        return kick_drift(
            friction,
            false,
            (x, v, u, w),
            (f, torque, im, ii),
            dt,
            Some(bx),
        );
    };
    // One phase: spins and translation of a chunk together.
    let b = chunk_bounds(x.len(), PARTICLE_CHUNK);
    let chunks: Vec<_> = split_by(x, &b)
        .into_iter()
        .zip(split_by(v, &b))
        .zip(split_by(u, &b))
        .zip(split_by(w, &b))
        .zip(split_by_ref(f, &b))
        .zip(split_by_ref(torque, &b))
        .zip(split_by_ref(im, &b))
        .zip(split_by_ref(ii, &b))
        .collect();
    team.map(chunks, |(((((((x, v), u), w), f), t), im), ii)| {
        kick_drift(friction, false, (x, v, u, w), (f, t, im, ii), dt, Some(bx))
    })
    .into_iter()
    .fold((0.0, false), merge_drift)
}
