//! The force pass: contact forces of every touching pair, block by block.
//!
//! Determinism: the pass works on particle blocks fixed by the system
//! (`neighbor::block_bounds`), never by the thread count. Within a block the
//! pairs are summed in ascending pair order; forces from pairs that reach in
//! from earlier blocks are added afterwards, also in pair order (see
//! `block_forces`). Which thread runs which block never matters, so 1, 2 or N
//! threads give bitwise the same trajectory. Observation steps run the blocks
//! in order on one thread, so their sums are in one fixed order too.
//!
//! The pass has two phases. Phase 1 (`block_forces`, here) computes each
//! block's pair forces; phase 2 (`integrate::finish_blocks`) adds the
//! cross-block shares and, fused into the same sweep over the particles, does
//! the closing half kick and, inside one `run` call, the next step's opening
//! half kick and drift.

// Unchecked indexing in the scatter and the AVX2 build; see the SAFETY notes.
#![allow(unsafe_code)]

#[cfg(target_arch = "x86_64")]
mod avx512;
mod pairs;

use crate::config::ContactModel;
use crate::contact::{HertzShape, HookeShape, Material, Mono, Shape};
use crate::integrate::{finish_blocks, Drift};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::NeighborList;
use crate::observe::PairSums;
use crate::parallel::{ends_first, split_by, split_by_or_empty, Team};
use crate::particles::Particles;
use crate::simulation::Simulation;
use pairs::{at_mut, batch_forces, sweep, Bodies, Emitted, Row, Touch, SCRATCH};

/// Pick the monomorphised kernel once per call: contact shape x friction x
/// monodispersity, so the pair loop itself never branches on the model.
macro_rules! with_law {
    ($model:expr, $friction:expr, $mono:expr, $go:ident) => {
        match ($model, $friction, $mono) {
            (ContactModel::Hooke, true, true) => $go!(HookeShape, true, true),
            (ContactModel::Hooke, true, false) => $go!(HookeShape, true, false),
            (ContactModel::Hooke, false, true) => $go!(HookeShape, false, true),
            (ContactModel::Hooke, false, false) => $go!(HookeShape, false, false),
            (ContactModel::Hertz, true, true) => $go!(HertzShape, true, true),
            (ContactModel::Hertz, true, false) => $go!(HertzShape, true, false),
            (ContactModel::Hertz, false, true) => $go!(HertzShape, false, true),
            (ContactModel::Hertz, false, false) => $go!(HertzShape, false, false),
        }
    };
}

/// Which build of the contact kernel runs. Every choice gives bitwise the
/// same trajectory (the lanes do the scalar IEEE operations); they differ in
/// speed only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Baseline x86-64 / any target: two-wide SSE2 or scalar.
    Portable,
    /// Four-wide AVX2 (x86-64 with AVX2 and FMA, detected at run time).
    Avx2,
    /// Eight-wide AVX-512 (x86-64 with AVX-512F/VL, AVX2, FMA and BMI2,
    /// detected at run time): eight pairs per batch, explicit intrinsics,
    /// the sweep and the scatter vectorised too.
    Avx512,
}

impl Kernel {
    /// The widest kernel this CPU runs (AVX-512 measured 1.2x faster than
    /// AVX2 on the standard scene; see docs/performance.md).
    pub fn best() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.available())
            .unwrap_or(Kernel::Portable)
    }

    /// Can this CPU run this build?
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma");
            match self {
                Kernel::Portable => true,
                Kernel::Avx2 => avx2,
                Kernel::Avx512 => {
                    avx2 && is_x86_feature_detected!("bmi2")
                        && is_x86_feature_detected!("avx512f")
                        && is_x86_feature_detected!("avx512vl")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Kernel::Portable
        }
    }
}

/// Call `block_forces` in the build `kernel` names (checked available by
/// `set_kernel`/`best`).
macro_rules! run_block {
    ($s:ty, $fr:expr, $mo:expr, $obs:expr, $kernel:expr, $($arg:expr),* $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        {
            match $kernel {
                // SAFETY: AVX2 and FMA were detected at run time.
                Kernel::Avx2 => unsafe { block_forces_avx2::<$s, $fr, $mo, $obs>($($arg),*) },
                // SAFETY: AVX-512F/VL (and AVX2, FMA) were detected at run time.
                Kernel::Avx512 => unsafe {
                    block_forces_avx512::<$s, $fr, $mo, $obs>($($arg),*)
                },
                Kernel::Portable => block_forces::<$s, $fr, $mo, $obs, false>($($arg),*),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $kernel;
            block_forces::<$s, $fr, $mo, $obs, false>($($arg),*)
        }
    }};
}

impl Simulation {
    /// The force pass (see `forces_blocks`) in the build for this run's
    /// contact law, friction and monodispersity.
    pub(crate) fn force_pass<const OBS: bool>(
        &mut self,
        team: Option<&Team>,
        sums: &mut PairSums,
        next_bx: Option<&ShearBox>,
        kick: bool,
    ) -> (Real, Option<Drift>) {
        let (model, friction, mono) = (
            self.material.model,
            self.config.frictional(),
            self.mono.is_some(),
        );
        macro_rules! go {
            ($s:ty, $fr:literal, $mo:literal) => {
                forces_blocks::<$s, $fr, $mo, OBS>(self, team, sums, next_bx, kick)
            };
        }
        with_law!(model, friction, mono, go)
    }
}

/// The force pass, block by block: phase 1 (`block_forces`) and phase 2
/// (`integrate::finish_blocks`, which with `kick` also does the closing half
/// kick), each phase on the team when one is given. On observation steps
/// (`OBS`, always serial) also the pair sums. With `next_bx`, a clean step
/// (no overlap beyond the threshold) also opens the next step and returns
/// its drift. Returns the largest overlap excess too. With `kick` false,
/// forces only (the state stays where it is).
fn forces_blocks<S: Shape, const FR: bool, const MO: bool, const OBS: bool>(
    sim: &mut Simulation,
    team: Option<&Team>,
    sums: &mut PairSums,
    next_bx: Option<&ShearBox>,
    kick: bool,
) -> (Real, Option<Drift>) {
    let Simulation {
        material: mat,
        particles: p,
        bx,
        nlist: nl,
        shares,
        mono,
        kernel,
        ..
    } = sim;
    let (mat, bx, kernel) = (&*mat, &*bx, *kernel);
    let mono = &mono.unwrap_or_default();
    assert_indexable(p, nl);
    let team = team.filter(|_| !OBS);
    shares.resize(nl.pj.len(), Share::default());
    let blocks = &nl.blocks;
    assert!(
        blocks.first() == Some(&0) && blocks.last() == Some(&p.len()),
        "neighbour list blocks out of step"
    );
    let kb: Vec<usize> = blocks.iter().map(|&i| nl.row_start[i] as usize).collect();
    let nan_max = |a: Real, b: Real| {
        if a.is_nan() || b.is_nan() {
            Real::NAN
        } else {
            a.max(b)
        }
    };

    let max_ov = {
        let b = Bodies {
            x: &p.x,
            v: &p.v,
            w: &p.w,
            radius: &p.radius,
            mass: &p.mass,
        };
        let (pi, pj, cross, cs) = (&nl.pi, &nl.pj, &nl.cross, &nl.cross_start);
        let hists = split_by_or_empty(FR, &mut nl.history[..], &kb);
        let torques = split_by_or_empty(FR, &mut p.torque[..], blocks);
        let tasks = ends_first(
            split_by(&mut p.f[..], blocks)
                .into_iter()
                .zip(torques)
                .zip(hists)
                .zip(split_by(&mut shares[..], &kb))
                .map(|(((f, torque), hist), shares)| BlockOut {
                    f,
                    torque,
                    hist,
                    shares,
                })
                .enumerate()
                .collect(),
        );
        let one = |(blk, out): (usize, BlockOut), sums: &mut PairSums| {
            let (k0, k1) = (kb[blk], kb[blk + 1]);
            let cr = &cross[cs[blk] as usize..cs[blk + 1] as usize];
            let inp = BlockIn {
                mat,
                mono,
                b,
                bx,
                p0: blocks[blk],
                pi: &pi[k0..k1],
                pj: &pj[k0..k1],
                cross: cr,
                k0,
            };
            SCRATCH.with_borrow_mut(|scratch| {
                run_block!(S, FR, MO, OBS, kernel, inp, out, sums, scratch)
            })
        };
        match team {
            Some(team) => team
                .map(tasks, |task| one(task, &mut PairSums::default()))
                .into_iter()
                .fold(Real::NEG_INFINITY, nan_max),
            None => tasks
                .into_iter()
                .map(|task| one(task, sums))
                .fold(Real::NEG_INFINITY, nan_max),
        }
    };

    // Open the next step only after a clean one (an overlap error must leave
    // the state at this step's end).
    let next_bx = next_bx.filter(|_| kick && !(max_ov.is_nan() || max_ov > 0.0));
    let opened = finish_blocks::<FR>(
        team,
        p,
        nl,
        shares,
        mat.dt,
        kick,
        next_bx,
        kernel == Kernel::Avx512,
    );
    (max_ov, opened)
}

/// What a cross pair (i, j) leaves for particle j's block: the force on j is
/// `-f`, the torque `-q` (q = c (r_j - delta/2), as the scatter forms it).
/// Open pairs hold zeros.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Share {
    pub(crate) f: Vector,
    pub(crate) q: Vector,
}

/// Phase 1 of the force pass for one particle block (see `BlockIn`,
/// `BlockOut`): forces of the touching pairs in ascending pair order. A pair
/// inside the block is scattered to both particles; a cross pair leaves its
/// partner's share.
/// Particle j thus ends with f_j = (in-block incoming forces, then its own
/// row's sum, in ascending pair order) + (cross-block incoming, ascending,
/// added in phase 2): an association fixed by the blocks, which depend on
/// the system only, so every thread count rounds the same way.
/// Returns the largest delta - max_overlap (r_i + r_j) over touching pairs.
/// `WIDE`: eight pairs per batch (`avx512::batch_forces8`); only in
/// `block_forces_avx512`.
#[inline(always)]
fn block_forces<S: Shape, const FR: bool, const MO: bool, const OBS: bool, const WIDE: bool>(
    inp: BlockIn,
    out: BlockOut,
    sums: &mut PairSums,
    scratch: &mut Vec<Touch>,
) -> Real {
    let BlockIn {
        mat,
        mono,
        b,
        p0,
        pi,
        pj,
        cross,
        k0,
        ..
    } = inp;
    let BlockOut {
        f,
        torque,
        hist,
        shares,
    } = out;
    let p1 = p0 + f.len();
    // What the unchecked accesses below rely on (rows ascend in i).
    assert!(pi.len() == pj.len() && shares.len() == pi.len() && (!FR || hist.len() == pi.len()));
    assert!(!FR || torque.len() == f.len());
    assert!(
        pi.first().is_none_or(|&i| i as usize >= p0)
            && pi.last().is_none_or(|&i| (i as usize) < p1)
    );
    f.fill(Vector::ZERO);
    if FR {
        torque.fill(Vector::ZERO);
    }
    for &k in cross {
        shares[k as usize - k0] = Share::default();
    }
    let kt_lost = if mat.model == ContactModel::Hooke {
        mat.kt
    } else {
        0.0
    };
    #[cfg(target_arch = "x86_64")]
    let (m, lost) = if WIDE && !OBS {
        // SAFETY: WIDE only in `block_forces_avx512` (AVX-512F/VL, BMI2).
        (
            // SAFETY: `seps()` is this thread's and nothing else holds it.
            unsafe { avx512::sweep8::<FR, MO>(inp, hist, scratch, &mut *avx512::seps()) },
            0.0,
        )
    } else {
        sweep::<FR, MO, OBS>(inp, hist, kt_lost, scratch)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let (m, lost) = sweep::<FR, MO, OBS>(inp, hist, kt_lost, scratch);
    if OBS {
        sums.lost_energy += lost;
    }
    // Pairs come in row order (ascending i): particle i's own-row sum stays in
    // registers and is added once at the end of its row.
    macro_rules! scatter {
        ($row:ty) => {
            Scatter::<$row, FR, MO, OBS> {
                f,
                torque,
                shares,
                p0,
                p1,
                sums,
                radius: b.radius,
                mono,
                row: usize::MAX,
                fi: <$row as Row>::zero(),
                ti: <$row as Row>::zero(),
            }
        };
    }
    // A NaN force (coincident centres) turns the velocities NaN, which the
    // next integration step reports as Unstable.
    #[cfg(target_arch = "x86_64")]
    if WIDE {
        let mut sc = scatter!(avx512::W3);
        // SAFETY: WIDE only in `block_forces_avx512` (AVX-512F/VL present).
        // Outside observation the sweep left the touching pairs' separations.
        // (And `seps()` as above: the sweep's borrow has ended.)
        let max_ov = unsafe {
            let seps = (!OBS).then(|| &*avx512::seps());
            avx512::batch_forces8::<S, FR, MO, _>(inp, hist, &scratch[..m], seps, |o, i, j, e| {
                sc.emit(o, i, j, e)
            })
        };
        sc.finish();
        return max_ov;
    }
    let mut sc = scatter!(Vector);
    let max_ov =
        batch_forces::<S, FR, MO, _>(inp, hist, &scratch[..m], |o, i, j, e| sc.emit(o, i, j, e));
    sc.finish();
    max_ov
}

/// The scatter of one block's pair forces (see `block_forces`): each pair's
/// force and torques to its two particles, or the partner's share for a
/// cross pair, and with `OBS` the pair sums. `R` is how a pair's 3-vectors
/// arrive (`Vector`, or a 256-bit row in the AVX-512 build); the operations
/// per component are the same.
struct Scatter<'a, 'b, R, const FR: bool, const MO: bool, const OBS: bool> {
    f: &'a mut [Vector],
    torque: &'a mut [Vector],
    shares: &'a mut [Share],
    p0: usize,
    p1: usize,
    sums: &'b mut PairSums,
    radius: &'a [Real],
    mono: &'a Mono,
    /// The row (particle i) being summed, and its force and torque so far.
    row: usize,
    fi: R,
    ti: R,
}

impl<R: Row, const FR: bool, const MO: bool, const OBS: bool> Scatter<'_, '_, R, FR, MO, OBS> {
    #[inline(always)]
    fn emit(&mut self, o: usize, i: usize, j: usize, e: &Emitted<R>) {
        let p0 = self.p0;
        // SAFETY: p0 <= i <= j (asserted in `block_forces`, pj > pi),
        // in-block j < p1, o < pi.len() == shares.len(); `row` is only used
        // once set from an i.
        unsafe {
            if i != self.row {
                if self.row != usize::MAX {
                    self.fi.add_to(at_mut(self.f, self.row - p0));
                    if FR {
                        self.ti.add_to(at_mut(self.torque, self.row - p0));
                    }
                }
                self.row = i;
                self.fi = R::zero();
                self.ti = R::zero();
            }
            self.fi = self.fi.add(e.f);
            if FR {
                self.ti = self.ti.sub(e.qi);
            }
            if j < self.p1 {
                e.f.sub_from(at_mut(self.f, j - p0));
                if FR {
                    e.qj.sub_from(at_mut(self.torque, j - p0));
                }
            } else {
                // In place (a Share built on the stack cost two failed store
                // forwards); without friction q stays the zero set above.
                let sh = at_mut(self.shares, o);
                e.f.store_to(&mut sh.f);
                if FR {
                    e.qj.store_to(&mut sh.q);
                }
            }
        }
        if OBS {
            let radsum = if MO {
                2.0 * self.mono.r
            } else {
                self.radius[i] + self.radius[j]
            };
            let ov = e.delta / radsum;
            let sums = &mut *self.sums;
            sums.add_virial(e.d, e.f.vector());
            sums.n_contacts += 1;
            sums.sum_overlap += ov;
            sums.max_overlap = sums.max_overlap.max(ov);
            sums.dashpot_power += e.dashpot_power;
            sums.lost_energy += e.slip_loss;
        }
    }

    /// Add the last row's sums.
    #[inline(always)]
    fn finish(self) {
        if self.row != usize::MAX {
            let k = self.row - self.p0;
            self.fi.add_to(&mut self.f[k]);
            if FR {
                self.ti.add_to(&mut self.torque[k]);
            }
        }
    }
}

/// `block_forces` (sweep and contact kernel) compiled for AVX2: four f64
/// lanes per instruction.
/// SAFETY: the CPU must support AVX2 and FMA (`Kernel::best`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn block_forces_avx2<S: Shape, const FR: bool, const MO: bool, const OBS: bool>(
    inp: BlockIn,
    out: BlockOut,
    sums: &mut PairSums,
    scratch: &mut Vec<Touch>,
) -> Real {
    block_forces::<S, FR, MO, OBS, false>(inp, out, sums, scratch)
}

/// `block_forces` with the eight-lane AVX-512 batch loop.
/// SAFETY: the CPU must support AVX-512F/VL, AVX2, FMA and BMI2
/// (`Kernel::available`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi2,avx512f,avx512vl")]
unsafe fn block_forces_avx512<S: Shape, const FR: bool, const MO: bool, const OBS: bool>(
    inp: BlockIn,
    out: BlockOut,
    sums: &mut PairSums,
    scratch: &mut Vec<Touch>,
) -> Real {
    block_forces::<S, FR, MO, OBS, true>(inp, out, sums, scratch)
}

/// What one block's force pass reads: the material, the bodies and box, the
/// block's first particle `p0`, its rows of pairs (which start at pair `k0`)
/// and its cross pairs.
#[derive(Clone, Copy)]
struct BlockIn<'a> {
    mat: &'a Material,
    mono: &'a Mono,
    b: Bodies<'a>,
    bx: &'a ShearBox,
    p0: usize,
    pi: &'a [u32],
    pj: &'a [u32],
    cross: &'a [u32],
    k0: usize,
}

/// What it writes: the block's forces and torques, and its pairs' histories
/// and partner shares.
struct BlockOut<'a> {
    f: &'a mut [Vector],
    torque: &'a mut [Vector],
    hist: &'a mut [Vector],
    shares: &'a mut [Share],
}

/// Reduced mass and radius when every sphere is the same.
pub(crate) fn mono_of(p: &Particles) -> Option<Mono> {
    let (r0, m0) = (*p.radius.first()?, *p.mass.first()?);
    let same = p.radius.iter().all(|&r| r == r0) && p.mass.iter().all(|&m| m == m0);
    // Same expressions as the general path, so the two agree to the last bit.
    let (msum, radsum) = (m0 + m0, r0 + r0);
    let inv = 1.0 / (msum * radsum);
    same.then_some(Mono {
        meff: m0 * m0 * radsum * inv,
        reff: r0 * r0 * msum * inv,
        r: r0,
        m: m0,
    })
}

/// Checks once per pass what the unchecked reads below rely on: every
/// per-particle array has length n and every pair index is below n.
fn assert_indexable(p: &Particles, nl: &NeighborList) {
    let n = p.len();
    assert!(
        p.v.len() == n
            && p.w.len() == n
            && p.radius.len() == n
            && p.mass.len() == n
            && p.f.len() == n
            && p.torque.len() == n,
        "particle arrays out of step"
    );
    assert!(
        nl.pi.len() == nl.pj.len() && (nl.history.is_empty() || nl.history.len() == nl.pj.len())
    );
    assert!(
        nl.max_index() < n || nl.pj.is_empty(),
        "neighbour list refers to a particle that does not exist"
    );
}

#[cfg(test)]
mod tests {
    use super::Kernel;
    use crate::{ContactModel, SimConfig, Simulation};

    /// Every build this CPU runs (portable, AVX2, AVX-512) gives the same
    /// trajectory bits and observations, frictional and frictionless, mono-
    /// and polydisperse, Hooke and Hertz, with gamma_t. (The test binary's
    /// builds that the CPU lacks are refused by `set_kernel`.)
    #[test]
    fn every_kernel_build_gives_the_same_trajectory() {
        for (mu, poly, contact, gamma_t) in [
            (0.5, 0.0, ContactModel::Hooke, 0.0),
            (0.0, 0.2, ContactModel::Hooke, 0.0),
            (0.3, 0.2, ContactModel::Hertz, 0.0),
            (1.0, 0.1, ContactModel::Hertz, 0.2),
        ] {
            let cfg = SimConfig {
                n: 1000,
                phi: 0.62,
                mu,
                polydispersity: poly,
                contact,
                gamma_t,
                shear_rate: 5e-3,
                sample_interval: 29,
                seed: 11,
                ..SimConfig::default()
            };
            let run = |k: Kernel| {
                let mut sim = Simulation::new(cfg.clone()).unwrap();
                if sim.set_kernel(k).is_err() {
                    assert!(!k.available());
                    return None;
                }
                sim.run(600).unwrap();
                let p: Vec<u64> = sim.samples().iter().map(|s| s.p.to_bits()).collect();
                Some((sim.state_hash(), p))
            };
            let portable = run(Kernel::Portable).unwrap();
            for k in [Kernel::Avx2, Kernel::Avx512] {
                if let Some(r) = run(k) {
                    assert_eq!(
                        portable, r,
                        "{k:?} differs (mu {mu}, poly {poly}, {contact:?})"
                    );
                } else {
                    eprintln!("{k:?} skipped: not on this CPU");
                }
            }
        }
    }
}
