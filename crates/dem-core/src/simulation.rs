//! The step pipeline: neighbour search -> contact forces -> integration ->
//! observation. State lives in `Particles`, `ShearBox` and `NeighborList`; the
//! pipeline holds only scratch buffers and timers.
//!
//! Determinism: the force pass works on particle blocks fixed by the system
//! (`neighbor::block_bounds`), never by the thread count. Within a block the
//! pairs are summed in ascending pair order; forces from pairs that reach in
//! from earlier blocks are added afterwards, also in pair order (see
//! `block_forces`). Which thread runs which block never matters, so 1, 2 or N
//! threads give bitwise the same trajectory. Observation steps run the blocks
//! in order on one thread, so their sums are in one fixed order too.

// Bounds-check-free pair loops; see `assert_indexable`.
#![allow(unsafe_code)]

use crate::config::{ContactModel, SimConfig};
use crate::contact::{pair_force4, Body4, HertzShape, HookeShape, Material, Mono, Shape};
use crate::error::{DemError, Result};
use crate::lanes::{per_lane, F4, LANES, V4};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Tensor, Vector, ZERO_TENSOR};
use crate::neighbor::{NeighborList, PARTICLE_CHUNK};
use crate::observe::{PairSums, Sample};
use crate::parallel::{chunk_bounds, split_by, Team};
use crate::particles::Particles;
use crate::prepare;
use std::time::{Duration, Instant};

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

/// The stages of one step, for timing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Neighbors,
    Forces,
    Integrate,
    Observe,
}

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
    timers: StageTimes,
    pool: Option<rayon::ThreadPool>,
    /// 2 r_max + skin (radii never change during a run).
    reach: Real,
    /// Partner shares of the cross-block pairs, kept between steps.
    shares: Vec<Share>,
    /// Set when all spheres are equal (the kernel then uses constants).
    mono: Option<Mono>,
    kernel: Kernel,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("n", &self.particles.len())
            .field("step", &self.step)
            .finish()
    }
}

/// What a checkpoint restores besides particles and box: forces and torques
/// of the last step, nonzero pair histories (i, j, u), the Lees-Edwards
/// offset, and the samples.
pub(crate) type Restored = (
    Vec<Vector>,
    Vec<Vector>,
    Vec<(u32, u32, Vector)>,
    Real,
    Vec<Sample>,
);

/// Cells per direction needed for an unambiguous Lees-Edwards minimum image and
/// duplicate-free cell stencils.
const MIN_CELLS: Real = 3.0;

impl Simulation {
    /// A random initial state at `config.phi` (see `prepare`), sheared from the
    /// linear streaming profile.
    pub fn new(config: SimConfig) -> Result<Self> {
        let material = Material::from_config(&config)?;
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
        Self::assemble(config, material, particles, bx, 0, 0.0, 0.0, None)
    }

    /// A state given by the caller: box lengths, positions, velocities, spins
    /// and diameters. Positions are wrapped into the box.
    pub fn from_state(
        config: SimConfig,
        box_lengths: Vector,
        positions: &[Vector],
        velocities: &[Vector],
        spins: &[Vector],
        diameters: &[Real],
    ) -> Result<Self> {
        let material = Material::from_config(&config)?;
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
        let bx = ShearBox::new(box_lengths, config.shear_rate);
        for k in 0..n {
            let (mut x, mut v) = (positions[k], velocities[k]);
            bx.wrap(&mut x, &mut v);
            p.x[k] = x;
            p.v[k] = v;
            p.w[k] = spins[k];
        }
        Self::assemble(config, material, p, bx, 0, 0.0, 0.0, None)
    }

    /// Common tail of every constructor. `saved_forces` comes from a checkpoint:
    /// the forces of the last step (computed from half-step velocities) and the
    /// pair histories, which must not be recomputed or a restart would differ.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn assemble(
        config: SimConfig,
        material: Material,
        particles: Particles,
        mut bx: ShearBox,
        step: u64,
        time: Real,
        strain: Real,
        saved: Option<Restored>,
    ) -> Result<Self> {
        bx.rate = config.shear_rate;
        let reach = NeighborList::reach(&particles, config.skin * config.diameter);
        for (axis, l) in [("x", bx.l.x), ("y", bx.l.y), ("z", bx.l.z)] {
            if l < MIN_CELLS * reach {
                return Err(DemError::param(
                    "n",
                    config.n,
                    format!("box too small for the cutoff: L_{axis} = {l:.3} < {MIN_CELLS} x (2 r_max + skin) = {:.3}; use more particles", MIN_CELLS * reach),
                ));
            }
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
            step,
            time,
            strain,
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
            Some((f, torque, hist, offset, samples)) => {
                sim.bx.offset = offset;
                sim.rebuild_now();
                sim.particles.f = f;
                sim.particles.torque = torque;
                if friction {
                    sim.nlist
                        .restore_histories(&hist)
                        .map_err(DemError::Checkpoint)?;
                }
                sim.samples = samples;
            }
            None => {
                sim.rebuild_now();
                let mut sums = PairSums::default();
                // Forces only: the state stays at the start of step 0.
                let (max_ov, _) = sim.dispatch::<false>(None, &mut sums, None, false);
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
        Ok((strain / (self.config.shear_rate.abs() * self.material.dt)).round() as u64)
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
        opened: Option<(Real, bool)>,
        open_next: bool,
    ) -> Result<Option<(Real, bool)>> {
        let dt = self.material.dt;
        let observe = (self.step + 1).is_multiple_of(self.config.sample_interval);
        // The rebuild takes the team of any size (one thread means one);
        // the force and integration passes go parallel only for two or more.
        let rebuild_team = Some(team);
        let team = Some(team).filter(|t| t.size() > 1);
        let friction = self.config.frictional();

        let t0 = Instant::now();
        let (max_drift2, bad) = match opened {
            Some(done) => done,
            None => {
                self.bx.advance(dt);
                initial_integrate(&mut self.particles, &self.bx, dt, friction, team)
            }
        };
        if bad {
            return Err(DemError::Unstable {
                step: self.step + 1,
                cause: "non-finite position or velocity".into(),
            });
        }
        let t1 = Instant::now();
        self.timers.add(Stage::Integrate, t1 - t0);

        if self
            .nlist
            .needs_rebuild(max_drift2.sqrt(), self.bx.rate, self.reach, self.time + dt)
        {
            self.nlist.rebuild_with(
                &mut self.particles,
                &self.bx,
                self.time + dt,
                friction,
                rebuild_team,
            );
        }
        let t2 = Instant::now();
        self.timers.add(Stage::Neighbors, t2 - t1);

        let mut sums = PairSums::default();
        let next_bx = (open_next && !observe).then(|| {
            let mut b = self.bx.clone();
            b.advance(dt);
            b
        });
        // Observation steps run serially (the pair sums accumulate in pair
        // order) and end at the step's end: they open no next step.
        let (max_ov, next) = if observe {
            self.dispatch::<true>(None, &mut sums, None, true)
        } else {
            self.dispatch::<false>(team, &mut sums, next_bx.as_ref(), true)
        };
        let t3 = Instant::now();
        self.timers.add(Stage::Forces, t3 - t2);
        self.check_overlap(max_ov)?;
        if next.is_some() {
            self.bx = next_bx.expect("opened with the next box");
        }
        self.step += 1;
        self.time = self.step as Real * dt;
        self.strain += self.bx.rate * dt;
        let t4 = Instant::now();
        self.timers.add(Stage::Integrate, t4 - t3);

        if observe {
            let s = self.observe(&sums);
            if !(s.p.is_finite() && s.tau.is_finite()) {
                return Err(DemError::Unstable {
                    step: self.step,
                    cause: "non-finite stress".into(),
                });
            }
            self.samples.push(s);
            self.timers.add(Stage::Observe, t4.elapsed());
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
                .map(|c| c.2 / (p.radius[c.0 as usize] + p.radius[c.1 as usize]))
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

    // ----- forces ----------------------------------------------------------

    /// The force pass with the closing kick (and, with `next_bx`, the next
    /// step's opening): see `forces_blocks`.
    fn dispatch<const OBS: bool>(
        &mut self,
        team: Option<&Team>,
        sums: &mut PairSums,
        next_bx: Option<&ShearBox>,
        kick: bool,
    ) -> (Real, Option<(Real, bool)>) {
        let (m, p, b, nl, sh) = (
            &self.material,
            &mut self.particles,
            &self.bx,
            &mut self.nlist,
            &mut self.shares,
        );
        let mono = self.mono.unwrap_or_default();
        let kernel = self.kernel;
        macro_rules! go {
            ($s:ty, $fr:literal, $mo:literal) => {
                forces_blocks::<$s, $fr, $mo, OBS>(
                    team, m, &mono, p, b, nl, sh, sums, next_bx, kick, kernel,
                )
            };
        }
        with_law!(m.model, self.config.frictional(), self.mono.is_some(), go)
    }

    // ----- observation -----------------------------------------------------

    /// Kinetic stress sum_i m v' v' (not divided by V) and the kinetic energies.
    pub fn kinetic_sums(&self) -> (Tensor, Real, Real) {
        let p = &self.particles;
        let mut k = ZERO_TENSOR;
        let (mut ke, mut kr) = (0.0, 0.0);
        for i in 0..p.len() {
            let mut v = p.v[i];
            v.x -= self.bx.streaming_vx(p.x[i].z);
            let va = v.to_array();
            for a in 0..3 {
                for b in 0..3 {
                    k[a][b] += p.mass[i] * va[a] * va[b];
                }
            }
            ke += 0.5 * p.mass[i] * v.length_squared();
            kr += 0.5 * p.w[i].length_squared() / p.inv_inertia[i];
        }
        (k, ke, kr)
    }

    fn observe(&self, sums: &PairSums) -> Sample {
        let vol = self.bx.volume();
        let n = self.particles.len() as Real;
        let (kin, ke, kr) = self.kinetic_sums();
        let mut stress = ZERO_TENSOR;
        let mut kinetic = ZERO_TENSOR;
        for a in 0..3 {
            for b in 0..3 {
                kinetic[a][b] = kin[a][b] / vol;
                stress[a][b] = (sums.virial[a][b] + kin[a][b]) / vol;
            }
        }
        let p = (stress[0][0] + stress[1][1] + stress[2][2]) / 3.0;
        let tau = -0.5 * (stress[0][2] + stress[2][0]);
        let nc = sums.n_contacts;
        Sample {
            step: self.step,
            time: self.time,
            strain: self.strain,
            stress,
            kinetic_stress: kinetic,
            p,
            tau,
            z: 2.0 * nc as Real / n,
            n_contacts: nc,
            mean_overlap: if nc > 0 {
                sums.sum_overlap / nc as Real
            } else {
                0.0
            },
            max_overlap: sums.max_overlap,
            ke_fluct: ke / n,
            ke_rot: kr / n,
            dissipation: sums.dashpot_power + sums.lost_energy / self.material.dt,
            power_input: tau * self.bx.rate * vol,
        }
    }

    /// Touching pairs (i < j) found by an O(N^2) scan: the reference that the
    /// neighbour list must reproduce.
    pub fn brute_force_contacts(&self) -> Vec<(u32, u32)> {
        let p = &self.particles;
        let mut out = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let (d, _) = self.bx.separation(p.x[i], p.x[j]);
                let rs = p.radius[i] + p.radius[j];
                if d.length_squared() < rs * rs {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    /// Touching pairs according to the neighbour list.
    pub fn list_contacts(&self) -> Vec<(u32, u32)> {
        let p = &self.particles;
        (0..self.nlist.len())
            .filter_map(|k| {
                let (i, j) = (self.nlist.pi[k], self.nlist.pj[k]);
                let (d, _) = self.bx.separation(p.x[i as usize], p.x[j as usize]);
                let rs = p.radius[i as usize] + p.radius[j as usize];
                (d.length_squared() < rs * rs).then_some((i, j))
            })
            .collect()
    }

    /// Touching pairs with their overlap, unit normal (j to i) and force on i.
    pub fn contacts(&self) -> Vec<(u32, u32, Real, Vector, Vector)> {
        let p = &self.particles;
        let mut out = Vec::new();
        for k in 0..self.nlist.len() {
            let (i, j) = (self.nlist.pi[k] as usize, self.nlist.pj[k] as usize);
            let (d, _) = self.bx.separation(p.x[i], p.x[j]);
            let rs = p.radius[i] + p.radius[j];
            let r2 = d.length_squared();
            if r2 < rs * rs {
                let r = r2.sqrt();
                let u = if self.nlist.history.is_empty() {
                    Vector::ZERO
                } else {
                    self.nlist.history[k]
                };
                out.push((i as u32, j as u32, rs - r, d / r, u));
            }
        }
        out
    }

    /// FNV-1a hash of the bits of every position, velocity and spin (particle
    /// by particle) and of every nonzero tangential history: two runs are
    /// bitwise the same exactly when their hashes agree (up to collisions),
    /// which is how the tests and `shear_bench` compare thread counts, kernel
    /// builds and checkpoint restarts.
    pub fn state_hash(&self) -> u64 {
        let p = &self.particles;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |a: Vector| {
            for x in a.to_array() {
                for b in x.to_bits().to_le_bytes() {
                    h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
                }
            }
        };
        for i in 0..p.len() {
            eat(p.x[i]);
            eat(p.v[i]);
            eat(p.w[i]);
        }
        for (_, _, u) in self.nlist.contact_histories() {
            eat(u);
        }
        h
    }

    /// Total linear momentum in the lab frame, for conservation checks.
    pub fn momentum(&self) -> Vector {
        let p = &self.particles;
        (0..p.len()).fold(Vector::ZERO, |acc, i| acc + p.v[i] * p.mass[i])
    }

    /// Kinetic (translational + rotational) plus elastic energy of the normal
    /// springs, lab frame. Exact for frictionless Hooke and Hertz contacts.
    pub fn total_energy(&self) -> Real {
        let p = &self.particles;
        let mut e = 0.0;
        for i in 0..p.len() {
            e += 0.5 * p.mass[i] * p.v[i].length_squared()
                + 0.5 * p.w[i].length_squared() / p.inv_inertia[i];
        }
        for (i, j, delta, _, u) in self.contacts() {
            let (ri, rj) = (p.radius[i as usize], p.radius[j as usize]);
            let dij = 4.0 * ri * rj / (ri + rj);
            e += match self.material.model {
                ContactModel::Hooke => {
                    0.5 * self.material.kn * delta * delta
                        + 0.5 * self.material.kt * u.length_squared()
                }
                ContactModel::Hertz => {
                    0.4 * self.material.kn * delta.powf(2.5) / dij.sqrt()
                        + 0.5 * self.material.kt * (delta / dij).sqrt() * u.length_squared()
                }
            };
        }
        e
    }
}

// ----- kernels ------------------------------------------------------------

/// Reduced mass and radius when every sphere is the same.
fn mono_of(p: &Particles) -> Option<Mono> {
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

/// Unchecked element read.
/// SAFETY: callers pass indices that `assert_indexable` has bounded.
#[inline(always)]
unsafe fn at<T: Copy>(a: &[T], i: usize) -> T {
    debug_assert!(i < a.len());
    unsafe { *a.get_unchecked(i) }
}

/// Unchecked element access for the scatter.
/// SAFETY: as for `at`.
#[inline(always)]
unsafe fn at_mut<T>(a: &mut [T], i: usize) -> &mut T {
    debug_assert!(i < a.len());
    unsafe { a.get_unchecked_mut(i) }
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Vec<Touch>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A touching pair found by the first sweep: its pair index. The separation
/// is recomputed in the second pass from positions it loads anyway: 4 bytes a
/// pair of scratch instead of 40 keeps large systems out of memory bandwidth.
type Touch = u32;

/// First sweep over the pairs `pi`, `pj` (a block's rows): distances only,
/// the indices of touching pairs compacted into `out` without a
/// data-dependent branch, histories of open pairs cleared. Returns their
/// number and, with `OBS`, the spring energy lost by contacts that opened
/// (Hooke only).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sweep<const FR: bool, const MO: bool, const OBS: bool>(
    p: &Bodies,
    mono: &Mono,
    bx: &ShearBox,
    pi: &[u32],
    pj: &[u32],
    hist: &mut [Vector],
    kt_lost: Real,
    out: &mut Vec<Touch>,
) -> (usize, Real) {
    // Grow only: no re-zeroing every step.
    if out.len() < pi.len() {
        out.resize(pi.len(), 0);
    }
    let mut m = 0usize;
    let mut lost = 0.0;
    let out = &mut out[..pi.len()];
    for o in 0..pi.len() {
        // SAFETY: o < pi.len() == pj.len() (== hist.len() with friction) and
        // m <= o; particle indices bounded by `assert_indexable`.
        unsafe {
            let (i, j) = (at(pi, o) as usize, at(pj, o) as usize);
            let (d, _) = bx.separation(at(p.x, i), at(p.x, j));
            let rs = if MO {
                2.0 * mono.r
            } else {
                at(p.radius, i) + at(p.radius, j)
            };
            let touching = d.length_squared() < rs * rs;
            *at_mut(out, m) = o as u32;
            m += touching as usize;
            if FR {
                // Cleared by a bit mask, not a branch: about a third of the
                // pairs are open, in no pattern a predictor can learn.
                let u = at_mut(hist, o);
                // Opaque to the optimiser, which would otherwise turn the
                // mask back into the branch (seen in the disassembly).
                let keep = std::hint::black_box((touching as u64).wrapping_neg());
                let open = Vector::new(mask(u.x, !keep), mask(u.y, !keep), mask(u.z, !keep));
                if OBS {
                    // + 0.0 for a touching pair: lost >= 0, so exact.
                    lost += 0.5 * kt_lost * open.length_squared();
                }
                *u = Vector::new(mask(u.x, keep), mask(u.y, keep), mask(u.z, keep));
            }
        }
    }
    (m, lost)
}

/// `a` where `m` is all ones, +0.0 where it is zero.
#[inline(always)]
fn mask(a: Real, m: u64) -> Real {
    Real::from_bits(a.to_bits() & m)
}

/// Per-particle arrays the force kernel reads (borrowed apart from the force
/// and torque arrays it writes).
#[derive(Clone, Copy)]
struct Bodies<'a> {
    x: &'a [Vector],
    v: &'a [Vector],
    w: &'a [Vector],
    radius: &'a [Real],
    mass: &'a [Real],
}

/// Forces of the touching pairs `touch` (indices into `pi`, `pj`, `hist`,
/// ascending), `LANES` at a time through `pair_force4`; then
/// `emit(k, i, j, &Emitted)` for each pair in `touch` order. Lanes are
/// independent, so how pairs fall into batches never changes a result.
/// Returns the largest delta - max_overlap (r_i + r_j).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn batch_forces<S: Shape, const FR: bool, const MO: bool, E>(
    mat: &Material,
    mono: &Mono,
    b: Bodies,
    bx: &ShearBox,
    pi: &[u32],
    pj: &[u32],
    hist: &mut [Vector],
    touch: &[Touch],
    mut emit: E,
) -> Real
where
    E: FnMut(usize, usize, usize, &Emitted),
{
    let Some(&last) = touch.last() else {
        return Real::NEG_INFINITY;
    };
    let thr = F4::splat(mat.max_overlap);
    // Padded lanes repeat the last pair, which leaves a maximum unchanged.
    let mut excess = F4::splat(Real::NEG_INFINITY);
    let xs = |a: &[Vector], i: &[usize; LANES]| -> V4 {
        // SAFETY: indices bounded by `assert_indexable`.
        let v: [Vector; LANES] = per_lane!(|l| unsafe { at(a, i[l]) });
        V4::from_lanes(v)
    };
    let sc = |a: &[Real], i: &[usize; LANES], c: Real| -> F4 {
        // SAFETY: as above.
        if MO {
            F4::splat(c)
        } else {
            F4(per_lane!(|l| unsafe { at(a, i[l]) }))
        }
    };
    for batch in touch.chunks(LANES) {
        // Short last batch: pad with copies of the last pair, results dropped.
        let k: [usize; LANES] = per_lane!(|l| *batch.get(l).unwrap_or(&last) as usize);
        // SAFETY: k < pair count (from the sweep over these slices).
        let i: [usize; LANES] = per_lane!(|l| unsafe { at(pi, k[l]) } as usize);
        let j: [usize; LANES] = per_lane!(|l| unsafe { at(pj, k[l]) } as usize);
        let body = |ix: &[usize; LANES], c: &Mono| Body4 {
            x: xs(b.x, ix),
            v: xs(b.v, ix),
            w: if FR { xs(b.w, ix) } else { V4::default() },
            r: sc(b.radius, ix, c.r),
            m: sc(b.mass, ix, c.m),
        };
        let (bi, bj) = (body(&i, mono), body(&j, mono));
        let (d, dvx) = bx.separation4(bi.x, bj.x);
        let mut h = if FR { xs(hist, &k) } else { V4::default() };
        let out = pair_force4::<S, FR, MO>(mat, mono, &bi, &bj, d, dvx, d.length_squared(), &mut h);
        // The torque factors c (r - delta/2) of both particles, and the
        // overlap excess, in the lanes rather than per pair in the scatter
        // (the same operations).
        let (qi, qj) = if FR {
            (
                out.c.scale(bi.r - out.half_delta),
                out.c.scale(bj.r - out.half_delta),
            )
        } else {
            (V4::default(), V4::default())
        };
        excess = excess.max(out.delta - thr * (bi.r + bj.r));
        for l in 0..batch.len() {
            if FR {
                // SAFETY: as above (hist has one entry per pair with friction).
                unsafe { *at_mut(hist, k[l]) = h.lane(l) };
            }
            let e = Emitted {
                f: out.f.lane(l),
                qi: qi.lane(l),
                qj: qj.lane(l),
                delta: out.delta.0[l],
                dashpot_power: out.dashpot_power.0[l],
                slip_loss: out.slip_loss.0[l],
                d: d.lane(l),
            };
            emit(k[l], i[l], j[l], &e);
        }
    }
    // f64::max ignores NaN in any order, as a running scalar max would.
    excess.0.into_iter().fold(Real::NEG_INFINITY, Real::max)
}

/// What the scatter needs of one touching pair (i, j): the force on i, the
/// torque factors q = c (r - delta/2) of i and j (torques -q_i, -q_j), the
/// overlap, the dissipation terms and the separation r_i - r_j.
struct Emitted {
    f: Vector,
    qi: Vector,
    qj: Vector,
    delta: Real,
    dashpot_power: Real,
    slip_loss: Real,
    d: Vector,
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
    block_forces::<S, FR, MO, OBS>(inp, out, sums, scratch)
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

/// Which build of the contact kernel runs. Every choice gives bitwise the
/// same trajectory (the lanes do the scalar IEEE operations); they differ in
/// speed only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Baseline x86-64 / any target: two-wide SSE2 or scalar.
    Portable,
    /// Four-wide AVX2 (x86-64 with AVX2 and FMA, detected at run time).
    Avx2,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn best() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    pub fn available(self) -> bool {
        self == Kernel::Portable || Kernel::best() == Kernel::Avx2
    }
}

/// Call `block_forces` in the build `kernel` names (checked available by
/// `set_kernel`/`best`).
macro_rules! run_block {
    ($s:ty, $fr:expr, $mo:expr, $obs:expr, $kernel:expr, $($arg:expr),* $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $kernel == Kernel::Avx2 {
                // SAFETY: AVX2 and FMA were detected at run time.
                unsafe { block_forces_avx2::<$s, $fr, $mo, $obs>($($arg),*) }
            } else {
                block_forces::<$s, $fr, $mo, $obs>($($arg),*)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $kernel;
            block_forces::<$s, $fr, $mo, $obs>($($arg),*)
        }
    }};
}

/// What a cross pair (i, j) leaves for particle j's block: the force on j is
/// `-f`, the torque `-q` (q = c (r_j - delta/2), as the scatter forms it).
/// Open pairs hold zeros.
#[derive(Clone, Copy, Debug, Default)]
struct Share {
    f: Vector,
    q: Vector,
}

/// Phase 1 of the force pass for one particle block (see `BlockIn`,
/// `BlockOut`): forces of the touching pairs in ascending pair order. A pair inside the block is
/// scattered to both particles; a cross pair leaves its partner's share.
/// Particle j thus ends with f_j = (in-block incoming forces, then its own
/// row's sum, in ascending pair order) + (cross-block incoming, ascending,
/// added in phase 2): an association fixed by the blocks, which depend on
/// the system only, so every thread count rounds the same way.
/// Returns the largest delta - max_overlap (r_i + r_j) over touching pairs.
#[inline(always)]
fn block_forces<S: Shape, const FR: bool, const MO: bool, const OBS: bool>(
    inp: BlockIn,
    out: BlockOut,
    sums: &mut PairSums,
    scratch: &mut Vec<Touch>,
) -> Real {
    let BlockIn {
        mat,
        mono,
        b,
        bx,
        p0,
        pi,
        pj,
        cross,
        k0,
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
    let (m, lost) = sweep::<FR, MO, OBS>(&b, mono, bx, pi, pj, hist, kt_lost, scratch);
    if OBS {
        sums.lost_energy += lost;
    }
    // Pairs come in row order (ascending i): particle i's own-row sum stays in
    // registers and is added once at the end of its row.
    let mut row = usize::MAX;
    let (mut fi, mut ti) = (Vector::ZERO, Vector::ZERO);
    let emit = |o: usize, i: usize, j: usize, e: &Emitted| {
        // SAFETY: p0 <= i <= j (asserted above, pj > pi), in-block j < p1,
        // o < pi.len() == shares.len(); `row` is only used once set from an i.
        unsafe {
            if i != row {
                if row != usize::MAX {
                    *at_mut(f, row - p0) += fi;
                    if FR {
                        *at_mut(torque, row - p0) += ti;
                    }
                }
                row = i;
                fi = Vector::ZERO;
                ti = Vector::ZERO;
            }
            fi += e.f;
            if FR {
                ti -= e.qi;
            }
            if j < p1 {
                *at_mut(f, j - p0) -= e.f;
                if FR {
                    *at_mut(torque, j - p0) -= e.qj;
                }
            } else {
                *at_mut(shares, o) = Share {
                    f: e.f,
                    q: if FR { e.qj } else { Vector::ZERO },
                };
            }
        }
        if OBS {
            let radsum = if MO {
                2.0 * mono.r
            } else {
                b.radius[i] + b.radius[j]
            };
            let ov = e.delta / radsum;
            sums.add_virial(e.d, e.f);
            sums.n_contacts += 1;
            sums.sum_overlap += ov;
            sums.max_overlap = sums.max_overlap.max(ov);
            sums.dashpot_power += e.dashpot_power;
            sums.lost_energy += e.slip_loss;
        }
    };
    // A NaN force (coincident centres) turns the velocities NaN, which the
    // next integration step reports as Unstable.
    let max_ov = batch_forces::<S, FR, MO, _>(mat, mono, b, bx, pi, pj, hist, &scratch[..m], emit);
    if row != usize::MAX {
        f[row - p0] += fi;
        if FR {
            torque[row - p0] += ti;
        }
    }
    max_ov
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

/// Blocks in the order 0, last, 1, last - 1, ...: the team hands items out
/// from the front to the leader and from the back to the others, so with two
/// threads the leader gets the first and the last block. The first block owns
/// the pairs that wrap round the z faces (the most pairs) and the last block
/// the fewest, so the two threads get about equal work (at N = 2000:
/// 3983 and 3949 pairs, against 4306 and 3626 in plain order). Only who runs
/// what changes, never a result.
fn ends_first<T>(items: Vec<T>) -> Vec<T> {
    let n = items.len();
    let mut slots: Vec<Option<T>> = items.into_iter().map(Some).collect();
    (0..n)
        .map(|k| if k % 2 == 0 { k / 2 } else { n - 1 - k / 2 })
        .map(|i| slots[i].take().expect("each index once"))
        .collect()
}

/// The force pass and the closing kick, block by block (`block_forces`, then
/// `block_finish`), each phase on the team when one is given. On observation
/// steps (`OBS`, always serial) also the pair sums. With `next_bx`, a clean
/// step (no overlap beyond the threshold) also opens the next step and
/// returns its drift result. Returns the largest overlap excess too. With
/// `kick` false, forces only (the state stays where it is).
#[allow(clippy::too_many_arguments)]
fn forces_blocks<S: Shape, const FR: bool, const MO: bool, const OBS: bool>(
    team: Option<&Team>,
    mat: &Material,
    mono: &Mono,
    p: &mut Particles,
    bx: &ShearBox,
    nl: &mut NeighborList,
    shares: &mut Vec<Share>,
    sums: &mut PairSums,
    next_bx: Option<&ShearBox>,
    kick: bool,
    kernel: Kernel,
) -> (Real, Option<(Real, bool)>) {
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
    let (im, ii) = (&p.inv_mass[..], &p.inv_inertia[..]);
    let cin = (&nl.cross_in[..], &nl.cross_in_start[..]);
    let sh: &[Share] = shares;
    let dt = mat.dt;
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
    (
        max_ov,
        next_bx.map(|_| opened.into_iter().fold((0.0, false), merge_drift)),
    )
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
fn initial_integrate(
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

/// `s` cut at `bounds`, shared.
fn split_by_ref<'a, T>(s: &'a [T], bounds: &[usize]) -> Vec<&'a [T]> {
    bounds.windows(2).map(|w| &s[w[0]..w[1]]).collect()
}

/// `split_by` when `on`, else one empty slice a part (arrays a frictionless
/// pass never touches).
fn split_by_or_empty<'a, T>(on: bool, s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    if on {
        split_by(s, bounds)
    } else {
        (1..bounds.len()).map(|_| &mut [][..]).collect()
    }
}
