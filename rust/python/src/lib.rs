//! `swarmcover._engine`: the thin PyO3 binding of the swarmcover engine and controller.
//! It only converts types and errors; the simulation lives in the `swarmcover` crate and the
//! controller in `swarmcover-control`.

use pyo3::prelude::*;

mod batch;
mod control;
pub(crate) mod errors;
mod world;

pub use world::PyWorld;

/// Every Rust allocation of the binding goes through mimalloc: it serves a batch's rasters from
/// large regions advised for transparent huge pages, so a step over many envs pays far fewer
/// TLB misses than with glibc's malloc, which maps each raster on its own 4 KB pages
/// (`docs/decisions.md`, "Huge pages through the allocator"). Where the kernel has THP off it
/// is an allocator like any other; no value depends on it.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `episode_seed(base, index)`: seed of episode `index` of the stream started by a reset with
/// seed `base` (episode 0 is `base`). The one rule of the single env and the batch
/// (`swarmcover::rng::episode_seed`).
#[pyfunction]
fn episode_seed(base: u64, index: u64) -> u64 {
    swarmcover::rng::episode_seed(base, index)
}

#[pymodule]
fn _engine(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_class::<world::PyWorld>()?;
    control::register(m)?;
    batch::register(m)?;
    Ok(())
}
