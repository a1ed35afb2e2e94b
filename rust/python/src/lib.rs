//! `swarmcover._engine`: the thin PyO3 binding of the swarmcover engine and controller.
//! It only converts types and errors; the simulation lives in the `swarmcover` crate and the
//! controller in `swarmcover-control`.

use pyo3::prelude::*;

mod batch;
mod control;
pub(crate) mod errors;
mod world;

pub use world::PyWorld;

#[pymodule]
fn _engine(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<world::PyWorld>()?;
    control::register(m)?;
    batch::register(m)?;
    Ok(())
}
