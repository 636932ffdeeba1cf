//! jamrheo._core: thin PyO3 bindings of `dem-core`.
//!
//! The engine knows nothing of Python; this crate converts keyword arguments
//! to `SimConfig`, engine vectors to numpy arrays, `DemError` to the
//! exception tree of [`errors`], and runs the engine with the GIL released,
//! in chunks separated by `check_signals` so Ctrl-C stops a run cleanly.

mod config;
mod errors;
mod simulation;

use pyo3::prelude::*;

/// Native core of jamrheo (dem-core bindings).
#[pymodule]
#[pyo3(name = "_core")]
mod core_module {
    use pyo3::prelude::*;

    #[pymodule_export]
    use crate::simulation::PySimulation;
    #[pymodule_export]
    use crate::simulation::{
        _panic_for_testing, _with_dt_refusal_lifted, default_config, engine_version,
        validate_config,
    };

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        crate::errors::register(m)?;
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("CONFIG_KEYS", crate::config::keys())?;
        m.add("CONFIG_SCHEMA", crate::config::schema(m.py())?)?;
        Ok(())
    }
}
