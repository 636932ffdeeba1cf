//! The `Simulation` facade and the step sequence.
//!
//! `Simulation` owns the whole state: the particles, the sheared box, the
//! neighbour list (with the tangential contact histories), the step counters
//! and the samples, plus the thread pool, the stage timers and the force
//! pass's cross-block shares. Its constructors build a state and check it;
//! `run` advances it. One step (`one_step`) is, in order: the opening half
//! kick and drift (`integrate`), a neighbour rebuild when the list may have
//! gone stale (`neighbor`), the force pass with the closing half kick
//! (`forces`), and on sampling steps the observables (`observe`). Within one
//! `run` call a step's force pass usually does the next step's opening too.
//! `diagnostics` looks at a state from outside the step; `build` makes one.

use crate::config::SimConfig;
use crate::contact::{Material, Mono};
use crate::error::{DemError, Result};
use crate::forces::{Kernel, Share};
use crate::integrate::{initial_integrate, Drift};
use crate::lees_edwards::ShearBox;
use crate::math::Real;
use crate::neighbor::NeighborList;
use crate::observe::{PairSums, Sample};
use crate::parallel::Team;
use crate::particles::Particles;
use std::time::{Duration, Instant};

mod build;

pub(crate) use build::{check_given_box, Restored};
pub use build::{GivenState, StateExtras};

/// The stages of one step, as [`StageTimes`] counts them. The kicks and the
/// drift mostly run inside the force pass (its second phase sweeps each
/// block's particles once for the cross-block forces, the closing half kick
/// and the next step's opening), so their time is counted under `Forces`,
/// not clocked apart inside that sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// The rebuild check and, when due, the neighbour-list rebuild.
    Neighbors,
    /// The force pass with the closing half kick, the next step's opening
    /// half kick and drift where they are fused into it, and the overlap check.
    Forces,
    /// The opening half kick and drift where they are not fused into the
    /// previous step's force pass: the first step of each `run` call and the
    /// step after a sample.
    Integrate,
    /// The observables of a sampling step.
    Observe,
}

/// Wall time per [`Stage`], summed over every step run so far.
#[derive(Clone, Debug, Default)]
pub struct StageTimes {
    pub neighbors: Duration,
    pub forces: Duration,
    pub integrate: Duration,
    pub observe: Duration,
}

impl StageTimes {
    fn add(&mut self, s: Stage, d: Duration) {
        match s {
            Stage::Neighbors => self.neighbors += d,
            Stage::Forces => self.forces += d,
            Stage::Integrate => self.integrate += d,
            Stage::Observe => self.observe += d,
        }
    }
}

pub struct Simulation {
    pub(crate) config: SimConfig,
    pub(crate) material: Material,
    pub(crate) particles: Particles,
    pub(crate) bx: ShearBox,
    pub(crate) nlist: NeighborList,
    pub(crate) step: u64,
    pub(crate) time: Real,
    pub(crate) strain: Real,
    pub(crate) samples: Vec<Sample>,
    pub(crate) timers: StageTimes,
    pub(crate) pool: Option<rayon::ThreadPool>,
    /// 2 r_max + skin (radii never change during a run).
    pub(crate) reach: Real,
    /// Partner shares of the cross-block pairs, kept between steps.
    pub(crate) shares: Vec<Share>,
    /// Set when all spheres are equal (the kernel then uses constants).
    pub(crate) mono: Option<Mono>,
    pub(crate) kernel: Kernel,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("n", &self.particles.len())
            .field("step", &self.step)
            .finish()
    }
}

/// Largest step count a run may reach: 2^53, beyond which a step count (and
/// the strain and time computed from it) is no longer exact in floating point.
pub const MAX_STEPS: Real = 9_007_199_254_740_992.0;

impl Simulation {
    // ----- accessors -------------------------------------------------------

    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    pub fn material(&self) -> &Material {
        &self.material
    }
    pub fn particles(&self) -> &Particles {
        &self.particles
    }
    pub fn shear_box(&self) -> &ShearBox {
        &self.bx
    }
    pub fn neighbor_list(&self) -> &NeighborList {
        &self.nlist
    }
    pub fn step_count(&self) -> u64 {
        self.step
    }
    pub fn time(&self) -> Real {
        self.time
    }
    pub fn strain(&self) -> Real {
        self.strain
    }
    pub fn dt(&self) -> Real {
        self.material.dt
    }
    pub fn collision_time(&self) -> Real {
        self.material.t_c
    }
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }
    pub fn take_samples(&mut self) -> Vec<Sample> {
        std::mem::take(&mut self.samples)
    }
    /// The contact-kernel build in use (see [`Kernel`]).
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }
    /// Choose the kernel build; refused if this CPU cannot run it. Changes the
    /// speed only, never the trajectory.
    pub fn set_kernel(&mut self, k: Kernel) -> Result<()> {
        if !k.available() {
            return Err(DemError::param(
                "kernel",
                format!("{k:?}"),
                "not supported by this CPU",
            ));
        }
        self.kernel = k;
        Ok(())
    }
    pub fn stage_times(&self) -> &StageTimes {
        &self.timers
    }
    pub fn volume_fraction(&self) -> Real {
        let v: Real = self
            .particles
            .radius
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum();
        v / self.bx.volume()
    }

    /// Change the imposed shear rate from the next step on (the streaming
    /// profile is not reset; the flow relaxes to the new rate).
    pub fn set_shear_rate(&mut self, rate: Real) -> Result<()> {
        if !rate.is_finite() {
            return Err(DemError::param("shear_rate", rate, "must be finite"));
        }
        self.config.shear_rate = rate;
        self.bx.rate = rate;
        Ok(())
    }

    // ----- stepping --------------------------------------------------------

    /// Number of steps that shear the box by `strain` at the current rate.
    pub fn steps_for_strain(&self, strain: Real) -> Result<u64> {
        if !(strain.is_finite() && strain >= 0.0) {
            return Err(DemError::param("strain", strain, "must be finite and >= 0"));
        }
        if self.config.shear_rate == 0.0 {
            return Err(DemError::param(
                "shear_rate",
                0.0,
                "cannot advance by strain at zero shear rate",
            ));
        }
        let per_strain = self.config.shear_rate.abs() * self.material.dt;
        let steps = (strain / per_strain).round();
        if steps.is_nan() || steps > MAX_STEPS {
            // Blame the rate when not even one unit of strain can be counted.
            return Err(if per_strain * MAX_STEPS < 1.0 {
                DemError::param(
                    "shear_rate",
                    self.config.shear_rate,
                    format!("too slow to shear: a unit of strain takes {:.3e} steps, more than 2^53 can count", 1.0 / per_strain),
                )
            } else {
                DemError::param(
                    "strain",
                    strain,
                    format!("needs {steps:.3e} steps, more than 2^53 can count"),
                )
            });
        }
        Ok(steps as u64)
    }

    /// Advance `nsteps` velocity-Verlet steps. On `Unstable` the state is left
    /// where the failure was found and the samples taken so far are kept; the
    /// error names the step that failed: one past `step_count()` when it
    /// failed inside (a non-finite drift, an overlap past the limit), equal to
    /// it when the completed step's stress came out non-finite.
    pub fn run(&mut self, nsteps: u64) -> Result<()> {
        match self.pool.take() {
            Some(pool) => {
                // The pool's workers spin in the team for the whole call.
                let r = Team::with(&pool, |team| self.run_steps(nsteps, team));
                self.pool = Some(pool);
                r
            }
            None => self.run_steps(nsteps, &Team::solo()),
        }
    }

    fn run_steps(&mut self, nsteps: u64, team: &Team) -> Result<()> {
        let mut opened = None;
        for s in 0..nsteps {
            opened = self.one_step(team, opened, s + 1 < nsteps)?;
        }
        Ok(())
    }

    /// One velocity-Verlet step. `opened` is this step's opening half kick and
    /// drift if the previous step already did them (see below). With
    /// `open_next`, a step that ends cleanly and takes no sample does the next
    /// step's opening half kick and drift in the same pass as its own closing
    /// kick, and returns their result: per particle the same operations in the
    /// same order as two passes, so the same bits, with one pass (and, in
    /// parallel, one phase) fewer. Never across `run` calls, so the state
    /// between calls is always at a step's end.
    fn one_step(
        &mut self,
        team: &Team,
        opened: Option<Drift>,
        open_next: bool,
    ) -> Result<Option<Drift>> {
        let dt = self.material.dt;
        let observe = (self.step + 1).is_multiple_of(self.config.sample_interval);
        // The rebuild takes the team of any size (one thread means one);
        // the force and integration passes go parallel only for two or more.
        let rebuild_team = Some(team);
        let team = Some(team).filter(|t| t.size() > 1);
        let friction = self.config.frictional();

        // 1. Opening half kick and drift, unless the last force pass did them.
        let t0 = Instant::now();
        let drift = match opened {
            Some(done) => done,
            None => {
                self.bx.advance(dt);
                initial_integrate(
                    &mut self.particles,
                    &self.bx,
                    dt,
                    friction,
                    team,
                    self.kernel == Kernel::Avx512,
                )
            }
        };
        if drift.non_finite {
            return Err(DemError::Unstable {
                step: self.step + 1,
                cause: "non-finite position or velocity".into(),
            });
        }
        let t1 = Instant::now();
        self.timers.add(Stage::Integrate, t1 - t0);

        // 2. A new neighbour list when the old one may have missed a pair.
        let t_new = self.time + dt;
        if self
            .nlist
            .needs_rebuild(drift.max_u2.sqrt(), self.bx.rate, self.reach, t_new)
        {
            let (p, bx) = (&mut self.particles, &self.bx);
            self.nlist
                .rebuild_with(p, bx, t_new, friction, rebuild_team);
        }
        let t2 = Instant::now();
        self.timers.add(Stage::Neighbors, t2 - t1);

        // 3. Forces and the closing half kick; on a step that takes no sample
        // also the next step's opening (it then needs the next step's box).
        let mut sums = PairSums::default();
        let next_bx = (open_next && !observe).then(|| {
            let mut b = self.bx.clone();
            b.advance(dt);
            b
        });
        // Sampling steps run serially (the pair sums accumulate in pair
        // order) and end at the step's end.
        let (max_ov, next) = if observe {
            self.force_pass::<true>(None, &mut sums, None, true)
        } else {
            self.force_pass::<false>(team, &mut sums, next_bx.as_ref(), true)
        };
        self.check_overlap(max_ov, self.step + 1)?;
        if next.is_some() {
            self.bx = next_bx.expect("opened with the next box");
        }
        self.step += 1;
        self.time = self.step as Real * dt;
        self.strain += self.bx.rate * dt;
        let t3 = Instant::now();
        self.timers.add(Stage::Forces, t3 - t2);

        // 4. The observables, on sampling steps.
        if observe {
            let s = self.observe(&sums);
            if !(s.p.is_finite() && s.tau.is_finite()) {
                return Err(DemError::Unstable {
                    step: self.step,
                    cause: "non-finite stress".into(),
                });
            }
            self.samples.push(s);
            self.timers.add(Stage::Observe, t3.elapsed());
        }
        Ok(next)
    }

    /// `excess` is the largest delta - max_overlap (r_i + r_j) over touching
    /// pairs (the kernels track it without a division per contact). `step` is
    /// the one to name: inside a step, before its count, the one being taken
    /// (as for a non-finite drift); for a state handed in, its own.
    pub(crate) fn check_overlap(&self, excess: Real, step: u64) -> Result<()> {
        if excess.is_nan() {
            return Err(DemError::Unstable {
                step,
                cause: "non-finite overlap".into(),
            });
        }
        if excess > 0.0 {
            let p = &self.particles;
            let worst = self
                .contacts()
                .iter()
                .map(|c| c.delta / (p.radius[c.i as usize] + p.radius[c.j as usize]))
                .fold(0.0, Real::max);
            return Err(DemError::Unstable {
                step,
                cause: format!(
                    "overlap delta/d = {worst:.4} exceeds max_overlap = {}",
                    self.config.max_overlap
                ),
            });
        }
        Ok(())
    }
}
