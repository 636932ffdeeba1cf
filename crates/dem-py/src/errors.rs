//! The exception tree of jamrheo and the one mapping from [`DemError`].
//!
//! ```text
//! Exception
//! └── JamrheoError                          every error raised by the engine
//!     ├── InvalidParameterError (+ValueError)  DemError::InvalidParameter; .parameter .value .reason
//!     ├── InvalidStateError     (+ValueError)  DemError::InvalidState;     .parameter .reason
//!     ├── SimulationError                      DemError::Unstable;         .step .cause
//!     ├── CheckpointError                      DemError::Checkpoint
//!     ├── JamrheoIOError        (+OSError)     DemError::Io
//!     └── EnginePanicError                     a Rust panic inside the engine (a bug)
//! ```
//!
//! `create_exception!` takes a single base, so the four single-base classes
//! are made with it. The three that are also a builtin (`ValueError`,
//! `OSError`), so that `except ValueError` keeps working for bad input, need
//! two bases: they are created once, on module import, by calling
//! `type(name, (JamrheoError, builtin), namespace)` and cached in a
//! [`PyOnceLock`]. Everything is raised through [`Error`], whose single
//! `From<Error> for PyErr` maps each `DemError` variant to its own class.

use dem_core::DemError;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

pyo3::create_exception!(
    jamrheo,
    JamrheoError,
    PyException,
    "Base class of every error raised by the jamrheo engine."
);
pyo3::create_exception!(
    jamrheo,
    SimulationError,
    JamrheoError,
    "The run became unstable (non-finite numbers or an overlap beyond max_overlap). `.step` is the failing step; the simulation is left at that step with its samples."
);
pyo3::create_exception!(
    jamrheo,
    CheckpointError,
    JamrheoError,
    "A checkpoint that cannot be read back: truncated, corrupted, foreign or from an incompatible version."
);
pyo3::create_exception!(
    jamrheo,
    EnginePanicError,
    JamrheoError,
    "The engine panicked (a bug in dem-core). The Simulation that raised it can no longer be used."
);

/// A two-base exception class made once by `type(name, (JamrheoError, base), ns)`.
struct DualException {
    cell: PyOnceLock<Py<PyType>>,
    name: &'static str,
    doc: &'static str,
    builtin: fn(Python<'_>) -> Bound<'_, PyType>,
}

impl DualException {
    fn get<'py>(&'static self, py: Python<'py>) -> PyResult<Bound<'py, PyType>> {
        let ty = self.cell.get_or_try_init(py, || -> PyResult<Py<PyType>> {
            let bases = PyTuple::new(py, [py.get_type::<JamrheoError>(), (self.builtin)(py)])?;
            let ns = PyDict::new(py);
            ns.set_item("__module__", "jamrheo")?;
            ns.set_item("__doc__", self.doc)?;
            let ty = py.get_type::<PyType>().call1((self.name, bases, ns))?;
            Ok(ty.cast_into::<PyType>()?.unbind())
        })?;
        Ok(ty.bind(py).clone())
    }
}

static INVALID_PARAMETER: DualException = DualException {
    cell: PyOnceLock::new(),
    name: "InvalidParameterError",
    doc: "A configuration value outside its domain. `.parameter` is the parameter's name, `.value` the offending value (as text) and `.reason` why it was refused.",
    builtin: |py| py.get_type::<PyValueError>(),
};
static INVALID_STATE: DualException = DualException {
    cell: PyOnceLock::new(),
    name: "InvalidStateError",
    doc: "State arrays handed in from outside with the wrong shape or content. `.parameter` names the array.",
    builtin: |py| py.get_type::<PyValueError>(),
};
static IO_ERROR: DualException = DualException {
    cell: PyOnceLock::new(),
    name: "JamrheoIOError",
    doc: "Reading or writing a file failed.",
    builtin: |py| py.get_type::<PyOSError>(),
};

/// Add every exception class to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("JamrheoError", py.get_type::<JamrheoError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("CheckpointError", py.get_type::<CheckpointError>())?;
    m.add("EnginePanicError", py.get_type::<EnginePanicError>())?;
    m.add("InvalidParameterError", INVALID_PARAMETER.get(py)?)?;
    m.add("InvalidStateError", INVALID_STATE.get(py)?)?;
    m.add("JamrheoIOError", IO_ERROR.get(py)?)?;
    Ok(())
}

/// Everything a binding function can fail with: an engine error (mapped to
/// its class on the way out), a Python error, or a caught panic.
#[derive(Debug)]
pub enum Error {
    Dem(DemError),
    Py(PyErr),
    Panic(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl From<DemError> for Error {
    fn from(e: DemError) -> Self {
        Error::Dem(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Py(e)
    }
}

/// Build an exception instance of `ty` with message `msg` and attributes.
fn instance<'py>(
    ty: Bound<'py, PyType>,
    msg: String,
    attrs: &[(&str, Bound<'py, PyAny>)],
) -> PyResult<PyErr> {
    let exc = ty.call1((msg,))?;
    for (k, v) in attrs {
        exc.setattr(*k, v)?;
    }
    Ok(PyErr::from_value(exc))
}

fn to_pyerr(py: Python<'_>, e: DemError) -> PyResult<PyErr> {
    let msg = e.to_string();
    let s =
        |v: &str| -> Bound<'_, PyAny> { v.into_pyobject(py).expect("str conversion").into_any() };
    match e {
        DemError::InvalidParameter {
            name,
            value,
            reason,
        } => instance(
            INVALID_PARAMETER.get(py)?,
            msg,
            &[
                ("parameter", s(name)),
                ("value", s(&value)),
                ("reason", s(&reason)),
            ],
        ),
        DemError::InvalidState { name, reason } => instance(
            INVALID_STATE.get(py)?,
            msg,
            &[("parameter", s(name)), ("reason", s(&reason))],
        ),
        DemError::Unstable { step, cause } => instance(
            py.get_type::<SimulationError>(),
            msg,
            &[
                ("step", step.into_pyobject(py)?.into_any()),
                ("cause", s(&cause)),
            ],
        ),
        DemError::Checkpoint(_) => Ok(PyErr::from_type(py.get_type::<CheckpointError>(), (msg,))),
        DemError::Io(_) => instance(IO_ERROR.get(py)?, msg, &[]),
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Py(e) => e,
            Error::Panic(msg) => EnginePanicError::new_err(format!(
                "the engine panicked: {msg} (a bug in dem-core; this Simulation can no longer be used)"
            )),
            // Building the instance itself can only fail on a broken interpreter
            // (out of memory); then that error is the one worth seeing.
            Error::Dem(d) => Python::attach(|py| to_pyerr(py, d).unwrap_or_else(|err| err)),
        }
    }
}

/// The text of a caught panic payload.
pub fn panic_message(payload: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// A parameter error raised by the bindings themselves (type and sign checks
/// of keyword arguments), worded exactly like the engine's.
pub fn invalid_parameter(
    name: &'static str,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> Error {
    Error::Dem(DemError::InvalidParameter {
        name,
        value: value.to_string(),
        reason: reason.into(),
    })
}

/// An [`Error`] for state arrays handed in with the wrong content.
pub fn invalid_state(name: &'static str, reason: &str) -> Error {
    Error::Dem(DemError::InvalidState {
        name,
        reason: reason.to_string(),
    })
}
