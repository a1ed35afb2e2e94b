//! Frontier targets: where each drone's nearest unfinished ground is (observation features).
//!
//! Not in the paper: the paper's controller plans a lawnmower path on the explored polygon; a
//! learned policy only sees what its observation holds, and an 11 × 11 egocentric patch (22 m)
//! says nothing about the rest of a 100 m area. So every observation also carries the
//! direction and distance to a *frontier target*, a classic multi-robot exploration cue
//! (nearest frontier within the drone's Voronoi cell):
//!
//! 1. The area is cut into blocks of side `observation.frontier_cell_m` (default 5 m). A block
//!    is **open** while its covered fraction is below `observation.frontier_open_below`
//!    (default 0.95).
//! 2. Every open block belongs to the active drone nearest to its centre (ties: lowest index).
//!    A drone's target block is the nearest open block it owns; a drone owning none (or an
//!    inactive one) takes the nearest open block overall (ties: lowest block index).
//! 3. Inside the target block, the target is the centre of the nearest map cell
//!    (`coverage.map_cell_m`, default 1 m) whose covered fraction is below the same threshold:
//!    a footprint (≥ 6.9 m at z_min) over that point covers it, so no drone can park on a
//!    block centre that its footprint never finishes.
//!
//! Cost: most observations search nothing: each drone keeps its target block with the open
//! blocks around it ([`crate::frontier_cache`]) and is searched again only when that block can
//! no longer be certified as the search's answer. A search looks at a few blocks around the
//! drone early in an episode (it stops at the drone's Voronoi cell) and at the short list of
//! open blocks late in it; then one block of map cells per drone, unless the drone's kept target
//! cell is certified the same way ([`crate::frontier_cache::KeptCell`]). The result depends only on
//! the positions and the raster (the kept blocks are certified, never guessed), so it is
//! bit-for-bit the search's, and deterministic.
//!
//! ```
//! use swarmcover::{config::ScenarioConfig, world::World};
//! let mut w = World::new(ScenarioConfig::default()).unwrap();
//! w.reset(Some(1));
//! let t = w.frontier_targets();
//! // At the start everything but the start corner is open: every drone has a target.
//! assert!(t.iter().all(|t| t.is_some()));
//! ```

use crate::coverage::CoverageRaster;
use crate::frontier_cache::{Answer, CellScan, FrontierEntry, KeptCell, NearCell};
use crate::spatial::{dist2, DroneGrid};

/// Below this many (open block, drone) pairs the open-block list is scanned directly.
const LIST_SCAN_MAX_PAIRS: usize = 512;

/// Up to this many drones the owner of a block is found by a scan over all drones and each
/// drone's Voronoi cell is clipped by all others; above it through the [`DroneGrid`].
const VORONOI_MAX_DRONES: usize = crate::spatial::GRID_MIN_DRONES - 1;

/// How [`targets_into`] searches; both give the same result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(test), allow(dead_code))] // the forced searches are for the tests
enum Search {
    Auto,
    List,
    Rings,
}

/// Writes each drone's frontier target `(x, y)` in metres into `out` (length N), `None` when
/// no block is open. See the module docs for the rule; which blocks are open, and the
/// threshold, are kept by the raster ([`crate::coverage::BlockGrid`]).
///
/// Two searches give the same result (tested against a brute-force scan, ties included): with
/// few open blocks left, the list of open blocks is scanned; otherwise each drone looks at the
/// blocks in Chebyshev rings around its own and stops once no block of the next ring can be
/// nearer than the best one found (ring r lies at least (r − ½)·block away), so early in an
/// episode it looks at a few blocks only.
///
/// `grid` holds the same positions ([`DroneGrid::rebuild`]); above [`VORONOI_MAX_DRONES`] drones
/// it answers "who owns this block" and bounds each Voronoi cell by the nearest drones, so a
/// drone's search costs about the same at any N.
pub fn targets_into(raster: &CoverageRaster, xy: &[[f64; 2]], active: &[bool], grid: &DroneGrid, out: &mut [Option<[f64; 2]>]) {
    search_into(raster, xy, active, grid, out, Search::Auto, true)
}

/// With `kept`, a drone whose kept block ([`crate::frontier_cache`]) is certified is not
/// searched, and each searched drone's entry is renewed.
fn search_into(raster: &CoverageRaster, xy: &[[f64; 2]], active: &[bool], grid: &DroneGrid, out: &mut [Option<[f64; 2]>], how: Search, kept: bool) {
    let n = xy.len();
    debug_assert!(active.len() == n && out.len() == n);
    let none = (f64::INFINITY, usize::MAX);
    let grid = (n > VORONOI_MAX_DRONES).then_some(grid);
    let mut cache = if kept { raster.frontier_cache().try_entries() } else { None };
    crate::with_scratch(n, none, |own| {
        crate::with_scratch(n, none, |any| {
            crate::with_scratch(n, false, |certified| {
                let q = Query { raster, xy, active, grid };
                targets_with(&q, out, how, cache.as_deref_mut(), Scratch { own, any, certified })
            })
        })
    })
}

/// What one [`search_into`] reads: the raster and the drones (`grid` above
/// [`VORONOI_MAX_DRONES`]).
#[derive(Clone, Copy)]
struct Query<'a> {
    raster: &'a CoverageRaster,
    xy: &'a [[f64; 2]],
    active: &'a [bool],
    grid: Option<&'a DroneGrid>,
}

/// Per-drone working memory of one [`search_into`]: (squared distance, block) of the nearest
/// owned and the nearest open block, and whether a kept block was certified.
struct Scratch<'a> {
    own: &'a mut [(f64, usize)],
    any: &'a mut [(f64, usize)],
    certified: &'a mut [bool],
}

/// [`search_into`] with its scratch: the kept blocks certified first (`cache`), the rest
/// searched and kept, then each drone's target cell.
fn targets_with(q: &Query<'_>, out: &mut [Option<[f64; 2]>], how: Search, mut cache: Option<&mut Vec<FrontierEntry>>, s: Scratch<'_>) {
    let Query { raster, xy, active, grid } = *q;
    let (n, g) = (xy.len(), raster.blocks());
    let Scratch { own, any, certified } = s;
    if let Some(entries) = cache.as_mut() {
        if entries.len() < n {
            entries.resize(n, FrontierEntry::NONE);
        }
        for k in (0..n).filter(|&k| active[k]) {
            let hit = entries[k].certified(g, xy[k], |c, d2k| owns(xy, active, grid, c, k, d2k), || voronoi_reach2(g, xy, active, grid, k));
            match hit {
                Some(Answer::Own(b)) => own[k] = b,
                Some(Answer::Any(b)) => any[k] = b,
                None => continue,
            }
            certified[k] = true;
        }
    }
    if certified.iter().any(|&c| !c) {
        search_with(q, how, certified, own, any);
    }
    if let Some(entries) = cache.as_mut() {
        for k in (0..n).filter(|&k| !certified[k]) {
            let cell = entries[k].cell;
            entries[k] = match (active[k], own[k].1 != usize::MAX, any[k].1 != usize::MAX) {
                (true, true, _) => FrontierEntry::anchor(g, xy[k], own[k].0, true),
                (true, false, true) => FrontierEntry::anchor(g, xy[k], any[k].0, false),
                _ => FrontierEntry::NONE,
            };
            entries[k].cell = cell;
        }
    }
    for k in 0..n {
        let b = if own[k].1 != usize::MAX { own[k].1 } else { any[k].1 };
        out[k] = (b != usize::MAX).then(|| match cache.as_mut() {
            Some(entries) => kept_open_map_cell(raster, b, xy[k], &mut entries[k].cell),
            None => open_map_cell_in_block(raster, b, xy[k]),
        });
    }
}

/// [`open_map_cell_in_block`] through the drone's kept cell: the kept one when it certifies
/// the answer, else a scan, which is kept.
fn kept_open_map_cell(raster: &CoverageRaster, b: usize, p: [f64; 2], kept: &mut KeptCell) -> [f64; 2] {
    let epoch = raster.blocks().epoch();
    let counts = raster.map_counts().0;
    if let Some(c) = kept.certified(epoch, b, p, |i| counts.get(i).map_or(u32::MAX, |&c| c as u32)) {
        return c;
    }
    let s = scan_open_map_cells(raster, b, p);
    *kept = KeptCell::of_scan(epoch, b, p, &s);
    s.answer_m()
}

/// (squared distance, block) pairs compare lexicographically: ties go to the lower block.
#[inline]
pub(crate) fn better(a: (f64, usize), b: (f64, usize)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// Whether active drone `k`, at squared distance `d2k` from block centre `c`, owns it: no
/// other active drone is nearer, or as near with a lower index (the owner is the nearest,
/// ties to the lowest index). Stops at the first drone that beats it.
#[inline]
fn owns_among_all(xy: &[[f64; 2]], active: &[bool], c: [f64; 2], k: usize, d2k: f64) -> bool {
    active[k]
        && !(0..xy.len()).any(|j| {
            let d = dist2(c, xy[j]);
            j != k && active[j] && (d < d2k || (d == d2k && j < k))
        })
}

/// Whether drone k (active, at squared distance `d2k` from block centre `c`) owns the block.
#[inline]
fn owns(xy: &[[f64; 2]], active: &[bool], grid: Option<&DroneGrid>, c: [f64; 2], k: usize, d2k: f64) -> bool {
    match grid {
        Some(dg) => dg.is_nearest(xy, c, k, d2k, |j| active[j]),
        None => owns_among_all(xy, active, c, k, d2k),
    }
}

/// The searches behind [`search_into`] for the drones not `certified`, into their per-drone
/// (squared distance, block) scratch: the nearest owned and the nearest open block. A certified
/// drone already holds its answer (in `own`, or in `any` when it owns no open block), which no
/// scan changes.
fn search_with(q: &Query<'_>, how: Search, certified: &[bool], own: &mut [(f64, usize)], any: &mut [(f64, usize)]) {
    let Query { raster, xy, active, grid } = *q;
    let n = xy.len();
    let g = raster.blocks();
    let list = match how {
        Search::Auto => g.open.len() * n <= LIST_SCAN_MAX_PAIRS,
        Search::List => true,
        Search::Rings => false,
    };
    if list {
        for &b in &g.open {
            let b = b as usize;
            let c = g.centre_m(b);
            let mut o = (f64::INFINITY, usize::MAX);
            for k in 0..n {
                let cand = (dist2(c, xy[k]), b);
                if better(cand, any[k]) {
                    any[k] = cand;
                }
                if active[k] && cand.0 < o.0 {
                    o = (cand.0, k);
                }
            }
            if o.1 != usize::MAX && better((o.0, b), own[o.1]) {
                own[o.1] = (o.0, b);
            }
        }
    } else {
        for k in (0..n).filter(|&k| !certified[k]) {
            ring_search(g, xy, active, grid, k, &mut own[k], &mut any[k]);
        }
    }
}

/// Drone k's search in Chebyshev rings of blocks around its own, until no block of the next
/// ring can be nearer than the best found.
fn ring_search(g: &crate::coverage::BlockGrid, xy: &[[f64; 2]], active: &[bool], grid: Option<&DroneGrid>, k: usize, own: &mut (f64, usize), any: &mut (f64, usize)) {
    let p = xy[k];
    // Squared radius beyond which no block centre is k's: computed only when the search
    // would otherwise have to go on for lack of an owned block (∞ until then).
    let mut reach = if active[k] { f64::INFINITY } else { -1.0 };
    let mut reach_known = !active[k];
    let (bi, bj) = g.column_row_at(p);
    let r_max = bi.max(g.nx - 1 - bi).max(bj).max(g.ny - 1 - bj);
    for r in 0..=r_max {
        let bound = ((r as f64 - 0.5).max(0.0) * g.cell_m).powi(2);
        // Done once the owned block is certain, or once none can be owned any more
        // and the nearest open block overall is certain.
        if bound > any.0 && own.1 == usize::MAX && !reach_known {
            reach = voronoi_reach2(g, xy, active, grid, k);
            reach_known = true;
        }
        if bound > any.0 && (bound > reach || bound > own.0) {
            break;
        }
        let (i0, i1) = (bi as isize - r as isize, bi as isize + r as isize);
        let (j0, j1) = (bj as isize - r as isize, bj as isize + r as isize);
        let mut look = |b: usize| {
            if g.is_open(b) {
                let c = g.centre_m(b);
                let cand = (dist2(c, p), b);
                if better(cand, *any) {
                    *any = cand;
                }
                if cand.0 <= reach && better(cand, *own) && owns(xy, active, grid, c, k, cand.0) {
                    *own = cand;
                }
            }
        };
        let (ci0, ci1) = (i0.max(0) as usize, i1.min(g.nx as isize - 1) as usize);
        for j in j0.max(0)..=j1.min(g.ny as isize - 1) {
            let row = j as usize * g.nx;
            // Whole first and last rows of the ring (within the grid), only its two ends
            // in between.
            if j == j0 || j == j1 {
                (ci0..=ci1).for_each(|i| look(row + i));
            } else {
                if i0 >= 0 {
                    look(row + i0 as usize);
                }
                if (i1 as usize) < g.nx {
                    look(row + i1 as usize);
                }
            }
        }
    }
}

/// An upper bound of the squared distance from drone `k` to any block centre it can own: its
/// Voronoi cell among the active drones (half-planes |c − x_k| ≤ |c − x_j|, each widened by a
/// rounding margin), clipped to the box of block centres, by Sutherland–Hodgman; the farthest
/// vertex, with a margin for rounding. −1 when k can own no block centre: an active drone of
/// lower index sits on x_k (so it wins every tie), or the widened cell misses the box (drones
/// crowded into a corner beyond the outermost centres, where an unbounded search would scan
/// every block).
///
/// With a `grid` (many drones) the cell is clipped only by the nearest active drone in each of
/// the eight 45° sectors around x_k, among the buckets around it: fewer half-planes give a
/// larger polygon, so the bound stays valid, and the nearest drone of each direction gives most
/// of the clipping. (Any valid bound gives the same targets; a looser one only lets the ring
/// search look further.)
fn voronoi_reach2(g: &crate::coverage::BlockGrid, xy: &[[f64; 2]], active: &[bool], grid: Option<&DroneGrid>, k: usize) -> f64 {
    match grid {
        None => voronoi_reach2_of(g, xy, active, k, (0..xy.len()).filter(|&j| j != k && active[j])),
        Some(dg) => {
            let mut sector = [(f64::INFINITY, usize::MAX); 8];
            let mut on_k = false;
            let (bi, bj) = dg.coords(xy[k]);
            let p = xy[k];
            for r in 0..=2 {
                dg.ring(bi, bj, r, |j| {
                    if j == k || !active[j] {
                        return;
                    }
                    let (dx, dy) = (xy[j][0] - p[0], xy[j][1] - p[1]);
                    if dx == 0.0 && dy == 0.0 {
                        // A lower index on x_k takes every tie: k owns nothing.
                        on_k |= j < k;
                        return;
                    }
                    let s = ((dx < 0.0) as usize) << 2 | ((dy < 0.0) as usize) << 1 | (dx.abs() < dy.abs()) as usize;
                    let d = dx * dx + dy * dy;
                    if d < sector[s].0 || (d == sector[s].0 && j < sector[s].1) {
                        sector[s] = (d, j);
                    }
                });
            }
            if on_k {
                return -1.0;
            }
            voronoi_reach2_of(g, xy, active, k, sector.iter().filter(|c| c.1 != usize::MAX).map(|c| c.1))
        }
    }
}

fn voronoi_reach2_of(g: &crate::coverage::BlockGrid, xy: &[[f64; 2]], active: &[bool], k: usize, others: impl Iterator<Item = usize>) -> f64 {
    const CAP: usize = 4 + VORONOI_MAX_DRONES + 4;
    let (lo, hi) = (0.5 * g.cell_m, [(g.nx as f64 - 0.5) * g.cell_m, (g.ny as f64 - 0.5) * g.cell_m]);
    let mut poly = [[0.0f64; 2]; CAP];
    let mut next = [[0.0f64; 2]; CAP];
    poly[..4].copy_from_slice(&[[lo, lo], [hi[0], lo], [hi[0], hi[1]], [lo, hi[1]]]);
    let mut m = 4;
    let p = xy[k];
    let size2 = (hi[0] + hi[1]) * (hi[0] + hi[1]);
    for j in others {
        debug_assert!(j != k && active[j]);
        let q = xy[j];
        let (ax, ay) = (q[0] - p[0], q[1] - p[1]);
        if ax == 0.0 && ay == 0.0 {
            if j < k {
                return -1.0;
            }
            continue;
        }
        // Keep c with a·c ≤ t, the points at least as near to p as to q, widened by far more
        // than the rounding of these sums and of the distance comparisons that decide
        // ownership (~1e-15 of the squared sizes), so the clip keeps every centre k can own.
        let t = 0.5 * (q[0] * q[0] + q[1] * q[1] - p[0] * p[0] - p[1] * p[1]);
        let margin = 1e-9 * (q[0] * q[0] + q[1] * q[1] + p[0] * p[0] + p[1] * p[1] + size2) + 1e-12;
        let side = |v: [f64; 2]| ax * v[0] + ay * v[1] - t - margin;
        let mut out = 0;
        for i in 0..m {
            let (u, v) = (poly[i], poly[(i + 1) % m]);
            let (su, sv) = (side(u), side(v));
            if su <= 0.0 && out < CAP {
                next[out] = u;
                out += 1;
            }
            if (su < 0.0 && sv > 0.0) || (su > 0.0 && sv < 0.0) {
                let f = su / (su - sv);
                if out < CAP {
                    next[out] = [u[0] + f * (v[0] - u[0]), u[1] + f * (v[1] - u[1])];
                    out += 1;
                }
            }
        }
        if out == 0 {
            // Even the widened cell misses every centre.
            return -1.0;
        }
        if out >= CAP {
            // Impossible for a convex clip (each half-plane adds at most one vertex): no bound
            // rather than a wrong one.
            return f64::INFINITY;
        }
        poly[..out].copy_from_slice(&next[..out]);
        m = out;
    }
    let far = poly[..m].iter().map(|v| (v[0] - p[0]) * (v[0] - p[0]) + (v[1] - p[1]) * (v[1] - p[1])).fold(0.0f64, f64::max).sqrt();
    // Rounding margin: the clip points are exact to ~1e-12 of the area size.
    let r = far + 1e-6 * (hi[0] + hi[1]) + 1e-9;
    r * r
}

/// The nearest open block to `p` (block centres, ties to the lower block) that `skip` does not
/// hold (blocks as [`crate::coverage::BlockGrid::block_at`] numbers them), and its target: the
/// centre of its map cell nearest `p` that is still open, as for the frontier targets. None
/// when every open block is skipped. Scans the open-block list: for a planner late in an
/// episode, when few blocks are open.
pub fn nearest_open_target(raster: &CoverageRaster, p: [f64; 2], skip: &[usize]) -> Option<[f64; 2]> {
    let g = raster.blocks();
    let best = g
        .open
        .iter()
        .map(|&b| b as usize)
        .filter(|b| !skip.contains(b))
        .map(|b| (dist2(g.centre_m(b), p), b))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?;
    Some(open_map_cell_in_block(raster, best.1, p))
}

/// Centre of the map cell of block `b` nearest to `p` whose covered fraction is below the
/// grid's `open_below` (the block's centre if rounding left none, which an open block cannot).
fn open_map_cell_in_block(raster: &CoverageRaster, b: usize, p: [f64; 2]) -> [f64; 2] {
    scan_open_map_cells(raster, b, p).answer_m()
}

/// The scan behind [`open_map_cell_in_block`], keeping the nearest open cells (ties: the first
/// in row-major order is the nearer).
fn scan_open_map_cells(raster: &CoverageRaster, b: usize, p: [f64; 2]) -> CellScan {
    let g = raster.blocks();
    let open_below = g.open_below;
    let (counts, mnx, mny, mk) = raster.map_counts();
    let (nx, ny) = raster.dims();
    let h = raster.cell_m();
    let (bi, bj) = (b % g.nx, b / g.nx);
    // Raster-cell extent of the block, then the map cells whose first raster cell lies in it.
    let (i0, i1) = (bi * g.k, ((bi + 1) * g.k).min(nx));
    let (j0, j1) = (bj * g.k, ((bj + 1) * g.k).min(ny));
    let (mi0, mi1) = (i0 / mk, i1.div_ceil(mk).min(mnx));
    let (mj0, mj1) = (j0 / mk, j1.div_ceil(mk).min(mny));
    let close_full = (open_below * (mk * mk) as f64).ceil() as u32;
    let mut best = CellScan::new(g.centre_m(b));
    // Map-cell indices fit u32: the raster is capped at 64 million cells.
    let consider = |best: &mut CellScan, c: [f64; 2], index: usize, close_at: u32| best.consider(dist2(c, p), NearCell { index: index as u32, close_at, centre_m: c });
    if g.k.is_multiple_of(mk) && i1 - i0 == g.k && j1 - j0 == g.k && mi1 * mk <= nx && mj1 * mk <= ny {
        // The usual block: whole map cells, all inside the raster; the same cells, order and
        // values as the general loop below.
        for mj in mj0..mj1 {
            let cy = 0.5 * (mj * mk + (mj + 1) * mk) as f64 * h;
            for (mi, &count) in (mi0..mi1).zip(&counts[mj * mnx + mi0..mj * mnx + mi1]) {
                if (count as u32) < close_full {
                    consider(&mut best, [0.5 * (mi * mk + (mi + 1) * mk) as f64 * h, cy], mj * mnx + mi, close_full);
                }
            }
        }
        return best;
    }
    for mj in mj0..mj1 {
        // Raster cells of this map cell that lie inside the block (blocks need not align).
        let (rj0, rj1) = ((mj * mk).max(j0), ((mj + 1) * mk).min(j1));
        if rj0 >= rj1 {
            continue;
        }
        let height = ((mj + 1) * mk).min(ny) - mj * mk;
        for (mi, &count) in (mi0..mi1).zip(&counts[mj * mnx + mi0..mj * mnx + mi1]) {
            let width = ((mi + 1) * mk).min(nx) - mi * mk;
            // Open while count < open_below · full, i.e. count < ⌈open_below · full⌉ (a whole
            // count); most map cells of an open block are done, so this test comes first.
            let close_at = if width == mk && height == mk { close_full } else { (open_below * (width * height) as f64).ceil() as u32 };
            if count as u32 >= close_at {
                continue;
            }
            let (ri0, ri1) = ((mi * mk).max(i0), ((mi + 1) * mk).min(i1));
            if ri0 >= ri1 {
                continue;
            }
            consider(&mut best, [0.5 * (ri0 + ri1) as f64 * h, 0.5 * (rj0 + rj1) as f64 * h], mj * mnx + mi, close_at);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Area, Rect};

    fn raster_with(open_below: f64, width_m: f64, height_m: f64) -> CoverageRaster {
        let area = Area::Rectangle { width_m, height_m };
        CoverageRaster::new(&area, 0.5, 1.0, 2).with_blocks(5.0, open_below)
    }

    fn grid_of(xy: &[[f64; 2]]) -> DroneGrid {
        let mut g = DroneGrid::default();
        g.rebuild(xy);
        g
    }

    fn raster() -> CoverageRaster {
        raster_with(0.95, 40.0, 20.0)
    }

    /// The rule of the module docs by brute force over all blocks.
    fn full_scan(raster: &CoverageRaster, xy: &[[f64; 2]], active: &[bool]) -> Vec<Option<[f64; 2]>> {
        let n = xy.len();
        let g = raster.blocks();
        let open_below = g.open_below;
        let mut own = vec![(f64::INFINITY, usize::MAX); n];
        let mut any = vec![(f64::INFINITY, usize::MAX); n];
        for b in 0..g.nx * g.ny {
            if g.counts[b] as f64 >= open_below * g.full[b] as f64 {
                assert!(!g.is_open(b) && !g.open.contains(&(b as u32)));
                continue;
            }
            assert!(g.is_open(b) && g.open.contains(&(b as u32)));
            let (cx, cy) = (((b % g.nx) as f64 + 0.5) * g.cell_m, ((b / g.nx) as f64 + 0.5) * g.cell_m);
            let mut owner = (f64::INFINITY, usize::MAX);
            for k in 0..n {
                let d2 = (cx - xy[k][0]).powi(2) + (cy - xy[k][1]).powi(2);
                if d2 < any[k].0 {
                    any[k] = (d2, b);
                }
                if active[k] && d2 < owner.0 {
                    owner = (d2, k);
                }
            }
            if owner.1 != usize::MAX && owner.0 < own[owner.1].0 {
                own[owner.1] = (owner.0, b);
            }
        }
        (0..n)
            .map(|k| {
                let b = if own[k].1 != usize::MAX { own[k].1 } else { any[k].1 };
                (b != usize::MAX).then(|| open_map_cell_in_block(raster, b, xy[k]))
            })
            .collect()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(600))]
        /// Both searches equal the full scan on random coverage, positions (also on block
        /// edges and the area border), activity and thresholds; the open list is exact.
        #[test]
        fn ring_search_equals_full_scan(
            rects in proptest::collection::vec((0.0f64..40.0, 0.0f64..20.0, 1.0f64..15.0), 0..12),
            // Up to 16 drones the plain scans, above through the drone grid.
            pos in proptest::collection::vec((0u32..=16, 0u32..=8, 0.0f64..1.0), 1..40),
            inactive in 0usize..8,
            open_below in 0.3f64..1.0,
            // 37.5 × 23 m leaves partial blocks at the east and north borders.
            partial in proptest::bool::ANY,
            twins in proptest::bool::ANY,
        ) {
            let (w, h) = if partial { (37.5, 23.0) } else { (40.0, 20.0) };
            let mut r = raster_with(open_below, w, h);
            for (t, &(x, y, l)) in rects.iter().enumerate() {
                r.update(0, &Rect { x0: x, y0: y, x1: x + l, y1: y + l }, 0.5, t as u32);
                r.forget(0);
            }
            // Half the positions land on exact multiples of 2.5 m (block edges and centres).
            let mut xy: Vec<[f64; 2]> = pos.iter().map(|&(i, j, f)| if f < 0.5 { [(i as f64 * 2.5).min(w), (j as f64 * 2.5).min(h)] } else { [f * w, (1.0 - f) * h] }).collect();
            // Two drones on the same spot: the lower index wins every tie.
            if twins && xy.len() >= 2 {
                let last = xy.len() - 1;
                xy[last] = xy[0];
            }
            let active: Vec<bool> = (0..xy.len()).map(|k| k != inactive).collect();
            let want = full_scan(&r, &xy, &active);
            let grid = grid_of(&xy);
            for how in [Search::Auto, Search::List, Search::Rings] {
                let mut out = vec![None; xy.len()];
                search_into(&r, &xy, &active, &grid, &mut out, how, false);
                proptest::prop_assert_eq!(&out, &want, "{:?}", how);
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
        /// The kept targets ([`crate::frontier_cache`]) equal the full scan at every step of
        /// random walks: small moves (the kept block certified) and jumps, coverage growing
        /// under the drones, drones switched off and on, and resets (blocks reopen).
        #[test]
        fn kept_targets_equal_full_scan_along_walks(seed in 0u64..1 << 40, n in 1usize..24, open_below in 0.3f64..1.0, partial in proptest::bool::ANY) {
            let (w, h) = if partial { (37.5, 23.0) } else { (40.0, 20.0) };
            let mut r = raster_with(open_below, w, h);
            let mut rng = crate::rng::SimRng::seed_from_u64(seed);
            let mut xy: Vec<[f64; 2]> = (0..n).map(|_| [rng.uniform_in(0.0, w), rng.uniform_in(0.0, h)]).collect();
            let mut active = vec![true; n];
            let (mut certified, mut cells_kept) = (0, 0);
            for step in 0..80u32 {
                for p in xy.iter_mut() {
                    let s = if rng.uniform_in(0.0, 1.0) < 0.05 { 8.0 } else { 0.3 };
                    *p = [(p[0] + rng.uniform_in(-s, s)).clamp(0.0, w), (p[1] + rng.uniform_in(-s, s)).clamp(0.0, h)];
                }
                let k = (rng.uniform_in(0.0, n as f64) as usize).min(n - 1);
                let l = rng.uniform_in(0.5, 4.0);
                r.update(0, &Rect { x0: xy[k][0] - l, y0: xy[k][1] - l, x1: xy[k][0] + l, y1: xy[k][1] + l }, 0.5, step);
                r.forget(0);
                if rng.uniform_in(0.0, 1.0) < 0.05 {
                    active[k] = !active[k];
                }
                if rng.uniform_in(0.0, 1.0) < 0.02 {
                    r.reset();
                }
                let before: Vec<_> = r.frontier_cache().try_entries().unwrap().iter().map(|e| (e.epoch(), e.anchor_m(), e.cell)).collect();
                let mut out = vec![None; n];
                targets_into(&r, &xy, &active, &grid_of(&xy), &mut out);
                let after: Vec<_> = r.frontier_cache().try_entries().unwrap().iter().map(|e| (e.epoch(), e.anchor_m(), e.cell)).collect();
                certified += before.iter().zip(&after).filter(|(b, a)| (b.0, b.1) == (a.0, a.1) && b.0 != u64::MAX).count();
                cells_kept += before.iter().zip(&after).filter(|(b, a)| b.2 == a.2 && b.2.is_kept()).count();
                proptest::prop_assert_eq!(&out, &full_scan(&r, &xy, &active), "step {}", step);
            }
            // The walks are slow enough that kept blocks and kept cells are certified.
            proptest::prop_assert!(certified > 0 && cells_kept > 0);
        }
    }

    #[test]
    fn empty_area_targets_own_corner_block_cells() {
        let r = raster();
        let mut out = [None; 2];
        targets_into(&r, &[[1.2, 1.3], [39.0, 19.0]], &[true, true], &grid_of(&[[1.2, 1.3], [39.0, 19.0]]), &mut out);
        // Drone 0 sits in block (0, 0): its nearest open map cell is the one it is in; drone 1 sits
        // on a map-cell corner, where the lowest-index cell wins.
        assert_eq!(out[0], Some([1.5, 1.5]));
        assert_eq!(out[1], Some([38.5, 18.5]));
    }

    #[test]
    fn covered_blocks_are_skipped_and_full_coverage_has_no_target() {
        let mut r = raster();
        r.update(0, &Rect { x0: 0.0, y0: 0.0, x1: 20.0, y1: 20.0 }, 0.9, 0);
        let mut out = [None; 2];
        targets_into(&r, &[[1.0, 1.0], [2.0, 2.0]], &[true, true], &grid_of(&[[1.0, 1.0], [2.0, 2.0]]), &mut out);
        // Nearest open block to (1, 1) is x ∈ [20, 25]: its nearest open map cell is at x = 20.5.
        let t = out[0].unwrap();
        assert_eq!(t[0], 20.5);
        // Drone 1 owns nothing closer than drone 0 does, so it takes the nearest open block.
        assert!(out[1].is_some());
        r.update(1, &Rect { x0: 20.0, y0: 0.0, x1: 40.0, y1: 20.0 }, 0.9, 0);
        targets_into(&r, &[[1.0, 1.0], [2.0, 2.0]], &[true, true], &grid_of(&[[1.0, 1.0], [2.0, 2.0]]), &mut out);
        assert_eq!(out, [None, None]);
    }

    /// `nearest_open_target` skips the blocks it is told to, and otherwise agrees with a drone
    /// alone (which owns every block): the nearest open block, the nearest open map cell in it.
    #[test]
    fn nearest_open_target_skips_the_given_blocks() {
        let mut r = raster();
        r.update(0, &Rect { x0: 0.0, y0: 0.0, x1: 20.0, y1: 20.0 }, 0.9, 0);
        let p = [1.0, 1.0];
        let mut alone = [None];
        targets_into(&r, &[p], &[true], &grid_of(&[p]), &mut alone);
        assert_eq!(nearest_open_target(&r, p, &[]), alone[0]);
        let first = alone[0].unwrap();
        assert_eq!(first, [20.5, 0.5]);
        let b = r.blocks().block_at(first);
        assert_eq!(b, 4);
        // Skipping that block: the nearest other open block, x ∈ [20, 25], y ∈ [5, 10].
        assert_eq!(nearest_open_target(&r, p, &[b]), Some([20.5, 5.5]));
        assert_eq!(r.blocks().block_at([20.5, 5.5]), 12);
        // Every open block skipped: none.
        let all: Vec<usize> = r.blocks().open.iter().map(|&b| b as usize).collect();
        assert_eq!(nearest_open_target(&r, p, &all), None);
        // Points outside the grid clamp to its edge blocks.
        assert_eq!((r.blocks().block_at([-3.0, -3.0]), r.blocks().block_at([99.0, 99.0])), (0, 4 * 8 - 1));
    }

    #[test]
    fn drones_crowded_into_a_corner_get_a_bound() {
        // Drones pushed into the north-west corner, beyond the outermost block centres (2.5 m
        // in): the cornermost one can own no centre, so its search stops at the nearest open
        // block instead of scanning the grid, with the full scan's targets.
        let r = raster();
        let xy = [[0.0, 20.0], [0.4, 19.9], [0.3, 19.9], [0.1, 19.3], [10.0, 10.0]];
        let active = [true; 5];
        let g = r.blocks();
        assert_eq!(voronoi_reach2(g, &xy, &active, None, 0), -1.0);
        assert_eq!(voronoi_reach2(g, &xy, &active, Some(&grid_of(&xy)), 0), -1.0);
        // A drone with a cell over the centres keeps a finite bound.
        let reach = voronoi_reach2(g, &xy, &active, None, 4);
        assert!(reach > 0.0 && reach.is_finite());
        let mut out = [None; 5];
        search_into(&r, &xy, &active, &grid_of(&xy), &mut out, Search::Rings, false);
        assert_eq!(out.to_vec(), full_scan(&r, &xy, &active));
    }

    #[test]
    fn blocks_split_between_drones() {
        let r = raster();
        let mut out = [None; 2];
        // Both drones at the west end, drone 1 slightly east: the east blocks are drone 1's, and
        // drone 0 keeps the nearest block (its own).
        targets_into(&r, &[[2.5, 10.0], [7.5, 10.0]], &[true, true], &grid_of(&[[2.5, 10.0], [7.5, 10.0]]), &mut out);
        assert!(out[0].unwrap()[0] < 5.0);
        assert!(out[1].unwrap()[0] >= 5.0 && out[1].unwrap()[0] < 10.0);
    }

    #[test]
    fn incremental_block_counts_match_a_rebuild() {
        let mut r = raster();
        r.update(0, &Rect { x0: 3.3, y0: 2.1, x1: 11.7, y1: 9.9 }, 0.5, 0);
        r.update(0, &Rect { x0: 4.3, y0: 2.6, x1: 12.7, y1: 10.4 }, 0.6, 1);
        r.update(1, &Rect { x0: 30.0, y0: 12.0, x1: 45.0, y1: 25.0 }, 0.6, 1);
        let rebuilt = r.clone().with_blocks(5.0, 0.95);
        assert_eq!(r.blocks().counts, rebuilt.blocks().counts);
        let sorted = |v: &[u32]| {
            let mut v = v.to_vec();
            v.sort_unstable();
            v
        };
        assert_eq!(sorted(&r.blocks().open), sorted(&rebuilt.blocks().open));
        assert!(r.blocks().open.len() < 32);
        assert_eq!(r.blocks().counts.iter().map(|&c| c as u64).sum::<u64>(), r.covered_cells());
    }
}
