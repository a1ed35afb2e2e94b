//! # swarmcover — the simulation engine
//!
//! A swarm of camera drones covers an area while streaming video over a network whose
//! bandwidth varies in space (the scenario of `shared/paper.txt`). This crate is pure Rust (no
//! PyO3): the PettingZoo environment, the batched vector env and the reference controller are
//! built on it.
//!
//! **Structure.** [`sim::Sim`] is the simulation core (dynamics, geofence, map, bandwidth
//! field, coverage raster, pair geometry); the scenario rules ([`scenario::Rules`], in
//! [`rules`]) decide spawn, reward, observation blocks, termination and extra metrics;
//! [`world::World`] runs one core under its rules; [`batch::BatchWorld`] steps many worlds.
//! A new feature is one module under [`rules`] plus its config section: see [`scenario`].
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`config`] | validated scenario configuration (TOML / JSON / dict) | §IV, Table I |
//! | [`sim`] | the simulation core | — |
//! | [`scenario`] | the rule hooks and how to add a feature | — |
//! | [`rules`] | the rules: the paper's task, keep-out observations, procedural zones, wind and GPS error | — |
//! | [`map`] | outline, holes, no-fly zones and buildings; validation, masks, reachability, generator | — |
//! | [`geofence`] | drones stay in the free space | — |
//! | [`dynamics`] | single integrator, per-role input bounds, altitude limits | (1), (3), (4), (6) |
//! | [`geometry`] | area extent, footprint L = 2·z·tan(φ/2) | §II-C |
//! | [`bandwidth`] | bandwidth fields, H mapping | (17), §IV |
//! | [`cellular`] | cellular uplink field b(x, y, z): 3GPP path loss, LOS, shadowing, truncated Shannon | TR 38.901, 36.777, 36.942 |
//! | [`quality`] | video quality model | SPEC §1 |
//! | [`coverage`] | coverage raster (covered / best quality / first time), coverable mask | SPEC §1 |
//! | [`frontier`] | frontier targets (nearest unfinished block per drone) for observations | — |
//! | [`frontier_cache`] | each drone's target block kept while it is certified exact | — |
//! | [`per_drone`] | state kept per drone between observations (patch, frontier target) | — |
//! | [`union_area`] | exact union-area oracle of axis-aligned squares | — |
//! | [`spatial`] | bucket grid of drone positions for neighbour and pair queries | — |
//! | [`overlap`] | pairwise overlap, stitchability, separation | (5) |
//! | [`metrics`] | SPEC §4 benchmark metrics, accumulated per step | SPEC §4 |
//! | [`world`] | one environment: a core under its rules; the observation layout | — |
//! | [`batch`] | M environments stepped in one call | — |
//! | [`snapshot`] | versioned, checked binary snapshots of a world or a batch | — |

pub mod bandwidth;
pub mod batch;
pub mod cellular;
pub mod config;
pub mod coverage;
pub mod dynamics;
pub mod error;
pub mod frontier;
pub mod frontier_cache;
pub mod geofence;
pub mod geometry;
pub mod map;
pub mod metrics;
pub mod overlap;
pub mod patch_cache;
pub mod per_drone;
pub mod phases;
pub mod prefetch;
pub mod quality;
pub mod rng;
pub mod rules;
pub mod scenario;
pub mod sim;
pub mod snapshot;
pub mod spatial;
pub mod tiles;
pub mod union_area;
pub mod world;
pub mod ziggurat;

pub use config::ScenarioConfig;
pub use error::{Error, Result};
pub use world::World;

/// Runs `f` on a scratch slice of `n` copies of `fill`: on the stack up to [`SCRATCH_STACK_MAX`]
/// elements (every swarm size), on the heap beyond, so a step allocates nothing. Only the `n`
/// elements asked for are written: buffers sized for the 256-drone maximum cost a few kB of
/// stores on every call when filled whole.
#[inline]
pub(crate) fn with_scratch<T: Copy, R>(n: usize, fill: T, f: impl FnOnce(&mut [T]) -> R) -> R {
    if n <= 16 {
        let mut a = [fill; 16];
        f(&mut a[..n])
    } else if n <= SCRATCH_STACK_MAX {
        let mut a = std::mem::MaybeUninit::<[T; SCRATCH_STACK_MAX]>::uninit();
        let p = a.as_mut_ptr() as *mut T;
        // SAFETY: `p` points to room for SCRATCH_STACK_MAX ≥ n values of T, of which the first n
        // are written before the slice over them is made; T is Copy, so nothing needs dropping.
        let s = unsafe {
            for i in 0..n {
                p.add(i).write(fill);
            }
            std::slice::from_raw_parts_mut(p, n)
        };
        f(s)
    } else {
        let mut v = vec![fill; n];
        f(&mut v)
    }
}

/// Most elements [`with_scratch`] keeps on the stack: the largest swarm (256 drones).
pub(crate) const SCRATCH_STACK_MAX: usize = 256;
