//! Binding of the batched engine (owned by the vector-env work; see rust/engine/src/batch.rs).
use pyo3::prelude::*;

pub fn register(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
