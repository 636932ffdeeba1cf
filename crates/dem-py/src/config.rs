//! Keyword arguments <-> `SimConfig`. The keyword names are the fields of
//! `dem_core::SimConfig`; the damping enum is spelled as two keywords,
//! `restitution` and `gamma_n` (give at most one). Domain checks are the
//! core's (`SimConfig::validate`, `Material::from_config`); this file only
//! checks Python types and signs so that the core sees well-formed values.

use crate::errors::{invalid_parameter, Error, Result};
use dem_core::{ContactModel, Damping, Material, SimConfig};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt};

/// Every accepted keyword, in `SimConfig` order.
pub const KEYS: [&str; 21] = [
    "n",
    "phi",
    "polydispersity",
    "diameter",
    "density",
    "contact",
    "kn",
    "kt_over_kn",
    "restitution",
    "gamma_n",
    "gamma_t",
    "mu",
    "shear_rate",
    "dt_over_tc",
    "skin",
    "hertz_ref_overlap",
    "sample_interval",
    "max_overlap",
    "seed",
    "threads",
    "clamp_normal_force",
];

fn type_error(name: &str, want: &str, v: &Bound<'_, PyAny>) -> Error {
    let got = v
        .get_type()
        .name()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into());
    Error::Py(PyTypeError::new_err(format!(
        "parameter `{name}`: expected {want}, got {got}"
    )))
}

fn real(name: &'static str, v: &Bound<'_, PyAny>) -> Result<f64> {
    // bool is an int subclass; `phi=True` is a mistake, not 1.0.
    if v.is_instance_of::<PyBool>()
        || !(v.is_instance_of::<PyFloat>()
            || v.is_instance_of::<PyInt>()
            || v.hasattr("__float__")?)
    {
        return Err(type_error(name, "a real number", v));
    }
    v.extract::<f64>()
        .map_err(|_| type_error(name, "a real number", v))
}

fn count(name: &'static str, v: &Bound<'_, PyAny>) -> Result<u64> {
    if v.is_instance_of::<PyBool>() || !v.hasattr("__index__")? {
        return Err(type_error(name, "an integer", v));
    }
    let i: i128 = v.extract().map_err(|_| type_error(name, "an integer", v))?;
    u64::try_from(i).map_err(|_| invalid_parameter(name, i, "must be a non-negative integer"))
}

fn flag(name: &'static str, v: &Bound<'_, PyAny>) -> Result<bool> {
    if !v.is_instance_of::<PyBool>() {
        return Err(type_error(name, "a bool", v));
    }
    Ok(v.extract()?)
}

fn static_key(k: &str) -> Option<&'static str> {
    KEYS.iter().copied().find(|s| *s == k)
}

/// `SimConfig::default()` with the given keywords applied (not yet validated).
pub fn from_kwargs(kwargs: Option<&Bound<'_, PyDict>>) -> Result<SimConfig> {
    let mut c = SimConfig::default();
    let (mut restitution, mut gamma_n) = (None, None);
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let Some(name) = static_key(&key) else {
                return Err(Error::Py(PyTypeError::new_err(format!(
                    "unexpected keyword argument `{key}` (accepted: {})",
                    KEYS.join(", ")
                ))));
            };
            // None means "the default", so that a dataclass can pass every field.
            if v.is_none() {
                continue;
            }
            match name {
                "n" => {
                    c.n = usize::try_from(count(name, &v)?)
                        .map_err(|_| invalid_parameter(name, &v, "too large"))?
                }
                "phi" => c.phi = real(name, &v)?,
                "polydispersity" => c.polydispersity = real(name, &v)?,
                "diameter" => c.diameter = real(name, &v)?,
                "density" => c.density = real(name, &v)?,
                "contact" => {
                    let s: String = v
                        .extract()
                        .map_err(|_| type_error(name, "'hooke' or 'hertz'", &v))?;
                    c.contact = ContactModel::from_name(&s.to_ascii_lowercase())?;
                }
                "kn" => c.kn = real(name, &v)?,
                "kt_over_kn" => c.kt_over_kn = real(name, &v)?,
                "restitution" => restitution = Some(real(name, &v)?),
                "gamma_n" => gamma_n = Some(real(name, &v)?),
                "gamma_t" => c.gamma_t = real(name, &v)?,
                "mu" => c.mu = real(name, &v)?,
                "shear_rate" => c.shear_rate = real(name, &v)?,
                "dt_over_tc" => c.dt_over_tc = real(name, &v)?,
                "skin" => c.skin = real(name, &v)?,
                "hertz_ref_overlap" => c.hertz_ref_overlap = real(name, &v)?,
                "sample_interval" => c.sample_interval = count(name, &v)?,
                "max_overlap" => c.max_overlap = real(name, &v)?,
                "seed" => c.seed = count(name, &v)?,
                "threads" => {
                    c.threads = usize::try_from(count(name, &v)?)
                        .map_err(|_| invalid_parameter(name, &v, "too large"))?
                }
                "clamp_normal_force" => c.clamp_normal_force = flag(name, &v)?,
                _ => unreachable!("every key of KEYS is handled"),
            }
        }
    }
    c.damping = match (restitution, gamma_n) {
        (Some(e), Some(g)) => {
            return Err(invalid_parameter(
                "gamma_n",
                g,
                format!("give either restitution (here {e}) or gamma_n, not both"),
            ))
        }
        (_, Some(g)) => Damping::GammaN(g),
        (Some(e), None) => Damping::Restitution(e),
        (None, None) => c.damping,
    };
    Ok(c)
}

/// The configuration as keyword arguments (the inverse of [`from_kwargs`]).
pub fn to_dict<'py>(py: Python<'py>, c: &SimConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", c.n)?;
    d.set_item("phi", c.phi)?;
    d.set_item("polydispersity", c.polydispersity)?;
    d.set_item("diameter", c.diameter)?;
    d.set_item("density", c.density)?;
    d.set_item("contact", c.contact.name())?;
    d.set_item("kn", c.kn)?;
    d.set_item("kt_over_kn", c.kt_over_kn)?;
    match c.damping {
        Damping::Restitution(e) => {
            d.set_item("restitution", e)?;
            d.set_item("gamma_n", py.None())?;
        }
        Damping::GammaN(g) => {
            d.set_item("restitution", py.None())?;
            d.set_item("gamma_n", g)?;
        }
    }
    d.set_item("gamma_t", c.gamma_t)?;
    d.set_item("mu", c.mu)?;
    d.set_item("shear_rate", c.shear_rate)?;
    d.set_item("dt_over_tc", c.dt_over_tc)?;
    d.set_item("skin", c.skin)?;
    d.set_item("hertz_ref_overlap", c.hertz_ref_overlap)?;
    d.set_item("sample_interval", c.sample_interval)?;
    d.set_item("max_overlap", c.max_overlap)?;
    d.set_item("seed", c.seed)?;
    d.set_item("threads", c.threads)?;
    d.set_item("clamp_normal_force", c.clamp_normal_force)?;
    Ok(d)
}

/// Derived contact constants.
pub fn material_dict<'py>(py: Python<'py>, m: &Material) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("contact", m.model.name())?;
    d.set_item("kn", m.kn)?;
    d.set_item("kt", m.kt)?;
    d.set_item("gamma_n", m.gamma_n)?;
    d.set_item("gamma_t", m.gamma_t)?;
    d.set_item("mu", m.mu)?;
    d.set_item("t_c", m.t_c)?;
    d.set_item("dt", m.dt)?;
    d.set_item("restitution", m.restitution)?;
    Ok(d)
}
