//! The raster's three bit planes (covered, fresh, seen again) kept together in 8 × 8 tiles.
//!
//! A footprint's new strip is a few cells wide and up to ~170 rows tall. In row-major bitsets
//! it touches one word per row in each plane, hundreds of cache lines per drone step; once a
//! batch's rasters outgrow the cache (M = 1024 environments hold ~400 MB of them) each is a
//! miss. A tile holds an 8 × 8 block of cells in all three planes (24 bytes), so the same strip
//! touches one tile per 8 rows, and the planes a cell needs share a cache line.
//!
//! Bit `8·r + c` of a tile's word is the cell in row `r` (row 0 south) and column `c` of the
//! tile. Tiles past the raster's last row or column keep those bits clear.
//!
//! Tiles are stored in *chunks* of 16 × 16 tiles (128 × 128 cells, 6 KB; the last chunk of a
//! row or column of chunks is cut to the grid), row-major inside a chunk, chunks row-major. A
//! strip of 170 rows then lies in two or three chunks, a few 4 KB pages, instead of one page
//! per row of tiles: at M = 1024 environments every page a step touches is a TLB miss. Snapshots keep the
//! row-major bitsets of the earlier layout ([`TileGrid::plane_words`] and
//! [`TileGrid::set_plane`] convert).

use crate::coverage::CellRange;

/// Cells per tile side.
pub const SIDE: usize = 8;

/// Tiles per chunk side (a power of two).
const CHUNK: usize = 16;

/// One 8 × 8 block of cells in the three planes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tile {
    /// Covered (blocked cells are set).
    pub covered: u64,
    /// First covered during the current step.
    pub fresh: u64,
    /// Seen again (blocked cells are set).
    pub seen: u64,
}

/// Which plane of a tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plane {
    Covered,
    Seen,
}

impl Tile {
    #[inline]
    fn plane(&self, p: Plane) -> u64 {
        match p {
            Plane::Covered => self.covered,
            Plane::Seen => self.seen,
        }
    }

    #[inline]
    fn plane_mut(&mut self, p: Plane) -> &mut u64 {
        match p {
            Plane::Covered => &mut self.covered,
            Plane::Seen => &mut self.seen,
        }
    }
}

/// Bits `lo..hi` (0 ≤ lo ≤ hi ≤ 64) of a word.
#[inline]
fn span(lo: usize, hi: usize) -> u64 {
    // A table of the low n bits instead of a branch on n = 0 and n = 64: the tile passes ask
    // for a few spans per tile.
    const LOW: [u64; 65] = {
        let mut t = [!0u64; 65];
        let mut n = 0;
        while n < 64 {
            t[n] = (1u64 << n) - 1;
            n += 1;
        }
        t
    };
    // lo = 64 only with n = 0, whose bits are none at any shift.
    LOW[hi - lo].wrapping_shl(lo as u32)
}

/// The columns `lo..hi` (≤ 8) of every row of a tile.
#[inline]
pub fn columns(lo: usize, hi: usize) -> u64 {
    span(lo, hi) * 0x0101_0101_0101_0101
}

/// The rows `lo..hi` (≤ 8) of a tile, every column.
#[inline]
pub fn rows(lo: usize, hi: usize) -> u64 {
    span(lo * SIDE, hi * SIDE)
}

/// An `nx × ny` grid of cells in tiles, row-major by tile.
#[derive(Clone, Debug, Default)]
pub struct TileGrid {
    nx: usize,
    ny: usize,
    /// Tiles per row and per column.
    tnx: usize,
    tny: usize,
    tiles: Vec<Tile>,
}

impl TileGrid {
    pub fn new(nx: usize, ny: usize) -> TileGrid {
        let (tnx, tny) = (nx.div_ceil(SIDE), ny.div_ceil(SIDE));
        TileGrid { nx, ny, tnx, tny, tiles: vec![Tile::default(); tnx * tny] }
    }

    /// Storage index of tile `(ti, tj)` (see the module docs for the chunks).
    #[inline]
    fn index(&self, ti: usize, tj: usize) -> usize {
        let (cj, rj, ci, ri) = (tj / CHUNK, tj % CHUNK, ti / CHUNK, ti % CHUNK);
        let rows = (self.tny - cj * CHUNK).min(CHUNK);
        let cols = (self.tnx - ci * CHUNK).min(CHUNK);
        cj * CHUNK * self.tnx + ci * CHUNK * rows + rj * cols + ri
    }

    /// Bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.tiles.len() * std::mem::size_of::<Tile>()
    }

    pub fn clear(&mut self) {
        self.tiles.fill(Tile::default());
    }

    /// The tile holding cell `(i, j)` and the cell's bit in it.
    #[inline]
    pub fn locate(&self, i: usize, j: usize) -> (usize, u64) {
        (self.index(i / SIDE, j / SIDE), 1u64 << ((j % SIDE) * SIDE + i % SIDE))
    }

    #[inline]
    pub fn tile(&self, t: usize) -> &Tile {
        &self.tiles[t]
    }

    #[inline]
    pub fn tile_mut(&mut self, t: usize) -> &mut Tile {
        &mut self.tiles[t]
    }

    /// Whether cell `(i, j)` is set in plane `p`.
    #[inline]
    pub fn get(&self, p: Plane, i: usize, j: usize) -> bool {
        let (t, bit) = self.locate(i, j);
        self.tiles[t].plane(p) & bit != 0
    }

    /// Sets cell `(i, j)` in plane `p`.
    #[inline]
    pub fn set(&mut self, p: Plane, i: usize, j: usize) {
        let (t, bit) = self.locate(i, j);
        *self.tiles[t].plane_mut(p) |= bit;
    }

    /// Calls `f(tiles, storage index, mask, tile column, tile row)` for each tile meeting the
    /// cells `r` (clipped to the grid), `mask` holding the cells of `r` in that tile; tiles in
    /// row-major order.
    #[inline]
    pub fn for_range(&mut self, r: CellRange, mut f: impl FnMut(&mut [Tile], usize, u64, usize, usize)) {
        let (i1, j1) = (r.i1.min(self.nx), r.j1.min(self.ny));
        if r.i0 >= i1 || r.j0 >= j1 {
            return;
        }
        let (ti0, ti1) = (r.i0 / SIDE, (i1 - 1) / SIDE);
        let col_mask = |ti: usize| {
            let base = ti * SIDE;
            columns(r.i0.max(base) - base, i1.min(base + SIDE) - base)
        };
        // Interior tile columns are whole; only the first and last are cut.
        let (first, last, whole) = (col_mask(ti0), col_mask(ti1), columns(0, SIDE));
        for tj in r.j0 / SIDE..=(j1 - 1) / SIDE {
            let base = tj * SIDE;
            let in_rows = rows(r.j0.max(base) - base, j1.min(base + SIDE) - base);
            let mut t = self.index(ti0, tj);
            for ti in ti0..=ti1 {
                // Along a row of tiles the slots follow one another inside a chunk.
                if ti > ti0 {
                    t = if ti % CHUNK == 0 { self.index(ti, tj) } else { t + 1 };
                }
                let cols = if ti == ti0 { first } else if ti == ti1 { last } else { whole };
                f(&mut self.tiles, t, cols & in_rows, ti, tj);
            }
        }
    }

    /// Asks the cache for the tiles meeting `r` ahead of a pass over them: the misses of a
    /// cold strip (one per 8 rows) then overlap instead of coming one at a time. Chunk by chunk,
    /// where a row of tiles is contiguous (one prefetch per cache line, not per tile) and the
    /// next row lies a fixed stride on.
    #[inline]
    pub fn prefetch_range(&self, r: CellRange) {
        let (i1, j1) = (r.i1.min(self.nx), r.j1.min(self.ny));
        if r.i0 >= i1 || r.j0 >= j1 {
            return;
        }
        let (ti0, ti1, tj0, tj1) = (r.i0 / SIDE, (i1 - 1) / SIDE, r.j0 / SIDE, (j1 - 1) / SIDE);
        for cj in tj0 / CHUNK..=tj1 / CHUNK {
            let (a, b) = (tj0.max(cj * CHUNK), tj1.min(cj * CHUNK + CHUNK - 1));
            for ci in ti0 / CHUNK..=ti1 / CHUNK {
                let (c, d) = (ti0.max(ci * CHUNK), ti1.min(ci * CHUNK + CHUNK - 1));
                let (first, stride, run) = (self.index(c, a), (self.tnx - ci * CHUNK).min(CHUNK), d - c + 1);
                crate::prefetch::rect(&self.tiles, first, run, stride, b - a + 1);
            }
        }
    }

    /// Set cells of plane `p`.
    pub fn ones(&self, p: Plane) -> u64 {
        self.tiles.iter().map(|t| t.plane(p).count_ones() as u64).sum()
    }

    /// Calls `f(i, j)` for each set cell of plane `p`, tiles in row-major order.
    pub fn for_ones(&self, p: Plane, mut f: impl FnMut(usize, usize)) {
        for tj in 0..self.tny {
            for ti in 0..self.tnx {
                let mut bits = self.tiles[self.index(ti, tj)].plane(p);
                while bits != 0 {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    f(ti * SIDE + b % SIDE, tj * SIDE + b / SIDE);
                }
            }
        }
    }

    /// Words of a row-major bitset of `nx · ny` bits.
    pub fn row_major_words(&self) -> usize {
        (self.nx * self.ny).div_ceil(64)
    }

    /// Plane `p` as a row-major bitset (bit `j·nx + i` is cell `(i, j)`).
    pub fn plane_words(&self, p: Plane) -> Vec<u64> {
        let mut words = vec![0u64; self.row_major_words()];
        for j in 0..self.ny {
            let shift = (j % SIDE) * SIDE;
            for ti in 0..self.tnx {
                let byte = (self.tiles[self.index(ti, j / SIDE)].plane(p) >> shift) & 0xFF;
                let at = j * self.nx + ti * SIDE;
                words[at >> 6] |= byte << (at & 63);
                if (at & 63) + SIDE > 64 && byte >> (64 - (at & 63)) != 0 {
                    words[(at >> 6) + 1] |= byte >> (64 - (at & 63));
                }
            }
        }
        words
    }

    /// Replaces plane `p` by a row-major bitset of [`TileGrid::row_major_words`] words whose
    /// bits past the last cell are clear.
    pub fn set_plane(&mut self, p: Plane, words: &[u64]) {
        assert_eq!(words.len(), self.row_major_words(), "row-major bitset length");
        self.tiles.iter_mut().for_each(|t| *t.plane_mut(p) = 0);
        for j in 0..self.ny {
            let shift = (j % SIDE) * SIDE;
            for ti in 0..self.tnx {
                let at = j * self.nx + ti * SIDE;
                let mut byte = words[at >> 6] >> (at & 63);
                if (at & 63) + SIDE > 64 && (at >> 6) + 1 < words.len() {
                    byte |= words[(at >> 6) + 1] << (64 - (at & 63));
                }
                let valid = (self.nx - ti * SIDE).min(SIDE);
                let t = self.index(ti, j / SIDE);
                *self.tiles[t].plane_mut(p) |= (byte & span(0, valid)) << shift;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `span` is bits lo..hi for every 0 ≤ lo ≤ hi ≤ 64, the empty and the full word included.
    #[test]
    fn span_holds_bits_lo_to_hi() {
        for lo in 0..=64 {
            for hi in lo..=64 {
                let want = (lo..hi).fold(0u64, |w, b| w | 1 << b);
                assert_eq!(span(lo, hi), want, "span({lo}, {hi})");
            }
        }
    }

    /// Every tile has its own storage slot.
    #[test]
    fn chunked_index_is_a_bijection() {
        for (nx, ny) in [(1, 1), (8, 8), (129, 7), (1000, 1000), (300, 1250), (17 * 8, 33 * 8 + 1)] {
            let g = TileGrid::new(nx, ny);
            let mut seen = vec![false; g.tiles.len()];
            for tj in 0..g.tny {
                for ti in 0..g.tnx {
                    let t = g.index(ti, tj);
                    assert!(!seen[t], "{nx} × {ny}: tile ({ti}, {tj}) shares slot {t}");
                    seen[t] = true;
                }
            }
            assert!(seen.iter().all(|&s| s));
        }
    }

    proptest! {
        /// A row-major bitset survives the round trip through the tiles, and `get` reads it.
        #[test]
        fn row_major_round_trip(nx in 1usize..300, ny in 1usize..300, seed in any::<u64>()) {
            let mut g = TileGrid::new(nx, ny);
            let mut words = vec![0u64; g.row_major_words()];
            let mut s = seed | 1;
            for idx in 0..nx * ny {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                if s & 1 == 1 { words[idx >> 6] |= 1 << (idx & 63); }
            }
            g.set_plane(Plane::Seen, &words);
            prop_assert_eq!(g.plane_words(Plane::Seen), words.clone());
            prop_assert_eq!(g.ones(Plane::Seen), words.iter().map(|w| w.count_ones() as u64).sum::<u64>());
            for idx in 0..nx * ny {
                prop_assert_eq!(g.get(Plane::Seen, idx % nx, idx / nx), words[idx >> 6] >> (idx & 63) & 1 == 1);
            }
            prop_assert_eq!(g.ones(Plane::Covered), 0);
        }

        /// `for_range` hands each tile its own slot, `index(ti, tj)`, across chunk boundaries
        /// and the narrower chunks at the grid's east and north edges.
        #[test]
        fn range_slots_are_the_tiles_index(nx in 1usize..600, ny in 1usize..300, a in 0usize..650, b in 0usize..650, c in 0usize..350, d in 0usize..350) {
            let r = CellRange { i0: a.min(b), i1: a.max(b), j0: c.min(d), j1: c.max(d) };
            let mut g = TileGrid::new(nx, ny);
            let mut slots = Vec::new();
            g.for_range(r, |_, t, _, ti, tj| slots.push((t, ti, tj)));
            for (t, ti, tj) in slots {
                prop_assert_eq!(t, g.index(ti, tj), "tile ({}, {})", ti, tj);
            }
        }

        /// `for_range` masks are exactly the cells of the range.
        #[test]
        fn range_masks_are_the_range(nx in 1usize..40, ny in 1usize..40, a in 0usize..45, b in 0usize..45, c in 0usize..45, d in 0usize..45) {
            let r = CellRange { i0: a.min(b), i1: a.max(b), j0: c.min(d), j1: c.max(d) };
            let mut g = TileGrid::new(nx, ny);
            g.for_range(r, |tiles, t, m, _, _| tiles[t].covered |= m);
            for j in 0..ny {
                for i in 0..nx {
                    let inside = i >= r.i0 && i < r.i1 && j >= r.j0 && j < r.j1;
                    prop_assert_eq!(g.get(Plane::Covered, i, j), inside);
                }
            }
            let mut n = 0;
            g.for_ones(Plane::Covered, |i, j| { n += 1; assert!(i < nx && j < ny); });
            prop_assert_eq!(n as u64, g.ones(Plane::Covered));
        }
    }
}
