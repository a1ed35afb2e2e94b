//! Binding of the reference controller (owned by the control work; see rust/control).
use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
