//! The frontier target block kept per drone between observations, so a drone's ring search
//! runs only when the kept block can no longer be certified as the one the search would find.
//!
//! A drone's target block is the nearest open block it owns ([`crate::frontier`]). After a
//! search that found one at distance `d` from the drone's position `a` (the *anchor*), the entry
//! keeps every block that was open within `R = d + s` of `a` (`s` one block side), the
//! *candidates*. Blocks only close during an episode, so at any later observation every open
//! block within `R` of `a` is a candidate. With the drone now at `p`, `δ = |p − a|`, the best
//! candidate it owns now (ownership and distances computed afresh, ties as the search breaks
//! them) at distance `e` is the search's answer whenever `e + δ < R` (less a rounding margin):
//! a block outside the disc lies at least `R − δ` from `p`. So the kept answer is exact, and the
//! search runs again only when the drone has moved about `s / 2` away from its target's side of
//! the anchor, or no candidate it owns is left (its target and its neighbours closed, or other
//! drones took them).
//!
//! A drone that owns no open block takes the nearest open block overall. Its entry keeps the
//! open blocks within `R = d + s` of that one's distance `d` the same way, and certifies the
//! nearest open candidate while it owns none of them and its whole Voronoi cell (the bound the
//! ring search uses) lies inside the disc, so no block outside can be its own either.
//!
//! The block grid's epoch changes whenever blocks may reopen (a reset, a loaded state, a new
//! blocked mask); an entry of another epoch is stale. The entries are kept as
//! [`crate::per_drone::PerDrone`] (a failed lock searches; a clone starts empty).
//!
//! Each entry also keeps the drone's target *cell* ([`KeptCell`]): the [`KEPT_CELLS`] nearest
//! open map cells of its target block at the last scan of that block's map cells, and the
//! distance `d₂` from the drone then of the nearest open cell not kept. Map cells too only close
//! during an epoch, so with the drone moved by `δ`, every cell not kept lies at least `d₂ − δ`
//! away, and the nearest kept cell still open, at distance `e < d₂ − δ` (less a rounding
//! margin), is the scan's answer without scanning.

use crate::coverage::BlockGrid;
use crate::frontier::better;
use crate::spatial::dist2;

/// Most candidate blocks an entry keeps; a drone with more open blocks in its disc is
/// searched at every observation.
pub const CANDIDATES_MAX: usize = 24;

/// No epoch: an entry that certifies nothing.
const NO_EPOCH: u64 = u64::MAX;

/// One drone's kept target.
#[derive(Clone, Copy, Debug)]
pub struct FrontierEntry {
    /// The block grid's epoch at the search ([`NO_EPOCH`]: none).
    epoch: u64,
    /// The drone's position at the search, metres.
    anchor_m: [f64; 2],
    /// Every block open at the search whose centre lies within this distance of the anchor is
    /// a candidate, metres.
    radius_m: f64,
    /// Whether the search found a block the drone owns (else the nearest open block overall).
    owned: bool,
    len: u8,
    /// The candidate blocks, nearest to the anchor first.
    candidates: [u32; CANDIDATES_MAX],
    /// Their centres' distances from the anchor, metres (ascending).
    anchor_dist_m: [f64; CANDIDATES_MAX],
    /// The target cell of the last scan (kept when the block is searched again).
    pub cell: KeptCell,
}

impl FrontierEntry {
    pub const NONE: FrontierEntry = FrontierEntry { epoch: NO_EPOCH, anchor_m: [0.0; 2], radius_m: 0.0, owned: false, len: 0, candidates: [0; CANDIDATES_MAX], anchor_dist_m: [0.0; CANDIDATES_MAX], cell: KeptCell::NONE };

    /// The entry after a search from `p` found its block at squared distance `d2` (`owned`: a
    /// block the drone owns): the open blocks within one block side beyond it
    /// ([`FrontierEntry::NONE`] when they are too many).
    pub fn anchor(g: &BlockGrid, p: [f64; 2], d2: f64, owned: bool) -> FrontierEntry {
        let radius_m = d2.sqrt() + g.cell_m;
        let r2 = radius_m * radius_m;
        let mut e = FrontierEntry { epoch: g.epoch(), anchor_m: p, radius_m, owned, ..FrontierEntry::NONE };
        // Block columns and rows whose centres ((i + ½)·side) can lie within the radius, one wider
        // each way: an extra block only costs a distance test.
        let span = |v: f64, n: usize| {
            let lo = ((v - radius_m) / g.cell_m - 1.5).floor().max(0.0) as usize;
            let hi = (((v + radius_m) / g.cell_m + 0.5).ceil().max(0.0) as usize).min(n - 1);
            (lo.min(n - 1), hi)
        };
        let ((i0, i1), (j0, j1)) = (span(p[0], g.nx), span(p[1], g.ny));
        for j in j0..=j1 {
            for b in j * g.nx + i0..=j * g.nx + i1 {
                let d2 = dist2(g.centre_m(b), p);
                if g.is_open(b) && d2 <= r2 {
                    if e.len as usize == CANDIDATES_MAX {
                        return FrontierEntry::NONE;
                    }
                    // Insertion in order of distance (a handful of entries).
                    let (d, mut at) = (d2.sqrt(), e.len as usize);
                    while at > 0 && e.anchor_dist_m[at - 1] > d {
                        e.candidates[at] = e.candidates[at - 1];
                        e.anchor_dist_m[at] = e.anchor_dist_m[at - 1];
                        at -= 1;
                    }
                    (e.candidates[at], e.anchor_dist_m[at]) = (b as u32, d);
                    e.len += 1;
                }
            }
        }
        e
    }

    /// The epoch of the search that made this entry (`u64::MAX`: none).
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The drone's position at that search, metres.
    pub fn anchor_m(&self) -> [f64; 2] {
        self.anchor_m
    }

    /// The search's answer for a drone now at `p` when this entry certifies it, else `None`.
    /// `owns(c, d2)`: whether the drone owns the block centred at `c` (squared distance `d2`);
    /// `reach2()`: the squared bound of the ring search on the distance to any centre it can own
    /// (−1: none), asked only for a drone owning no block.
    pub fn certified(&self, g: &BlockGrid, p: [f64; 2], owns: impl Fn([f64; 2], f64) -> bool, reach2: impl FnOnce() -> f64) -> Option<Answer> {
        if self.epoch != g.epoch() {
            return None;
        }
        let moved = dist2(p, self.anchor_m).sqrt();
        // Distances here are below ~1e4 m, their rounding below 1e-11 m.
        let margin = 1e-9 * (1.0 + self.radius_m);
        let mut best = (f64::INFINITY, usize::MAX);
        let mut best_m = f64::INFINITY;
        for (&b, &da) in self.candidates[..self.len as usize].iter().zip(&self.anchor_dist_m) {
            // A candidate lies at least da − moved from p: past the best owned one, none of the
            // rest can beat it.
            if self.owned && da - moved > best_m + margin {
                break;
            }
            let b = b as usize;
            if !g.is_open(b) {
                continue;
            }
            let c = g.centre_m(b);
            let cand = (dist2(c, p), b);
            if self.owned {
                if better(cand, best) && owns(c, cand.0) {
                    best = cand;
                    best_m = cand.0.sqrt();
                }
            } else if owns(c, cand.0) {
                // It owns a block now: the search would take the nearest one it owns.
                return None;
            } else if better(cand, best) {
                best = cand;
            }
        }
        let inside = |d2: f64| d2.sqrt() + moved + margin < self.radius_m;
        if best.1 == usize::MAX || !inside(best.0) {
            return None;
        }
        if self.owned {
            return Some(Answer::Own(best));
        }
        let reach = reach2();
        (reach < 0.0 || inside(reach)).then_some(Answer::Any(best))
    }
}

/// Open map cells a [`KeptCell`] keeps: the nearest ones at its scan.
pub const KEPT_CELLS: usize = 4;

/// One open map cell of a scan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearCell {
    /// Its map-cell index, and the covered count at which it closes.
    pub index: u32,
    pub close_at: u32,
    /// Its centre (of its part inside the block), metres.
    pub centre_m: [f64; 2],
}

impl NearCell {
    /// No cell (an unused slot).
    pub const NONE: NearCell = NearCell { index: u32::MAX, close_at: 0, centre_m: [0.0; 2] };
}

/// One scan of a block's map cells (in row-major order) for the open ones nearest to a point.
#[derive(Clone, Copy, Debug)]
pub struct CellScan {
    /// The [`KEPT_CELLS`] nearest open cells (first `len`), by squared distance `near_d2` and
    /// then scan order.
    near: [NearCell; KEPT_CELLS],
    near_d2: [f64; KEPT_CELLS],
    len: usize,
    /// The least squared distance of an open cell not in `near` (∞: none).
    bound_d2: f64,
    /// The answer when no cell is open, metres.
    fallback_m: [f64; 2],
}

impl CellScan {
    pub fn new(fallback_m: [f64; 2]) -> CellScan {
        CellScan { near: [NearCell::NONE; KEPT_CELLS], near_d2: [f64::INFINITY; KEPT_CELLS], len: 0, bound_d2: f64::INFINITY, fallback_m }
    }

    /// Adds open cell `c` at squared distance `d2`; cells come in scan order, so a tie keeps
    /// the earlier one first.
    #[inline]
    pub fn consider(&mut self, d2: f64, c: NearCell) {
        let last = KEPT_CELLS - 1;
        if self.len == KEPT_CELLS && d2 >= self.near_d2[last] {
            self.bound_d2 = self.bound_d2.min(d2);
            return;
        }
        if self.len == KEPT_CELLS {
            self.bound_d2 = self.bound_d2.min(self.near_d2[last]);
        } else {
            self.len += 1;
        }
        let mut at = self.len - 1;
        while at > 0 && self.near_d2[at - 1] > d2 {
            (self.near[at], self.near_d2[at]) = (self.near[at - 1], self.near_d2[at - 1]);
            at -= 1;
        }
        (self.near[at], self.near_d2[at]) = (c, d2);
    }

    /// The nearest open cell's centre (the first in scan order of equally near ones), else the
    /// fallback.
    pub fn answer_m(&self) -> [f64; 2] {
        if self.len > 0 { self.near[0].centre_m } else { self.fallback_m }
    }
}

/// A drone's target cell as its last scan found it (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeptCell {
    epoch: u64,
    block: u32,
    len: u8,
    near: [NearCell; KEPT_CELLS],
    /// The drone's position at the scan, metres.
    anchor_m: [f64; 2],
    /// Distance from the anchor of the nearest open cell not kept, metres (∞: none).
    bound_m: f64,
}

impl KeptCell {
    pub const NONE: KeptCell = KeptCell { epoch: NO_EPOCH, block: u32::MAX, len: 0, near: [NearCell::NONE; KEPT_CELLS], anchor_m: [0.0; 2], bound_m: 0.0 };

    /// Whether a scan is kept (else the next observation scans).
    pub fn is_kept(&self) -> bool {
        self.epoch != NO_EPOCH
    }

    /// What to keep of scan `s` of block `b` from `p` in grid epoch `epoch` (nothing when no
    /// cell was open).
    pub fn of_scan(epoch: u64, b: usize, p: [f64; 2], s: &CellScan) -> KeptCell {
        if s.len == 0 || b >= u32::MAX as usize {
            return KeptCell::NONE;
        }
        KeptCell { epoch, block: b as u32, len: s.len as u8, near: s.near, anchor_m: p, bound_m: s.bound_d2.sqrt() }
    }

    /// The scan's answer for block `b` seen from `p` in epoch `epoch` when this cell certifies
    /// it, else `None`; `count(i)`: the covered count of map cell `i` now. The nearest kept
    /// cell still open (ties: the lower index, the scan's order) is the answer when every cell
    /// not kept, at least `bound − δ` away, is farther.
    #[inline]
    pub fn certified(&self, epoch: u64, b: usize, p: [f64; 2], count: impl Fn(usize) -> u32) -> Option<[f64; 2]> {
        if self.epoch != epoch || self.block as usize != b {
            return None;
        }
        let mut best = (f64::INFINITY, u32::MAX, [0.0; 2]);
        for c in self.near[..self.len as usize].iter().filter(|c| count(c.index as usize) < c.close_at) {
            let d2 = dist2(c.centre_m, p);
            if d2 < best.0 || (d2 == best.0 && c.index < best.1) {
                best = (d2, c.index, c.centre_m);
            }
        }
        if best.1 == u32::MAX {
            return None;
        }
        let (moved, d) = (dist2(p, self.anchor_m).sqrt(), best.0.sqrt());
        // Distances here are below ~1e4 m, their rounding below 1e-11 m.
        (d + moved + 1e-9 * (1.0 + d + moved) < self.bound_m).then_some(best.2)
    }
}

/// A certified answer: (squared distance, block) of the drone's nearest owned block, or of the
/// nearest open block overall when it owns none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Answer {
    Own((f64, usize)),
    Any((f64, usize)),
}

/// Per-drone kept targets of one raster.
pub type FrontierCache = crate::per_drone::PerDrone<FrontierEntry>;
