//! # swarmcover — the simulation engine
//!
//! A swarm of camera drones covers a rectangle while streaming video over a network whose
//! bandwidth varies in space (the scenario of `shared/paper.txt`). This crate is pure Rust (no
//! PyO3): the PettingZoo environment, the batched vector env and the reference controller are
//! built on it.
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`config`] | validated scenario configuration (TOML / JSON / dict) | §IV, Table I |
//! | [`dynamics`] | single integrator, per-role input bounds, altitude limits | (1), (3), (4), (6) |
//! | [`geometry`] | area, footprint L = 2·z·tan(φ/2) | §II-C |
//! | [`bandwidth`] | bandwidth fields, H mapping | (17), §IV |
//! | [`quality`] | video quality model | SPEC §1 |
//! | [`coverage`] | coverage raster (covered / best quality / first time) | SPEC §1 |
//! | [`frontier`] | frontier targets (nearest unfinished block per drone) for observations | — |
//! | [`union_area`] | exact union-area oracle of axis-aligned squares | — |
//! | [`overlap`] | pairwise overlap, stitchability, separation | (5) |
//! | [`metrics`] | SPEC §4 benchmark metrics | SPEC §4 |
//! | [`world`] | one environment: step, reward, observations | — |
//! | [`batch`] | M environments stepped in one call | — |
//! | [`snapshot`] | versioned, checked binary snapshots of a world or a batch | — |

pub mod bandwidth;
pub mod batch;
pub mod config;
pub mod coverage;
pub mod dynamics;
pub mod error;
pub mod frontier;
pub mod geofence;
pub mod geometry;
pub mod map;
pub mod metrics;
pub mod overlap;
pub mod quality;
pub mod rng;
pub mod rules;
pub mod scenario;
pub mod sim;
pub mod snapshot;
pub mod union_area;
pub mod world;

pub use config::ScenarioConfig;
pub use error::{Error, Result};
pub use world::World;

/// Runs `f` on a scratch slice of `n` copies of `fill`: on the stack for up to 16 elements (the
/// usual swarm sizes), on the heap beyond. Per-step buffers sized for the 256-drone maximum
/// cost a few kB of stores on every call.
#[inline]
pub(crate) fn with_scratch<T: Copy, R>(n: usize, fill: T, f: impl FnOnce(&mut [T]) -> R) -> R {
    if n <= 16 {
        let mut a = [fill; 16];
        f(&mut a[..n])
    } else {
        let mut v = vec![fill; n];
        f(&mut v)
    }
}
