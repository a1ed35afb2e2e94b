//! The map: the area's outline, its holes and the keep-out zones, in metres.
//!
//! - **Coverable ground** = outline − holes (even–odd: a hole inside a hole is an island) −
//!   footprints of zones of infinite height. A building's roof is coverable (seen from above).
//! - **Free space** at altitude z = outline − zones whose height exceeds z. The geofence
//!   ([`crate::geofence`]) keeps every drone in it.
//! - The raster covers the bounding box `[0, max x] × [0, max y]` of the outline; cells whose
//!   centres are not coverable never count (see [`mask`]).
//!
//! | file | what |
//! |---|---|
//! | [`ring`] | polygon ring primitives (containment, crossings, hits, nearest point) |
//! | [`validate`] | config checks, each error naming its field |
//! | [`mask`] | scanline fill of the coverable raster cells and of the obstacle-height grid |
//! | [`reach`] | connectivity of the free space and reachability of coverable ground |
//! | [`procedural`] | zones drawn from the episode seed (`[no_fly_random]`) |

pub mod mask;
pub mod procedural;
pub mod reach;
pub mod ring;
pub mod validate;

use crate::config::{AreaKind, ScenarioConfig};
use crate::geometry::Rect;
pub use ring::Ring;

/// A keep-out zone: `height_m` = ∞ for a no-fly zone of all altitudes, finite for a building.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    pub ring: Ring,
    pub height_m: f64,
}

impl Zone {
    /// A zone of `height_m`; a building at least `z_max_m` tall blocks every altitude a drone
    /// can reach, so it becomes a no-fly zone (its roof cannot be seen from above).
    pub fn new(ring: Ring, height_m: f64, z_max_m: f64) -> Zone {
        Zone { ring, height_m: if height_m >= z_max_m { f64::INFINITY } else { height_m } }
    }
    pub fn is_no_fly(&self) -> bool {
        self.height_m == f64::INFINITY
    }
    /// Whether a drone at altitude `z_m` may not be over this zone.
    #[inline]
    pub fn blocks_at(&self, z_m: f64) -> bool {
        z_m < self.height_m
    }
}

/// Outline, holes and zones of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Map {
    pub outline: Ring,
    pub holes: Vec<Ring>,
    pub zones: Vec<Zone>,
    /// The paper's plain rectangle: no holes, no zones, no polygon. The engine then takes the
    /// original code paths (border clamp, no mask), bit for bit.
    pub plain: bool,
}

impl Map {
    /// The static map of a config (procedural zones are added at reset).
    pub fn from_config(cfg: &ScenarioConfig) -> Map {
        let a = &cfg.area;
        let outline = match a.kind {
            AreaKind::Rectangle => Ring::rect(0.0, 0.0, a.width_m, a.height_m),
            AreaKind::Polygon => Ring::new(a.outline.clone()),
        };
        let holes = a.holes.iter().map(|h| Ring::new(h.clone())).collect();
        let zones = cfg.no_fly.iter().map(|z| Zone::new(Ring::new(z.polygon.clone()), z.height_m, cfg.drones.z_max_m)).collect();
        let plain = a.kind == AreaKind::Rectangle && a.holes.is_empty() && cfg.no_fly.is_empty() && cfg.no_fly_random.count == 0;
        Map { outline, holes, zones, plain }
    }

    /// The raster's extent `[0, max x] × [0, max y]`, metres.
    pub fn bounds(&self) -> Rect {
        Rect { x0: 0.0, y0: 0.0, x1: self.outline.bbox[2], y1: self.outline.bbox[3] }
    }

    /// Whether ground at `(x, y)` counts toward coverage.
    pub fn coverable(&self, x: f64, y: f64) -> bool {
        self.outline.contains(x, y)
            && self.holes.iter().filter(|h| h.contains(x, y)).count() % 2 == 0
            && !self.zones.iter().any(|z| z.is_no_fly() && z.ring.contains(x, y))
    }

    /// Whether a drone at `(x, y, z)` is outside the free space.
    pub fn blocked(&self, x: f64, y: f64, z_m: f64) -> bool {
        !self.outline.contains(x, y) || self.zones.iter().any(|zn| zn.blocks_at(z_m) && zn.ring.contains(x, y))
    }

    /// The lowest altitude allowed at `(x, y)`: the height of a building there, else 0.
    pub fn floor_m(&self, x: f64, y: f64) -> f64 {
        self.zones.iter().filter(|z| !z.is_no_fly() && z.ring.contains(x, y)).map(|z| z.height_m).fold(0.0, f64::max)
    }

    /// Exact coverable area, m²: outline − (holes, even–odd) − no-fly zones, by polygon
    /// boolean operations (geo). On the plain rectangle, width × height.
    pub fn coverable_area_m2(&self) -> f64 {
        use geo::Area;
        if self.holes.is_empty() && self.zones.is_empty() {
            return self.outline.signed_area_m2().abs();
        }
        self.coverable_geo().unsigned_area()
    }

    /// The coverable ground as a geo multipolygon.
    pub fn coverable_geo(&self) -> geo::MultiPolygon<f64> {
        use geo::BooleanOps;
        let mut holes = geo::MultiPolygon::<f64>::new(vec![]);
        for h in &self.holes {
            holes = holes.xor(&geo::MultiPolygon::new(vec![h.to_geo()]));
        }
        let mut cover = geo::MultiPolygon::new(vec![self.outline.to_geo()]).difference(&holes);
        for z in self.zones.iter().filter(|z| z.is_no_fly()) {
            cover = cover.difference(&geo::MultiPolygon::new(vec![z.ring.to_geo()]));
        }
        cover
    }

    /// The nearest point on the boundary of the free space at altitude `z_m` (outline edges and
    /// the edges of zones that block at `z_m`) and its distance, metres.
    pub fn nearest_keep_out(&self, x: f64, y: f64, z_m: f64) -> ([f64; 2], f64) {
        let mut best = self.outline.nearest_boundary(x, y);
        for z in self.zones.iter().filter(|z| z.blocks_at(z_m)) {
            if z.ring.bbox_dist2(x, y) < best.1 {
                let c = z.ring.nearest_boundary(x, y);
                if c.1 < best.1 {
                    best = c;
                }
            }
        }
        (best.0, best.1.sqrt())
    }
}

/// Start positions `(x, y)` of the drones: a grid of `ceil(√N)` columns with the leader at the
/// top-left, `start_spacing_m` apart.
pub fn start_positions(cfg: &ScenarioConfig) -> Vec<[f64; 2]> {
    let d = &cfg.drones;
    let n = cfg.n_drones;
    let cols = (n as f64).sqrt().ceil() as usize;
    let top = validate::bounds(&cfg.area)[1];
    (0..n)
        .map(|k| {
            let (c, r) = (k % cols, k / cols);
            match d.start_xy_m {
                Some([sx, sy]) => [sx + c as f64 * d.start_spacing_m, sy - r as f64 * d.start_spacing_m],
                None => [0.0 + d.start_margin_m + c as f64 * d.start_spacing_m, top - d.start_margin_m - r as f64 * d.start_spacing_m],
            }
        })
        .collect()
}

/// Exact area of the union of `rects` within the coverable ground of `map`, m² (geo boolean
/// operations): the oracle the raster is tested against on maps.
pub fn coverable_union_area_m2(map: &Map, rects: &[Rect]) -> f64 {
    use geo::{Area, BooleanOps};
    let mut union = geo::MultiPolygon::<f64>::new(vec![]);
    for r in rects.iter().filter(|r| r.area_m2() > 0.0) {
        union = union.union(&geo::MultiPolygon::new(vec![Ring::rect(r.x0, r.y0, r.x1, r.y1).to_geo()]));
    }
    let cover = map.coverable_geo();
    union.intersection(&cover).unsigned_area()
}

#[cfg(test)]
mod tests;
