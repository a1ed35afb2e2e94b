//! The observation patch kept per drone between steps, so a step recomputes only the patch
//! cells whose map cells changed.
//!
//! A drone's egocentric patch ([`CoverageRaster::patch_into`](crate::coverage::CoverageRaster::patch_into))
//! reads the map cells its patch geometry names: per patch row and column a range of map cells,
//! which moves only when the drone crosses a map cell's centre (1 m at the defaults; a drone
//! moves ≤ 0.1 m per step). Between two observations the map changes only under the strips of
//! new cells the footprints added. So each drone keeps its last patch, the geometry it was
//! computed for and the map's change count then; the raster keeps the ranges of map cells each
//! change touched since the step began. An observation with the same geometry recomputes just
//! the patch cells over those ranges, from the same sums and the same reciprocals as a full
//! patch, so its values are the full patch's bit for bit.
//!
//! The entries are kept as [`crate::per_drone::PerDrone`] (a failed lock computes the patch in
//! full; a cloned raster starts with an empty cache).

/// Largest patch side kept in the cache; larger patches are computed in full every time.
pub const CACHED_PATCH_MAX: usize = 16;

/// Most changed map ranges a cached patch is brought up to date over; with more (a large
/// swarm's strips) it is computed in full, so no drone scans the whole swarm's changes.
pub const DIRTY_SCAN_MAX: usize = 48;

/// Where a `p × p` patch reads the map: per patch column and row the half-open range of map
/// columns / rows, [`OUTSIDE`] for both where the cell's centre lies outside the raster. Along
/// the inside run, both bounds ascend with the column and descend with the row (row 0 is
/// north), the cell holding a centre included: so the cells meeting a map range are one run of
/// rows by one of columns.
/// Entries past `p` are zero, so two geometries compare equal exactly when they read the same
/// map cells (`p = 0`: none computed yet). u32 keeps an entry to 4 cache lines at 16 cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PatchGeom<const MAXP: usize> {
    pub p: usize,
    pub c_lo: [u32; MAXP],
    pub c_hi: [u32; MAXP],
    pub r_lo: [u32; MAXP],
    pub r_hi: [u32; MAXP],
}

/// A range bound of a patch cell whose centre lies outside the raster.
pub const OUTSIDE: u32 = u32::MAX;

impl<const MAXP: usize> PatchGeom<MAXP> {
    pub const NONE: Self = PatchGeom { p: 0, c_lo: [0; MAXP], c_hi: [0; MAXP], r_lo: [0; MAXP], r_hi: [0; MAXP] };

    /// The run `[c0, c1)` of columns inside the raster (the area is a rectangle, so they are
    /// contiguous).
    pub fn inside_columns(&self) -> (usize, usize) {
        inside_run(&self.c_lo[..self.p])
    }

    /// The run `[r0, r1)` of rows inside the raster.
    pub fn inside_rows(&self) -> (usize, usize) {
        inside_run(&self.r_lo[..self.p])
    }
}

/// The run of entries of `lo` that are not [`OUTSIDE`] (one run: the area is a rectangle).
fn inside_run(lo: &[u32]) -> (usize, usize) {
    let start = lo.iter().position(|&v| v != OUTSIDE).unwrap_or(lo.len());
    let end = start + lo[start..].iter().position(|&v| v == OUTSIDE).unwrap_or(lo.len() - start);
    (start, end)
}

/// A box around the centre `(cx, cy)` a geometry was computed at, for patches of `cell_m`
/// cells: every centre less than `dx.below_m` below `cx` or `dx.above_m` above it, and likewise
/// in y, reads the same map cells. Each bound is the distance, in its direction, to the value
/// where a range's floor, ceiling or truncation would change (or a column would leave or enter
/// the raster), less a rounding margin, so the box is exact, not a heuristic: a drone moves
/// ≤ 0.1 m per step and recomputes its geometry about once per map-cell crossing instead of
/// every step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stable {
    pub cx: f64,
    pub cy: f64,
    /// How far the centre may move (below, above) `cx`, metres.
    pub dx: Reach,
    /// How far the centre may move (below, above) `cy`, metres.
    pub dy: Reach,
    pub cell_m: f64,
}

/// How far a value may move down and up before something changes, metres (negative: not at
/// all).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub below_m: f64,
    pub above_m: f64,
}

impl Reach {
    /// Unbounded both ways.
    pub const ANY: Reach = Reach { below_m: f64::INFINITY, above_m: f64::INFINITY };
    /// No move at all.
    pub const NONE: Reach = Reach { below_m: -1.0, above_m: -1.0 };

    /// The tighter of the two bounds each way.
    #[inline]
    pub fn min(self, o: Reach) -> Reach {
        Reach { below_m: self.below_m.min(o.below_m), above_m: self.above_m.min(o.above_m) }
    }

    /// Whether moving by `d` (metres, either sign) from the value stays within (false for NaN).
    #[inline]
    pub fn holds(&self, d: f64) -> bool {
        d < self.above_m && -d < self.below_m
    }
}

impl Stable {
    /// No box (contains nothing).
    pub const NONE: Stable = Stable { cx: 0.0, cy: 0.0, dx: Reach::NONE, dy: Reach::NONE, cell_m: f64::NAN };

    /// Whether a patch of `cell_m` cells centred on `(x, y)` is known to read the same map
    /// cells (false for NaN).
    #[inline]
    pub fn contains(&self, x: f64, y: f64, cell_m: f64) -> bool {
        cell_m == self.cell_m && self.holds_x(x) && self.holds_y(y)
    }

    /// Whether a centre at `x` keeps the columns' map ranges (the box is the product of one
    /// interval per axis, each exact on its own).
    #[inline]
    pub fn holds_x(&self, x: f64) -> bool {
        self.dx.holds(x - self.cx)
    }

    /// Whether a centre at `y` keeps the rows' map ranges.
    #[inline]
    pub fn holds_y(&self, y: f64) -> bool {
        self.dy.holds(y - self.cy)
    }
}

/// One drone's last patch.
#[derive(Clone, Debug)]
pub struct PatchEntry {
    /// The geometry `values` were computed for ([`PatchGeom::NONE`]: never computed).
    pub geom: PatchGeom<CACHED_PATCH_MAX>,
    /// Where `geom` holds.
    pub stable: Stable,
    /// The raster's map change count when `values` were last brought up to date.
    pub change: u64,
    /// Row-major patch values (length p²).
    pub values: Vec<f32>,
}

impl Default for PatchEntry {
    fn default() -> Self {
        PatchEntry { geom: PatchGeom::NONE, stable: Stable::NONE, change: u64::MAX, values: Vec::new() }
    }
}

/// Per-drone patches of one raster.
pub type PatchCache = crate::per_drone::PerDrone<PatchEntry>;
