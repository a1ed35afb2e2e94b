//! Switches that leave one phase out of every batch step, so the phases can be timed against
//! each other (`cargo bench -p swarmcover --features phase-switches --bench batch_step --
//! --phases`). They exist only with the `phase-switches` feature; without it every query below
//! is a constant `false` and the step is the one users get. A step with a phase left out is not
//! a valid step (its observations or its coverage go stale): the switches are for timing only.

#[cfg(feature = "phase-switches")]
use std::sync::atomic::{AtomicU8, Ordering};

/// The phases a batch step can leave out (all `false`: the full step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Skip {
    /// Writing the observations after the step (`World::observe_all`; a finished episode's
    /// terminal observation is still written).
    pub observation: bool,
    /// Each drone's footprint update of the coverage raster (`CoverageRaster::update`).
    pub footprint_update: bool,
    /// Asking for the next env's cells while one env steps (`World::prefetch_step`).
    pub step_prefetch: bool,
    /// Asking for the fields of the envs a few ahead (`World::prefetch_fields`).
    pub field_prefetch: bool,
}

impl Skip {
    pub const OBSERVATION: Skip = Skip { observation: true, footprint_update: false, step_prefetch: false, field_prefetch: false };
    pub const FOOTPRINT_UPDATE: Skip = Skip { footprint_update: true, observation: false, step_prefetch: false, field_prefetch: false };
    pub const STEP_PREFETCH: Skip = Skip { step_prefetch: true, observation: false, footprint_update: false, field_prefetch: false };
    pub const FIELD_PREFETCH: Skip = Skip { field_prefetch: true, observation: false, footprint_update: false, step_prefetch: false };

    #[cfg(feature = "phase-switches")]
    fn bits(self) -> u8 {
        self.observation as u8 | (self.footprint_update as u8) << 1 | (self.step_prefetch as u8) << 2 | (self.field_prefetch as u8) << 3
    }
}

#[cfg(feature = "phase-switches")]
static SKIPPED: AtomicU8 = AtomicU8::new(0);

/// Leaves `skip`'s phases out of every batch step from now on, in every batch of the process.
#[cfg(feature = "phase-switches")]
pub fn set(skip: Skip) {
    SKIPPED.store(skip.bits(), Ordering::Relaxed);
}

/// Whether batch steps leave out `phase` (one of the `Skip` constants).
#[inline(always)]
pub(crate) fn skipped(phase: Skip) -> bool {
    #[cfg(feature = "phase-switches")]
    return SKIPPED.load(Ordering::Relaxed) & phase.bits() != 0;
    #[cfg(not(feature = "phase-switches"))]
    {
        let _ = phase;
        false
    }
}
