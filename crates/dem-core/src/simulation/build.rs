//! Building a [`Simulation`]: from a configuration (a random packing), from
//! a state the caller gives (every array and extra checked before anything
//! runs), and the common tail both share, which a checkpoint restore uses too.

use super::{Simulation, StageTimes};
use crate::config::SimConfig;
use crate::contact::Material;
use crate::error::{DemError, Result};
use crate::forces::{mono_of, Kernel};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::NeighborList;
use crate::observe::{PairSums, Sample};
use crate::parallel::Team;
use crate::particles::Particles;
use crate::prepare;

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
                sim.check_overlap(max_ov, sim.step)?;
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
}
