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
//! `diagnostics` looks at a state from outside the step.

use crate::config::SimConfig;
use crate::contact::{Material, Mono};
use crate::error::{DemError, Result};
use crate::forces::{mono_of, Kernel, Share};
use crate::integrate::{initial_integrate, Drift};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::NeighborList;
use crate::observe::{PairSums, Sample};
use crate::parallel::Team;
use crate::particles::Particles;
use crate::prepare;
use std::time::{Duration, Instant};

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

/// What a checkpoint restores besides the particles and the box (whose
/// Lees-Edwards offset it has set).
pub(crate) struct Restored {
    pub(crate) step: u64,
    pub(crate) time: Real,
    pub(crate) strain: Real,
    /// Forces and torques of the last step, computed from half-step
    /// velocities: recomputing them would change the restarted run.
    pub(crate) force: Vec<Vector>,
    pub(crate) torque: Vec<Vector>,
    /// Nonzero tangential histories as (i, j, u).
    pub(crate) histories: Vec<(u32, u32, Vector)>,
    pub(crate) samples: Vec<Sample>,
}

/// Cells per direction needed for an unambiguous Lees-Edwards minimum image and
/// duplicate-free cell stencils.
const MIN_CELLS: Real = 3.0;

/// Largest step count a run may reach: 2^53, beyond which a step count (and
/// the strain and time computed from it) is no longer exact in floating point.
pub const MAX_STEPS: Real = 9_007_199_254_740_992.0;

/// The arrays of a state given by the caller (see [`Simulation::from_state_with`]).
#[derive(Clone, Copy, Debug)]
pub struct GivenState<'a> {
    pub box_lengths: Vector,
    pub positions: &'a [Vector],
    pub velocities: &'a [Vector],
    pub spins: &'a [Vector],
    pub diameters: &'a [Real],
}

/// What a state taken mid-shear carries besides the particles: the
/// Lees-Edwards offset (wrapped into [0, L_x)), the step count, the
/// accumulated strain, and optionally the forces and torques of the last
/// step with the nonzero tangential histories as (i, j, u), i < j.
#[derive(Clone, Debug, Default)]
pub struct StateExtras {
    pub offset: Real,
    pub step: u64,
    pub strain: Real,
    pub forces: Option<(Vec<Vector>, Vec<Vector>)>,
    pub histories: Vec<(u32, u32, Vector)>,
}

/// A given box against the particles it holds: every side at most
/// [`crate::config::MAX_BOX_CUTOFFS`] and at least 3 cutoffs. A box too
/// small for diameters outside the configured distribution blames the
/// diameters; otherwise the box.
pub(crate) fn check_given_box(config: &SimConfig, l: Vector, p: &Particles) -> Result<()> {
    let reach = NeighborList::reach(p, config.skin * config.diameter);
    let d_max = 2.0 * p.max_radius();
    for (axis, side) in [("x", l.x), ("y", l.y), ("z", l.z)] {
        if side > crate::config::MAX_BOX_CUTOFFS * reach {
            return Err(DemError::InvalidState {
                name: "box",
                reason: format!(
                    "L_{axis} = {side:e} exceeds {:e} cutoffs (2 r_max + skin = {reach:.3})",
                    crate::config::MAX_BOX_CUTOFFS
                ),
            });
        }
        if side < MIN_CELLS * reach {
            let outside = d_max > config.diameter * (1.0 + config.polydispersity) * (1.0 + 1e-12);
            return Err(DemError::InvalidState {
                name: if outside { "diameters" } else { "box" },
                reason: format!(
                    "box too small for the cutoff: L_{axis} = {side:.3} < {MIN_CELLS} x (2 r_max + skin) = {:.3} (largest diameter {d_max})",
                    MIN_CELLS * reach
                ),
            });
        }
    }
    Ok(())
}

impl Simulation {
    /// A random initial state at `config.phi` (see `prepare`), sheared from the
    /// linear streaming profile.
    pub fn new(config: SimConfig) -> Result<Self> {
        let material = crate::stability::material(&config)?;
        // Prepare on `config.threads` threads too (its neighbour rebuilds use
        // rayon's current pool).
        let prep_pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .build()
            .map_err(|e| {
                DemError::param(
                    "threads",
                    config.threads,
                    format!("cannot start thread pool: {e}"),
                )
            })?;
        let (particles, bx) = prep_pool.install(|| prepare::random_packing(&config))?;
        drop(prep_pool);
        Self::assemble(config, material, particles, bx, None)
    }

    /// A state given by the caller: box lengths, positions, velocities, spins
    /// and diameters. Positions are wrapped into the box. The state starts
    /// unsheared (offset 0, step 0); see [`Simulation::from_state_with`].
    pub fn from_state(
        config: SimConfig,
        box_lengths: Vector,
        positions: &[Vector],
        velocities: &[Vector],
        spins: &[Vector],
        diameters: &[Real],
    ) -> Result<Self> {
        let state = GivenState {
            box_lengths,
            positions,
            velocities,
            spins,
            diameters,
        };
        Self::from_state_with(config, state, StateExtras::default())
    }

    /// A state given by the caller, possibly taken mid-shear: `extras` puts
    /// back the Lees-Edwards offset, the step count (time = step dt), the
    /// accumulated strain and, optionally, the last step's forces and torques
    /// and the tangential histories. With all of them, the run continues bit
    /// for bit as the simulation the state was taken from.
    pub fn from_state_with(
        config: SimConfig,
        state: GivenState<'_>,
        extras: StateExtras,
    ) -> Result<Self> {
        let GivenState {
            box_lengths,
            positions,
            velocities,
            spins,
            diameters,
        } = state;
        let material = crate::stability::material(&config)?;
        let n = positions.len();
        if n != config.n {
            return Err(DemError::InvalidState {
                name: "positions",
                reason: format!("{n} rows but config.n = {}", config.n),
            });
        }
        for (name, len) in [
            ("velocities", velocities.len()),
            ("spins", spins.len()),
            ("diameters", diameters.len()),
        ] {
            if len != n {
                return Err(DemError::InvalidState {
                    name,
                    reason: format!("{len} rows, expected {n}"),
                });
            }
        }
        if !(box_lengths.is_finite() && box_lengths.min_element() > 0.0) {
            return Err(DemError::InvalidState {
                name: "box",
                reason: "lengths must be positive and finite".into(),
            });
        }
        if diameters.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(DemError::InvalidState {
                name: "diameters",
                reason: "must be positive and finite".into(),
            });
        }
        for (name, a) in [
            ("positions", positions),
            ("velocities", velocities),
            ("spins", spins),
        ] {
            if a.iter().any(|v| !v.is_finite()) {
                return Err(DemError::InvalidState {
                    name,
                    reason: "contains a non-finite value".into(),
                });
            }
        }
        let mut p = Particles::new(diameters, config.density);
        check_given_box(&config, box_lengths, &p)?;
        if !extras.offset.is_finite() {
            return Err(DemError::param("offset", extras.offset, "must be finite"));
        }
        if !extras.strain.is_finite() {
            return Err(DemError::param("strain", extras.strain, "must be finite"));
        }
        let mut bx = ShearBox::new(box_lengths, config.shear_rate);
        bx.offset = extras.offset.rem_euclid(box_lengths.x);
        if bx.offset >= box_lengths.x {
            bx.offset = 0.0; // rem_euclid rounds up to L for a tiny negative offset
        }
        for k in 0..n {
            let (mut x, mut v) = (positions[k], velocities[k]);
            bx.wrap(&mut x, &mut v);
            p.x[k] = x;
            p.v[k] = v;
            p.w[k] = spins[k];
        }
        let StateExtras {
            step,
            strain,
            forces,
            histories,
            ..
        } = extras;
        let Some((force, torque)) = forces else {
            if !histories.is_empty() {
                return Err(DemError::InvalidState {
                    name: "histories",
                    reason: "give the forces and torques of the last step with the histories"
                        .into(),
                });
            }
            let mut sim = Self::assemble(config, material, p, bx, None)?;
            sim.step = step;
            sim.time = step as Real * sim.material.dt;
            sim.strain = strain;
            sim.nlist.built_at = sim.time;
            return Ok(sim);
        };
        for (name, a) in [("forces", &force), ("torques", &torque)] {
            if a.len() != n {
                return Err(DemError::InvalidState {
                    name,
                    reason: format!("{} rows, expected {n}", a.len()),
                });
            }
            if a.iter().any(|v| !v.is_finite()) {
                return Err(DemError::InvalidState {
                    name,
                    reason: "contains a non-finite value".into(),
                });
            }
        }
        for &(i, j, u) in &histories {
            if i as usize >= n || j as usize >= n || i >= j || !u.is_finite() {
                return Err(DemError::InvalidState {
                    name: "histories",
                    reason: format!("impossible pair ({i}, {j}) or non-finite history"),
                });
            }
        }
        let dt = material.dt;
        let saved = Restored {
            step,
            time: step as Real * dt,
            strain,
            force,
            torque,
            histories: Vec::new(),
            samples: Vec::new(),
        };
        let mut sim = Self::assemble(config, material, p, bx, Some(saved))?;
        if sim.config.frictional() {
            sim.nlist
                .restore_histories(&histories)
                .map_err(|reason| DemError::InvalidState {
                    name: "histories",
                    reason,
                })?;
        }
        // The forces are the caller's: check the overlaps here.
        let p = &sim.particles;
        let lim = sim.config.max_overlap;
        if let Some(c) = sim
            .contacts()
            .iter()
            .find(|c| c.delta > lim * (p.radius[c.i as usize] + p.radius[c.j as usize]))
        {
            return Err(DemError::Unstable {
                step: sim.step,
                cause: format!(
                    "overlap of pair ({}, {}) exceeds max_overlap = {lim}",
                    c.i, c.j
                ),
            });
        }
        Ok(sim)
    }

    /// Common tail of every constructor: checks the box, starts the thread
    /// pool, builds the neighbour list, and then either puts back what a
    /// checkpoint saved (`saved`) or computes the forces of a fresh state.
    pub(crate) fn assemble(
        config: SimConfig,
        material: Material,
        particles: Particles,
        mut bx: ShearBox,
        saved: Option<Restored>,
    ) -> Result<Self> {
        bx.rate = config.shear_rate;
        let reach = NeighborList::reach(&particles, config.skin * config.diameter);
        for (axis, l) in [("x", bx.l.x), ("y", bx.l.y), ("z", bx.l.z)] {
            crate::config::check_box_side(config.n, &format!("L_{axis}"), l, MIN_CELLS, reach)?;
        }
        let threads = if config.threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        } else {
            config.threads
        };
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| {
                        DemError::param(
                            "threads",
                            threads,
                            format!("cannot start thread pool: {e}"),
                        )
                    })?,
            )
        } else {
            None
        };
        let mut sim = Simulation {
            nlist: NeighborList::new(config.skin * config.diameter),
            config,
            material,
            particles,
            bx,
            step: 0,
            time: 0.0,
            strain: 0.0,
            samples: Vec::new(),
            timers: StageTimes::default(),
            pool,
            reach,
            shares: Vec::new(),
            mono: None,
            kernel: Kernel::best(),
        };
        sim.mono = mono_of(&sim.particles);
        let friction = sim.config.frictional();
        match saved {
            Some(saved) => {
                sim.step = saved.step;
                sim.time = saved.time;
                sim.strain = saved.strain;
                sim.rebuild_now();
                sim.particles.f = saved.force;
                sim.particles.torque = saved.torque;
                if friction {
                    sim.nlist
                        .restore_histories(&saved.histories)
                        .map_err(DemError::Checkpoint)?;
                }
                sim.samples = saved.samples;
            }
            None => {
                sim.rebuild_now();
                let mut sums = PairSums::default();
                // Forces only: the state stays at the start of step 0.
                let (max_ov, _) = sim.force_pass::<false>(None, &mut sums, None, false);
                // A fresh state has no tangential history yet.
                sim.nlist.history.iter_mut().for_each(|u| *u = Vector::ZERO);
                sim.check_overlap(max_ov)?;
                // Coincident centres give a NaN force that the overlap check
                // cannot see; refuse such a state before anything runs.
                if sim
                    .particles
                    .f
                    .iter()
                    .chain(&sim.particles.torque)
                    .any(|f| !f.is_finite())
                {
                    return Err(DemError::Unstable {
                        step: 0,
                        cause: "non-finite initial force (coincident particles?)".into(),
                    });
                }
            }
        }
        Ok(sim)
    }

    /// Rebuild the neighbour list on this simulation's threads.
    fn rebuild_now(&mut self) {
        let friction = self.config.frictional();
        match self.pool.take() {
            Some(pool) => {
                pool.install(|| {
                    self.nlist
                        .rebuild(&mut self.particles, &self.bx, self.time, friction)
                });
                self.pool = Some(pool);
            }
            None => self.nlist.rebuild_with(
                &mut self.particles,
                &self.bx,
                self.time,
                friction,
                Some(&Team::solo()),
            ),
        }
    }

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
    /// at the failing step and the samples taken so far are kept.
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
                initial_integrate(&mut self.particles, &self.bx, dt, friction, team)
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
        self.check_overlap(max_ov)?;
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
    /// pairs (the kernels track it without a division per contact).
    fn check_overlap(&self, excess: Real) -> Result<()> {
        if excess.is_nan() {
            return Err(DemError::Unstable {
                step: self.step,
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
                step: self.step,
                cause: format!(
                    "overlap delta/d = {worst:.4} exceeds max_overlap = {}",
                    self.config.max_overlap
                ),
            });
        }
        Ok(())
    }
}
