//! State kept per drone between observations (the observation patch, the frontier target).
//!
//! Observations take the raster by shared reference, so the entries sit behind a `Mutex`. It is
//! only ever taken with `try_lock` (uncontended: one thread steps one world), and a failed lock
//! computes afresh; a clone starts empty, so it computes its first observations in full.

use std::sync::{Mutex, MutexGuard};

/// One entry per drone, created on first use.
#[derive(Debug)]
pub struct PerDrone<E>(Mutex<Vec<E>>);

impl<E> Default for PerDrone<E> {
    fn default() -> Self {
        PerDrone(Mutex::new(Vec::new()))
    }
}

impl<E> Clone for PerDrone<E> {
    /// An empty cache.
    fn clone(&self) -> Self {
        PerDrone::default()
    }
}

impl<E> PerDrone<E> {
    /// The entries, unless another thread holds them.
    pub fn try_entries(&self) -> Option<MutexGuard<'_, Vec<E>>> {
        self.0.try_lock().ok()
    }

    /// Asks the cache for the entries and for what `more` prefetches of each, which the next
    /// observation reads first; changes nothing.
    pub fn prefetch(&self, more: impl Fn(&E)) {
        if let Some(entries) = self.try_entries() {
            crate::prefetch::slice(&entries);
            entries.iter().for_each(more);
        }
    }

    /// Bytes held: room for the entries, and what `more` says each holds beyond itself.
    pub fn heap_bytes(&self, more: impl Fn(&E) -> usize) -> usize {
        self.try_entries().map_or(0, |c| std::mem::size_of::<E>() * c.capacity() + c.iter().map(more).sum::<usize>())
    }
}
