//! Scanline fills of a map onto grids of square cells from the origin: the raster's
//! non-coverable cells (a bitset) and, at the coarse map resolution, the obstacle height and
//! coverability per cell. A cell belongs to a polygon when its centre does.

use super::{Map, Ring};

/// Calls `f(j, i0, i1)` for the cells `[i0, i1)` of row `j` whose centres lie inside `ring`, on
/// an `nx × ny` grid of side `h` metres.
pub fn scan(ring: &Ring, nx: usize, ny: usize, h: f64, mut f: impl FnMut(usize, usize, usize)) {
    let b = ring.bbox;
    let lo = |v: f64, n: usize| ((v / h - 0.5).ceil().max(0.0) as usize).min(n);
    let hi = |v: f64, n: usize| {
        let f = (v / h - 0.5).floor();
        if f < 0.0 { 0 } else { ((f as usize) + 1).min(n) }
    };
    let mut xs = Vec::new();
    for j in lo(b[1], ny)..hi(b[3], ny) {
        ring.crossings((j as f64 + 0.5) * h, &mut xs);
        for pair in xs.chunks_exact(2) {
            let (i0, i1) = (lo(pair[0], nx), hi(pair[1], nx));
            if i0 < i1 {
                f(j, i0, i1);
            }
        }
    }
}

/// A set of raster cells, one bit each, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CellBits {
    pub nx: usize,
    pub ny: usize,
    words: Vec<u64>,
}

impl CellBits {
    fn filled(nx: usize, ny: usize, on: bool) -> CellBits {
        CellBits { nx, ny, words: vec![if on { u64::MAX } else { 0 }; (nx * ny).div_ceil(64)] }
    }
    #[inline]
    pub fn get(&self, idx: usize) -> bool {
        self.words[idx >> 6] >> (idx & 63) & 1 == 1
    }
    fn apply(&mut self, j: usize, i0: usize, i1: usize, op: fn(u64, u64) -> u64) {
        for idx in j * self.nx + i0..j * self.nx + i1 {
            let w = &mut self.words[idx >> 6];
            *w = op(*w, 1u64 << (idx & 63));
        }
    }
    /// Indices of the set cells, in order.
    pub fn ones(&self) -> impl Iterator<Item = usize> + '_ {
        let n = self.nx * self.ny;
        self.words.iter().enumerate().flat_map(move |(wi, &w)| {
            let mut w = w;
            std::iter::from_fn(move || {
                if w == 0 {
                    return None;
                }
                let b = w.trailing_zeros() as usize;
                w &= w - 1;
                Some(wi * 64 + b)
            })
            .filter(move |&i| i < n)
        })
    }
    pub fn count(&self) -> usize {
        self.ones().count()
    }
    /// The first `rows` rows set, the rest clear (for tests).
    #[cfg(test)]
    pub(crate) fn first_rows(nx: usize, ny: usize, rows: usize) -> CellBits {
        let mut bits = CellBits::filled(nx, ny, false);
        (0..rows.min(ny)).for_each(|j| bits.apply(j, 0, nx, |w, m| w | m));
        bits
    }
}

/// The raster cells (side `h`, `nx × ny` from the origin) whose centres are *not* coverable.
pub fn blocked_cells(map: &Map, nx: usize, ny: usize, h: f64) -> CellBits {
    let mut bits = CellBits::filled(nx, ny, true);
    scan(&map.outline, nx, ny, h, |j, i0, i1| bits.apply(j, i0, i1, |w, m| w & !m));
    for hole in &map.holes {
        scan(hole, nx, ny, h, |j, i0, i1| bits.apply(j, i0, i1, |w, m| w ^ m));
    }
    for z in map.zones.iter().filter(|z| z.is_no_fly()) {
        scan(&z.ring, nx, ny, h, |j, i0, i1| bits.apply(j, i0, i1, |w, m| w | m));
    }
    bits
}

/// Per cell of an `nx × ny` grid of side `h`: the lowest altitude a drone may fly at over its
/// centre (∞ outside the outline or in a no-fly zone, a building's height on it, 0 elsewhere).
pub fn obstacle_heights(map: &Map, nx: usize, ny: usize, h: f64) -> Vec<f32> {
    let mut out = vec![f32::INFINITY; nx * ny];
    scan(&map.outline, nx, ny, h, |j, i0, i1| out[j * nx + i0..j * nx + i1].fill(0.0));
    for z in &map.zones {
        scan(&z.ring, nx, ny, h, |j, i0, i1| out[j * nx + i0..j * nx + i1].fill(z.height_m as f32));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScenarioConfig;

    #[test]
    fn mask_of_a_square_with_a_hole_and_an_island() {
        let mut cfg = ScenarioConfig::default();
        cfg.area.width_m = 10.0;
        cfg.area.height_m = 10.0;
        cfg.area.holes = vec![vec![[2.0, 2.0], [8.0, 2.0], [8.0, 8.0], [2.0, 8.0]], vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]];
        let map = Map::from_config(&cfg);
        let bits = blocked_cells(&map, 10, 10, 1.0);
        // Hole 36 cells, island 4 back: 32 blocked.
        assert_eq!(bits.count(), 32);
        for idx in bits.ones() {
            let (x, y) = ((idx % 10) as f64 + 0.5, (idx / 10) as f64 + 0.5);
            assert!(!map.coverable(x, y), "cell {idx}");
        }
        assert!((map.coverable_area_m2() - 68.0).abs() < 1e-9);
    }
}
