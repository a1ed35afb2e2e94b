//! Engine errors → the Python exception hierarchy of `swarmcover.errors`, variant by variant:
//!
//! | engine | Python | attribute |
//! |---|---|---|
//! | `Error::Config` | `swarmcover.ConfigError` (also a `ValueError`) | `.field` |
//! | `Error::Action` | `swarmcover.ActionError` (also a `ValueError`) | `.agent_index` |
//! | `Error::State` | `swarmcover.StateError` (also a `RuntimeError`) | — |
//! | `Error::Argument` | `swarmcover.ArgumentError` (also a `ValueError`) | `.name` |
//! | controller errors (`control.rs`) | `swarmcover.ControlError` (also a `ValueError`) | `.kind` |
//!
//! The classes live in Python (multiple inheritance from the builtin errors is natural there);
//! this module only looks them up and instantiates them.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use swarmcover::Error;

enum Attr {
    None,
    Str(&'static str, String),
    Int(&'static str, usize),
}

fn build(py: Python<'_>, class: &str, msg: String, attr: Attr) -> PyResult<PyErr> {
    let cls = py.import("swarmcover.errors")?.getattr(class)?;
    let inst = cls.call1(PyTuple::new(py, [msg])?)?;
    match attr {
        Attr::None => {}
        Attr::Str(k, v) => inst.setattr(k, v)?,
        Attr::Int(k, v) => inst.setattr(k, v)?,
    }
    Ok(PyErr::from_value(inst))
}

/// Converts an engine error into the matching Python exception, with its attribute set.
pub fn to_py_err(e: Error) -> PyErr {
    Python::attach(|py| {
        let msg = e.to_string();
        let built = match &e {
            Error::Config { field, .. } => build(py, "ConfigError", msg.clone(), Attr::Str("field", field.clone())),
            Error::Action { agent, .. } => build(py, "ActionError", msg.clone(), Attr::Int("agent_index", *agent)),
            Error::State(_) => build(py, "StateError", msg.clone(), Attr::None),
            Error::Argument { name, .. } => build(py, "ArgumentError", msg.clone(), Attr::Str("name", name.clone())),
        };
        built.unwrap_or_else(|_| match e {
            Error::State(_) => PyRuntimeError::new_err(msg),
            _ => PyValueError::new_err(msg),
        })
    })
}

/// A reference-controller error → `swarmcover.ControlError` with `.kind` (`"config"`,
/// `"world"` or `"problem"`).
pub fn control_err(kind: &'static str, msg: String) -> PyErr {
    control_err_of("ControlError", kind, msg)
}

/// A reference-controller error of class `class` (`ControlError` or a subclass) with `.kind`.
pub fn control_err_of(class: &str, kind: &'static str, msg: String) -> PyErr {
    Python::attach(|py| {
        build(py, class, msg.clone(), Attr::Str("kind", kind.to_string()))
            .unwrap_or_else(|_| PyValueError::new_err(msg))
    })
}

/// `Result<T, swarmcover::Error>` → `PyResult<T>`.
pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, Error> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py_err)
    }
}
