//! Keyword arguments <-> `SimConfig`. The keyword names are the fields of
//! `dem_core::SimConfig`; the damping enum is spelled as two keywords,
//! `restitution` and `gamma_n` (give at most one). Domain checks are the
//! core's (`SimConfig::validate`, `Material::from_config`); this file only
//! checks Python types and signs so that the core sees well-formed values.

use crate::errors::{invalid_parameter, Error, Result};
use dem_core::config::{Kind, Value, FIELDS};
use dem_core::{ContactModel, Material, SimConfig};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList};

/// Every accepted keyword, in `SimConfig` order (the names of the schema).
pub fn keys() -> Vec<&'static str> {
    FIELDS.iter().map(|f| f.name).collect()
}

fn value_to_py(py: Python<'_>, v: Value) -> PyResult<Bound<'_, PyAny>> {
    Ok(match v {
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Str(s) => s.into_pyobject(py)?.into_any(),
        Value::None => py.None().into_bound(py),
    })
}

/// The schema as Python data (`_core.CONFIG_SCHEMA`): one dict per keyword
/// with its name, kind, default and a one-line doc.
pub fn schema<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for f in FIELDS {
        let d = PyDict::new(py);
        d.set_item("name", f.name)?;
        d.set_item("kind", f.kind.name())?;
        d.set_item("default", value_to_py(py, f.default)?)?;
        d.set_item("doc", f.doc)?;
        out.append(d)?;
    }
    Ok(out)
}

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

pub(crate) fn real(name: &'static str, v: &Bound<'_, PyAny>) -> Result<f64> {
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

/// A non-negative integer (Python int or numpy integer) that fits in 64 bits.
pub(crate) fn count(name: &'static str, v: &Bound<'_, PyAny>) -> Result<u64> {
    if v.is_instance_of::<PyBool>() || !v.hasattr("__index__")? {
        return Err(type_error(name, "an integer", v));
    }
    let index = v.call_method0("__index__")?;
    let text = index.str().map(|s| s.to_string()).unwrap_or_default();
    match index.extract::<i128>() {
        Ok(i) if i < 0 => Err(invalid_parameter(name, i, "must be >= 0")),
        Ok(i) => {
            u64::try_from(i).map_err(|_| invalid_parameter(name, i, "too large (at most 2^64 - 1)"))
        }
        Err(_) if text.starts_with('-') => Err(invalid_parameter(name, text, "must be >= 0")),
        Err(_) => Err(invalid_parameter(
            name,
            text,
            "too large (at most 2^64 - 1)",
        )),
    }
}

fn flag(name: &'static str, v: &Bound<'_, PyAny>) -> Result<bool> {
    if !v.is_instance_of::<PyBool>() {
        return Err(type_error(name, "a bool", v));
    }
    Ok(v.extract()?)
}

/// `SimConfig::default()` with the given keywords applied (not yet validated).
pub fn from_kwargs(kwargs: Option<&Bound<'_, PyDict>>) -> Result<SimConfig> {
    let mut c = SimConfig::default();
    let (mut restitution, mut gamma_n) = (None, None);
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let Some(field) = FIELDS.iter().find(|f| f.name == key) else {
                return Err(Error::Py(PyTypeError::new_err(format!(
                    "unexpected keyword argument `{key}` (accepted: {})",
                    keys().join(", ")
                ))));
            };
            // None means "the default", so that a dataclass can pass every field.
            if v.is_none() {
                continue;
            }
            let name = field.name;
            let value = match field.kind {
                Kind::Int => Value::Int(count(name, &v)?),
                Kind::Float => Value::Float(real(name, &v)?),
                Kind::Bool => Value::Bool(flag(name, &v)?),
                Kind::Str => {
                    // The only name-valued keyword is `contact`.
                    let s: String = v
                        .extract()
                        .map_err(|_| type_error(name, "'hooke' or 'hertz'", &v))?;
                    Value::Str(ContactModel::from_name(&s.to_ascii_lowercase())?.name())
                }
                Kind::OptFloat => {
                    let x = real(name, &v)?;
                    match name {
                        "restitution" => restitution = Some(x),
                        _ => gamma_n = Some(x),
                    }
                    continue;
                }
            };
            c.set(name, value)?;
        }
    }
    match (restitution, gamma_n) {
        (Some(e), Some(g)) => {
            return Err(invalid_parameter(
                "gamma_n",
                g,
                format!("give either restitution (here {e}) or gamma_n, not both"),
            ))
        }
        (_, Some(g)) => c.set("gamma_n", Value::Float(g))?,
        (Some(e), None) => c.set("restitution", Value::Float(e))?,
        (None, None) => {}
    }
    Ok(c)
}

/// The configuration as keyword arguments (the inverse of [`from_kwargs`]).
pub fn to_dict<'py>(py: Python<'py>, c: &SimConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, v) in c.values() {
        d.set_item(name, value_to_py(py, v)?)?;
    }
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
