//! The `Simulation` class: a `dem_core::Simulation` plus the glue that runs it
//! without the GIL, in chunks, with Ctrl-C checks in between.

use crate::config;
use crate::errors::{panic_message, Error, Result};
use dem_core::{Real, Sample, SimConfig, Vector};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyType};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// Particle-steps per chunk between two `check_signals` calls: tens of
/// milliseconds of work, so Ctrl-C answers promptly while the detach/attach
/// round trip per chunk stays negligible.
const CHUNK_PARTICLE_STEPS: u64 = 500_000;

/// Run engine code without the GIL, turning a panic into [`Error::Panic`].
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> dem_core::Result<T> + Send) -> Result<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(r) => r.map_err(Error::from),
        Err(payload) => Err(Error::Panic(panic_message(payload))),
    }
}

fn flat(v: &[Vector]) -> Vec<Real> {
    v.iter().flat_map(|x| x.to_array()).collect()
}

fn vec3_array<'py>(py: Python<'py>, v: &[Vector]) -> Bound<'py, PyArray2<Real>> {
    Array2::from_shape_vec((v.len(), 3), flat(v))
        .expect("n x 3 elements")
        .into_pyarray(py)
}

/// `numpy.asarray(obj, dtype=float64)`: what numpy users pass (float32,
/// integer arrays, lists) as the engine's reals.
fn as_float64<'py>(name: &str, obj: &Bound<'py, PyAny>) -> Result<Bound<'py, PyAny>> {
    let py = obj.py();
    let kw = PyDict::new(py);
    kw.set_item("dtype", "float64")?;
    py.import("numpy")?
        .call_method("asarray", (obj,), Some(&kw))
        .map_err(|e| {
            Error::Py(PyTypeError::new_err(format!(
                "{name}: expected an array of real numbers ({e})"
            )))
        })
}

fn reals1(name: &str, obj: &Bound<'_, PyAny>) -> Result<Vec<Real>> {
    let a = as_float64(name, obj)?;
    let a: PyReadonlyArray1<'_, Real> = a.extract().map_err(|_| {
        Error::Py(PyValueError::new_err(format!(
            "{name}: expected a one-dimensional array"
        )))
    })?;
    Ok(a.as_array().iter().copied().collect())
}

fn vec3s(name: &str, obj: &Bound<'_, PyAny>) -> Result<Vec<Vector>> {
    let a = as_float64(name, obj)?;
    let a: PyReadonlyArray2<'_, Real> = a.extract().map_err(|_| {
        Error::Py(PyValueError::new_err(format!(
            "{name}: expected shape (N, 3)"
        )))
    })?;
    read_vec3(name, &a)
}

/// Histories as the `histories` property gives them (a dict with i, j and
/// history) or a tuple (i, j, u).
fn read_histories(py: Python<'_>, h: &Bound<'_, PyAny>) -> Result<Vec<(u32, u32, Vector)>> {
    let (i, j, u) = if let Ok(d) = h.cast::<PyDict>() {
        let get = |k: &str| -> Result<Bound<'_, PyAny>> {
            d.get_item(k)?.ok_or_else(|| {
                crate::errors::invalid_state("histories", &format!("missing key '{k}'"))
            })
        };
        (get("i")?, get("j")?, get("history")?)
    } else {
        let t: (Bound<'_, PyAny>, Bound<'_, PyAny>, Bound<'_, PyAny>) =
            h.extract().map_err(|_| {
                crate::errors::invalid_state(
                    "histories",
                    "expected a dict (i, j, history) or a tuple (i, j, u)",
                )
            })?;
        t
    };
    let np = py.import("numpy")?;
    let ints = |a: &Bound<'_, PyAny>| -> Result<Vec<i64>> {
        let kw = PyDict::new(py);
        kw.set_item("dtype", "int64")?;
        let arr = np.call_method("asarray", (a,), Some(&kw))?;
        let arr: PyReadonlyArray1<'_, i64> = arr.extract().map_err(|_| {
            crate::errors::invalid_state("histories", "i and j must be 1-d integer arrays")
        })?;
        Ok(arr.as_array().iter().copied().collect())
    };
    let (i, j, u) = (ints(&i)?, ints(&j)?, vec3s("histories", &u)?);
    if i.len() != j.len() || i.len() != u.len() {
        return Err(crate::errors::invalid_state(
            "histories",
            "i, j and history differ in length",
        ));
    }
    let mut out = Vec::with_capacity(i.len());
    for k in 0..i.len() {
        let (a, b) = (u32::try_from(i[k]), u32::try_from(j[k]));
        match (a, b) {
            (Ok(a), Ok(b)) => out.push((a, b, u[k])),
            _ => {
                return Err(crate::errors::invalid_state(
                    "histories",
                    "pair index out of range",
                ))
            }
        }
    }
    Ok(out)
}

/// Copy an (N, 3) float array into engine-owned vectors.
fn read_vec3(name: &str, a: &PyReadonlyArray2<'_, Real>) -> Result<Vec<Vector>> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(Error::Py(PyValueError::new_err(format!(
            "{name}: expected shape (N, 3), got {:?}",
            view.shape()
        ))));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| Vector::new(r[0], r[1], r[2]))
        .collect())
}

/// A sheared box of soft frictional spheres (Lees-Edwards, flow x, gradient z).
#[pyclass(module = "jamrheo._core", name = "Simulation")]
pub struct PySimulation {
    inner: dem_core::Simulation,
    /// Set when the engine panicked mid-run: the state may be inconsistent.
    poisoned: Option<String>,
}

impl PySimulation {
    fn wrap(inner: dem_core::Simulation) -> Self {
        PySimulation {
            inner,
            poisoned: None,
        }
    }

    fn usable(&self) -> Result<()> {
        match &self.poisoned {
            Some(msg) => Err(Error::Panic(format!("an earlier run panicked ({msg})"))),
            None => Ok(()),
        }
    }

    /// Steps per chunk for this system size.
    fn chunk(&self) -> u64 {
        (CHUNK_PARTICLE_STEPS / self.inner.particles().len().max(1) as u64).clamp(1, 100_000)
    }

    /// Advance `nsteps` in chunks, GIL released during each, signals checked
    /// between them. On Ctrl-C the state is at a chunk (hence step) boundary.
    fn run_chunked(&mut self, py: Python<'_>, nsteps: u64) -> Result<()> {
        self.usable()?;
        let chunk = self.chunk();
        let mut left = nsteps;
        while left > 0 {
            let k = left.min(chunk);
            let sim = &mut self.inner;
            if let Err(e) = detached(py, move || sim.run(k)) {
                if let Error::Panic(msg) = &e {
                    self.poisoned = Some(msg.clone());
                }
                return Err(e);
            }
            left -= k;
            py.check_signals()?;
        }
        Ok(())
    }
}

fn samples_dict<'py>(py: Python<'py>, s: &[Sample]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let m = s.len();
    let col = |f: fn(&Sample) -> Real| -> Bound<'py, PyArray1<Real>> {
        s.iter().map(f).collect::<Array1<_>>().into_pyarray(py)
    };
    let tensor = |f: fn(&Sample) -> &dem_core::Tensor| {
        let flat: Vec<Real> = s
            .iter()
            .flat_map(|x| f(x).iter().flatten().copied().collect::<Vec<_>>())
            .collect();
        Array3::from_shape_vec((m, 3, 3), flat)
            .expect("m x 3 x 3 elements")
            .into_pyarray(py)
    };
    d.set_item(
        "step",
        s.iter()
            .map(|x| x.step)
            .collect::<Array1<u64>>()
            .into_pyarray(py),
    )?;
    d.set_item("time", col(|x| x.time))?;
    d.set_item("strain", col(|x| x.strain))?;
    d.set_item("p", col(|x| x.p))?;
    d.set_item("tau", col(|x| x.tau))?;
    d.set_item("z", col(|x| x.z))?;
    d.set_item(
        "n_contacts",
        s.iter()
            .map(|x| x.n_contacts)
            .collect::<Array1<u64>>()
            .into_pyarray(py),
    )?;
    d.set_item("mean_overlap", col(|x| x.mean_overlap))?;
    d.set_item("max_overlap", col(|x| x.max_overlap))?;
    d.set_item("ke_fluct", col(|x| x.ke_fluct))?;
    d.set_item("ke_rot", col(|x| x.ke_rot))?;
    d.set_item("dissipation", col(|x| x.dissipation))?;
    d.set_item("power_input", col(|x| x.power_input))?;
    d.set_item("stress", tensor(|x| &x.stress))?;
    d.set_item("kinetic_stress", tensor(|x| &x.kinetic_stress))?;
    Ok(d)
}

#[pymethods]
impl PySimulation {
    /// A random initial state at `phi`, sheared from the linear streaming
    /// profile. Keywords are the fields of the engine's `SimConfig`.
    #[new]
    #[pyo3(signature = (**config))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> Result<Self> {
        let c = config::from_kwargs(config)?;
        Ok(Self::wrap(detached(py, move || {
            dem_core::Simulation::new(c)
        })?))
    }

    /// A state given by the caller. `box` is (Lx, Ly, Lz); positions,
    /// velocities (lab frame) and spins are (N, 3), diameters (N,): anything
    /// numpy turns into float64 arrays. `n` defaults to the number of rows.
    /// A state taken mid-shear needs its Lees-Edwards `offset` (and, to keep
    /// the counters, `step` and `strain`; time = step dt); with the last
    /// step's `forces` and `torques` and the tangential `histories` (as the
    /// `histories` property gives them, or a tuple (i, j, u)) it continues
    /// bit for bit.
    #[staticmethod]
    #[pyo3(signature = (r#box, positions, velocities, spins, diameters, *, offset=None, step=None, strain=None, forces=None, torques=None, histories=None, **config))]
    #[allow(clippy::too_many_arguments)]
    fn from_state(
        py: Python<'_>,
        r#box: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
        spins: &Bound<'_, PyAny>,
        diameters: &Bound<'_, PyAny>,
        offset: Option<&Bound<'_, PyAny>>,
        step: Option<&Bound<'_, PyAny>>,
        strain: Option<&Bound<'_, PyAny>>,
        forces: Option<&Bound<'_, PyAny>>,
        torques: Option<&Bound<'_, PyAny>>,
        histories: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyDict>>,
    ) -> Result<Self> {
        let mut c: SimConfig = config::from_kwargs(config)?;
        let explicit_n = config
            .map(|d| d.contains("n"))
            .transpose()?
            .unwrap_or(false);
        let b = reals1("box", r#box)?;
        if b.len() != 3 {
            return Err(Error::Py(PyValueError::new_err(format!(
                "box: expected 3 lengths, got {}",
                b.len()
            ))));
        }
        let l = Vector::new(b[0], b[1], b[2]);
        let x = vec3s("positions", positions)?;
        let v = vec3s("velocities", velocities)?;
        let w = vec3s("spins", spins)?;
        let d = reals1("diameters", diameters)?;
        if !explicit_n {
            c.n = x.len();
        }
        let mut extras = dem_core::StateExtras {
            offset: offset
                .map(|o| config::real("offset", o))
                .transpose()?
                .unwrap_or(0.0),
            step: step
                .map(|s| config::count("step", s))
                .transpose()?
                .unwrap_or(0),
            strain: strain
                .map(|s| config::real("strain", s))
                .transpose()?
                .unwrap_or(0.0),
            ..Default::default()
        };
        match (forces, torques) {
            (Some(f), Some(t)) => extras.forces = Some((vec3s("forces", f)?, vec3s("torques", t)?)),
            (None, None) => {}
            _ => {
                return Err(crate::errors::invalid_state(
                    if forces.is_none() {
                        "forces"
                    } else {
                        "torques"
                    },
                    "give both forces and torques, or neither",
                ))
            }
        }
        if let Some(h) = histories {
            extras.histories = read_histories(py, h)?;
        }
        let state_owned = (l, x, v, w, d);
        Ok(Self::wrap(detached(py, move || {
            let (l, x, v, w, d) = &state_owned;
            let state = dem_core::GivenState {
                box_lengths: *l,
                positions: x,
                velocities: v,
                spins: w,
                diameters: d,
            };
            dem_core::Simulation::from_state_with(c, state, extras)
        })?))
    }

    /// Nonzero tangential spring histories: dict of i, j (uint32, i < j)
    /// and history (M, 3); pairs that touch and pairs that just parted.
    #[getter]
    fn histories<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = self.inner.neighbor_list().contact_histories();
        let d = PyDict::new(py);
        d.set_item(
            "i",
            h.iter()
                .map(|t| t.0)
                .collect::<Array1<u32>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "j",
            h.iter()
                .map(|t| t.1)
                .collect::<Array1<u32>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "history",
            vec3_array(py, &h.iter().map(|t| t.2).collect::<Vec<_>>()),
        )?;
        Ok(d)
    }

    /// Advance `steps` time steps (GIL released; Ctrl-C raises
    /// KeyboardInterrupt with the state at a step boundary).
    fn run(&mut self, py: Python<'_>, steps: &Bound<'_, PyAny>) -> Result<()> {
        // Any integer: a negative or too large count gets a named error,
        // not pyo3's bare OverflowError.
        let steps = config::count("steps", steps)?;
        self.run_chunked(py, steps)
    }

    /// Advance by `strain` at the current rate; returns the number of steps done.
    fn run_strain(&mut self, py: Python<'_>, strain: f64) -> Result<u64> {
        let n = self.inner.steps_for_strain(strain)?;
        self.run_chunked(py, n)?;
        Ok(n)
    }

    /// Steps that shear the box by `strain` at the current rate.
    fn steps_for_strain(&self, strain: f64) -> Result<u64> {
        Ok(self.inner.steps_for_strain(strain)?)
    }

    /// Change the shear rate from the next step on.
    fn set_shear_rate(&mut self, rate: f64) -> Result<()> {
        Ok(self.inner.set_shear_rate(rate)?)
    }

    // ----- state ------------------------------------------------------------

    /// The configuration as keyword arguments.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config::to_dict(py, self.inner.config())
    }

    /// Derived contact constants (kn, kt, gamma_n, gamma_t, mu, t_c, dt, restitution).
    #[getter]
    fn material<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config::material_dict(py, self.inner.material())
    }

    #[getter]
    fn n(&self) -> usize {
        self.inner.particles().len()
    }
    /// (N, 3) positions in the primary box [0, L).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<Real>> {
        vec3_array(py, &self.inner.particles().x)
    }
    /// (N, 3) lab-frame velocities (streaming profile included).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<Real>> {
        vec3_array(py, &self.inner.particles().v)
    }
    /// (N, 3) angular velocities.
    #[getter]
    fn spins<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<Real>> {
        vec3_array(py, &self.inner.particles().w)
    }
    /// (N, 3) forces of the last step.
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<Real>> {
        vec3_array(py, &self.inner.particles().f)
    }
    /// (N, 3) torques of the last step.
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<Real>> {
        vec3_array(py, &self.inner.particles().torque)
    }
    /// (N,) diameters.
    #[getter]
    fn diameters<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Real>> {
        self.inner
            .particles()
            .radius
            .iter()
            .map(|r| 2.0 * r)
            .collect::<Array1<_>>()
            .into_pyarray(py)
    }
    /// (N,) masses.
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Real>> {
        self.inner.particles().mass.clone().into_pyarray(py)
    }

    /// Touching pairs: dict of i, j (uint32), delta (overlap), normal (M, 3,
    /// unit vector from j to i) and history (M, 3, tangential spring).
    #[getter]
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.inner.contacts();
        let d = PyDict::new(py);
        d.set_item(
            "i",
            c.iter()
                .map(|t| t.i)
                .collect::<Array1<u32>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "j",
            c.iter()
                .map(|t| t.j)
                .collect::<Array1<u32>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "delta",
            c.iter()
                .map(|t| t.delta)
                .collect::<Array1<Real>>()
                .into_pyarray(py),
        )?;
        d.set_item(
            "normal",
            vec3_array(py, &c.iter().map(|t| t.normal).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "history",
            vec3_array(py, &c.iter().map(|t| t.history).collect::<Vec<_>>()),
        )?;
        Ok(d)
    }

    /// Every sample taken so far as a dict of numpy columns (M rows; stress
    /// and kinetic_stress are (M, 3, 3), compression positive).
    #[getter]
    fn samples<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        samples_dict(py, self.inner.samples())
    }

    #[getter]
    fn n_samples(&self) -> usize {
        self.inner.samples().len()
    }

    /// The samples, removing them from the simulation.
    fn take_samples<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.take_samples();
        samples_dict(py, &s)
    }

    /// (3,) box lengths (Lx, Ly, Lz).
    #[getter(r#box)]
    fn box_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Real>> {
        self.inner
            .shear_box()
            .l
            .to_array()
            .to_vec()
            .into_pyarray(py)
    }
    /// x displacement of the Lees-Edwards image above the box, in [0, Lx).
    #[getter]
    fn offset(&self) -> Real {
        self.inner.shear_box().offset
    }
    #[getter]
    fn shear_rate(&self) -> Real {
        self.inner.shear_box().rate
    }
    #[getter]
    fn dt(&self) -> Real {
        self.inner.dt()
    }
    /// Binary collision time t_c.
    #[getter]
    fn t_c(&self) -> Real {
        self.inner.collision_time()
    }
    #[getter]
    fn step(&self) -> u64 {
        self.inner.step_count()
    }
    #[getter]
    fn time(&self) -> Real {
        self.inner.time()
    }
    /// Accumulated shear strain.
    #[getter]
    fn strain(&self) -> Real {
        self.inner.strain()
    }
    #[getter]
    fn volume_fraction(&self) -> Real {
        self.inner.volume_fraction()
    }
    /// Wall seconds spent in each stage: neighbors (rebuild checks and
    /// rebuilds), forces (the force pass, which also does the closing half
    /// kick and, within one run call, the next step's opening kick and drift),
    /// integrate (the opening kick and drift where they are not fused into the
    /// force pass), observe (sampling).
    #[getter]
    fn stage_times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.inner.stage_times();
        let d = PyDict::new(py);
        d.set_item("neighbors", t.neighbors.as_secs_f64())?;
        d.set_item("forces", t.forces.as_secs_f64())?;
        d.set_item("integrate", t.integrate.as_secs_f64())?;
        d.set_item("observe", t.observe.as_secs_f64())?;
        Ok(d)
    }
    #[getter]
    fn neighbor_rebuilds(&self) -> u64 {
        self.inner.neighbor_list().rebuilds
    }
    /// Pairs in the neighbour list.
    #[getter]
    fn neighbor_pairs(&self) -> usize {
        self.inner.neighbor_list().len()
    }
    /// (3,) total momentum, lab frame.
    fn momentum<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<Real>> {
        self.inner.momentum().to_array().to_vec().into_pyarray(py)
    }
    /// Kinetic plus elastic energy (exact for frictionless contacts).
    fn total_energy(&self) -> Real {
        self.inner.total_energy()
    }

    // ----- checkpoints ------------------------------------------------------

    /// The whole state (configuration, particles, contact histories, samples).
    fn checkpoint_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.checkpoint_bytes())
    }

    #[staticmethod]
    fn from_checkpoint_bytes(py: Python<'_>, data: &[u8]) -> Result<Self> {
        let owned = data.to_vec();
        Ok(Self::wrap(detached(py, move || {
            dem_core::Simulation::from_checkpoint_bytes(&owned)
        })?))
    }

    /// Write a checkpoint (atomically: a temporary file, then a rename).
    fn save_checkpoint(&self, py: Python<'_>, path: PathBuf) -> Result<()> {
        let sim = &self.inner;
        detached(py, || sim.save_checkpoint(&path)).map_err(|e| with_path(e, &path))
    }

    #[classmethod]
    fn load_checkpoint(_cls: &Bound<'_, PyType>, py: Python<'_>, path: PathBuf) -> Result<Self> {
        let p = path.clone();
        let sim = detached(py, move || dem_core::Simulation::load_checkpoint(&p))
            .map_err(|e| with_path(e, &path))?;
        Ok(Self::wrap(sim))
    }

    /// Pickle support through the checkpoint format.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let ctor = slf.get_type().getattr("from_checkpoint_bytes")?;
        Ok((ctor, (slf.borrow().checkpoint_bytes(slf.py()),)))
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!(
            "Simulation(n={}, phi={}, mu={}, shear_rate={}, contact='{}', step={}, strain={:.4})",
            c.n,
            c.phi,
            c.mu,
            c.shear_rate,
            c.contact.name(),
            self.inner.step_count(),
            self.inner.strain()
        )
    }
}

/// The core's i/o errors do not name the file; add it.
fn with_path(e: Error, path: &std::path::Path) -> Error {
    match e {
        Error::Dem(dem_core::DemError::Io(msg)) => Error::Dem(dem_core::DemError::Io(format!(
            "{msg}: '{}'",
            path.display()
        ))),
        other => other,
    }
}

/// Validate a configuration as `Simulation(**config)` would (every parameter's
/// domain and the derived contact constants; the box size needs particles and
/// is checked on construction) and return the derived constants.
#[pyfunction]
#[pyo3(signature = (**config))]
pub fn validate_config<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyDict>> {
    let c = config::from_kwargs(config)?;
    let m = dem_core::stability::material(&c)?;
    // The state points validated here are prepared at random: check the box too.
    c.check_random_box()?;
    Ok(config::material_dict(py, &m)?)
}

/// The engine's default configuration (the paper's scene) as keywords.
#[pyfunction]
pub fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    config::to_dict(py, &SimConfig::default())
}

/// Version of the dem-core engine.
#[pyfunction]
pub fn engine_version() -> &'static str {
    dem_core::VERSION
}

/// Call `f()` with the engine's two time-step refusals lifted for the
/// simulations it builds (`dem_core::stability::with_dt_refusal_lifted`);
/// every other check stays. For measuring the stability edge
/// (bench/dt_stability.py) and testing what a run does past it
/// (tests/test_dt_edge.py) only: a run made so is outside the engine's promise,
/// and the lift holds for the whole process while `f` runs.
#[pyfunction]
pub fn _with_dt_refusal_lifted<'py>(f: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    dem_core::stability::with_dt_refusal_lifted(|| f.call0())
}

/// Panic inside the engine's run helper; for testing that a panic surfaces
/// as EnginePanicError and leaves the interpreter alive.
#[pyfunction]
pub fn _panic_for_testing(py: Python<'_>, message: String) -> Result<()> {
    detached(py, move || -> dem_core::Result<()> { panic!("{message}") })
}
