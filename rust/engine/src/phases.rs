//! Switches that leave one phase out of every batch step, so the phases can be timed against
//! each other (`cargo bench -p swarmcover --features phase-switches --bench batch_step --
//! --phases`). They exist only with the `phase-switches` feature; without it every query below
//! is a constant `false` and the step is the one users get. A step with a phase left out is not
//! a valid step (its observations or its coverage go stale): the switches are for timing only.

#[cfg(feature = "phase-switches")]
use std::sync::atomic::{AtomicU8, Ordering};

/// A set of phases a batch step can leave out (`Skip::NONE`: the full step); sets combine
/// with `|`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Skip(u8);

impl Skip {
    pub const NONE: Skip = Skip(0);
    /// Writing the observations after the step (`World::observe_all`; a finished episode's
    /// terminal observation is still written).
    pub const OBSERVATION: Skip = Skip(1);
    /// Each drone's footprint update of the coverage raster (`CoverageRaster::update`).
    pub const FOOTPRINT_UPDATE: Skip = Skip(2);
    /// Asking for the next env's cells while one env steps (`World::prefetch_step`).
    pub const STEP_PREFETCH: Skip = Skip(4);
    /// Asking for the fields of the envs a few ahead (`World::prefetch_fields`).
    pub const FIELD_PREFETCH: Skip = Skip(8);
}

impl std::ops::BitOr for Skip {
    type Output = Skip;
    fn bitor(self, other: Skip) -> Skip {
        Skip(self.0 | other.0)
    }
}

#[cfg(feature = "phase-switches")]
static SKIPPED: AtomicU8 = AtomicU8::new(0);

/// Leaves `skip`'s phases out of every batch step from now on, in every batch of the process.
#[cfg(feature = "phase-switches")]
pub fn set(skip: Skip) {
    SKIPPED.store(skip.0, Ordering::Relaxed);
}

/// Whether batch steps leave out `phase` (one of the `Skip` constants).
#[inline(always)]
pub(crate) fn skipped(phase: Skip) -> bool {
    #[cfg(feature = "phase-switches")]
    return SKIPPED.load(Ordering::Relaxed) & phase.0 != 0;
    #[cfg(not(feature = "phase-switches"))]
    {
        let _ = phase;
        false
    }
}
