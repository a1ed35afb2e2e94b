//! Config checks of the map: every error names its field (`area.outline`, `area.holes[1]`,
//! `no_fly[2].polygon`, `no_fly_random.count`) and is raised before anything is built.

use super::reach::Reach;
use super::ring::{segments_intersect, Ring};
use super::{start_positions, Map};
use crate::config::{finite, non_negative, positive, AreaConfig, AreaKind, ScenarioConfig};
use crate::error::{Error, Result};

/// Most vertices one ring may have (validation is quadratic in them).
pub const MAX_VERTICES: usize = 1024;
/// Most holes plus static zones.
pub const MAX_POLYGONS: usize = 256;
/// Most procedural zones.
pub const MAX_RANDOM_ZONES: usize = 64;
/// Largest coordinate of a map, metres (the largest area side); the raster and memory limits
/// are usually stricter.
pub const MAX_COORD_M: f64 = crate::config::MAX_AREA_SIDE_M;

/// `[width, height]` of the raster's extent: the rectangle, or the outline's bounding box from
/// the origin (0 for an empty outline, which validation rejects).
pub fn bounds(a: &AreaConfig) -> [f64; 2] {
    match a.kind {
        AreaKind::Rectangle => [a.width_m, a.height_m],
        AreaKind::Polygon => a.outline.iter().fold([0.0f64, 0.0f64], |m, p| [m[0].max(p[0]), m[1].max(p[1])]),
    }
}

/// A ring from config vertices: at least 3, finite, within [0, MAX_COORD_M], simple, of
/// positive area.
fn ring(field: &str, pts: &[[f64; 2]]) -> Result<Ring> {
    if pts.len() < 3 {
        return Err(Error::config(field, format!("needs at least 3 vertices, got {}", pts.len())));
    }
    if pts.len() > MAX_VERTICES {
        return Err(Error::config(field, format!("has {} vertices (at most {MAX_VERTICES})", pts.len())));
    }
    for (i, p) in pts.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Error::config(field, format!("vertex {i} is not finite: {p:?}")));
        }
        if p[0] < 0.0 || p[1] < 0.0 || p[0] > MAX_COORD_M || p[1] > MAX_COORD_M {
            return Err(Error::config(field, format!("vertex {i} {p:?} lies outside [0, {MAX_COORD_M}] m (the map's origin is its bottom-left corner)")));
        }
    }
    let r = Ring::new(pts.to_vec());
    if r.self_intersects() {
        return Err(Error::config(field, "is self-intersecting or has repeated vertices"));
    }
    if r.signed_area_m2().abs() < 1e-6 {
        return Err(Error::config(field, "has zero area"));
    }
    Ok(r)
}

fn edges_cross(a: &Ring, b: &Ring) -> bool {
    let (p, q) = (a.bbox, b.bbox);
    if p[2] < q[0] || q[2] < p[0] || p[3] < q[1] || q[3] < p[1] {
        return false;
    }
    a.edges().any(|(s, t)| b.edges().any(|(u, v)| segments_intersect(s, t, u, v)))
}

/// `inner` lies in `outer` (no edge crossing, a vertex inside).
pub(crate) fn inside(inner: &Ring, outer: &Ring) -> bool {
    !edges_cross(inner, outer) && outer.contains(inner.pts[0][0], inner.pts[0][1])
}

/// `zone` covers some of `outline`'s interior (zones may reach past the outline).
fn overlaps_interior(zone: &Ring, outline: &Ring) -> bool {
    use geo::{Area, BooleanOps};
    zone.to_geo().intersection(&outline.to_geo()).unsigned_area() > 1e-9
}

/// `a` and `b` share no point.
pub(crate) fn disjoint(a: &Ring, b: &Ring) -> bool {
    !edges_cross(a, b) && !a.contains(b.pts[0][0], b.pts[0][1]) && !b.contains(a.pts[0][0], a.pts[0][1])
}

/// `[area]`: the rectangle's sides or the polygon's outline, and the holes.
pub fn area(cfg: &ScenarioConfig) -> Result<()> {
    let a = &cfg.area;
    let outline = match a.kind {
        AreaKind::Rectangle => {
            positive("area.width_m", a.width_m)?;
            positive("area.height_m", a.height_m)?;
            if !a.outline.is_empty() {
                return Err(Error::config("area.outline", "is only used with kind = \"polygon\""));
            }
            if a.width_m > MAX_COORD_M || a.height_m > MAX_COORD_M {
                return Err(Error::config("area.width_m", format!("sides must be at most {MAX_COORD_M} m")));
            }
            Ring::rect(0.0, 0.0, a.width_m, a.height_m)
        }
        AreaKind::Polygon => ring("area.outline", &a.outline)?,
    };
    if a.holes.len() > MAX_POLYGONS {
        return Err(Error::config("area.holes", format!("at most {MAX_POLYGONS} holes")));
    }
    let mut holes = Vec::with_capacity(a.holes.len());
    for (i, h) in a.holes.iter().enumerate() {
        let field = format!("area.holes[{i}]");
        let r = ring(&field, h)?;
        if !inside(&r, &outline) {
            return Err(Error::config(field, "must lie inside the outline"));
        }
        for (j, o) in holes.iter().enumerate() {
            if edges_cross(&r, o) {
                return Err(Error::config(field, format!("overlaps area.holes[{j}] (holes may nest, not cross)")));
            }
        }
        holes.push(r);
    }
    Ok(())
}

/// The start grid lies inside the outline.
pub fn start_grid(cfg: &ScenarioConfig) -> Result<()> {
    let map = Map::from_config(cfg);
    let [w, h] = bounds(&cfg.area);
    // The rectangle keeps its closed border (a start on it is fine, as before polygons).
    let inside = |p: &[f64; 2]| match cfg.area.kind {
        AreaKind::Rectangle => (0.0..=w).contains(&p[0]) && (0.0..=h).contains(&p[1]),
        AreaKind::Polygon => map.outline.contains(p[0], p[1]),
    };
    for (k, p) in start_positions(cfg).iter().enumerate() {
        if !inside(p) {
            let field = if cfg.drones.start_xy_m.is_some() { "drones.start_xy_m" } else { "drones.start_spacing_m" };
            return Err(Error::config(
                field,
                format!("the start grid of {} drones does not fit in the area (drone {k} would start at {p:?})", cfg.n_drones),
            ));
        }
    }
    Ok(())
}

/// `[[no_fly]]` and `[no_fly_random]`: zones valid, inside, disjoint, clear of the start; the
/// free space connected and all coverable ground reachable.
pub fn zones(cfg: &ScenarioConfig) -> Result<()> {
    if cfg.no_fly.len() + cfg.area.holes.len() > MAX_POLYGONS {
        return Err(Error::config("no_fly", format!("at most {MAX_POLYGONS} zones and holes together")));
    }
    let map = Map::from_config(cfg);
    let starts = start_positions(cfg);
    for (i, z) in cfg.no_fly.iter().enumerate() {
        let field = format!("no_fly[{i}].polygon");
        let r = ring(&field, &z.polygon)?;
        if z.height_m.is_nan() || z.height_m <= 0.0 {
            return Err(Error::config(format!("no_fly[{i}].height_m"), format!("must be > 0 (or inf), got {}", z.height_m)));
        }
        if !overlaps_interior(&r, &map.outline) {
            return Err(Error::config(field, "lies outside the area's outline"));
        }
        if let Some(j) = map.holes.iter().position(|h| !disjoint(&r, h)) {
            return Err(Error::config(field, format!("overlaps area.holes[{j}]")));
        }
        if let Some(j) = map.zones[..i].iter().position(|o| !disjoint(&r, &o.ring)) {
            return Err(Error::config(field, format!("overlaps no_fly[{j}]")));
        }
        if let Some(k) = starts.iter().position(|p| r.contains(p[0], p[1]) && cfg.drones.z_start_m < z.height_m) {
            return Err(Error::config(field, format!("covers the start position of drone {k} ({:?})", starts[k])));
        }
    }
    if map.coverable_area_m2() <= 0.0 {
        return Err(Error::config("no_fly", "the holes and zones leave no coverable ground"));
    }
    random(cfg)?;
    if !map.plain {
        let reach = Reach::new(&map, cfg);
        reach.check(&starts[0]).map_err(|m| Error::config(if cfg.no_fly.is_empty() { "area.outline" } else { "no_fly" }, m))?;
        if cfg.no_fly_random.count > 0 {
            super::procedural::probe(cfg, &map)?;
        }
    }
    Ok(())
}

/// `[no_fly_random]` ranges.
fn random(cfg: &ScenarioConfig) -> Result<()> {
    let r = &cfg.no_fly_random;
    if r.count > MAX_RANDOM_ZONES {
        return Err(Error::config("no_fly_random.count", format!("must be at most {MAX_RANDOM_ZONES}")));
    }
    positive("no_fly_random.size_min_m", r.size_min_m)?;
    positive("no_fly_random.size_max_m", r.size_max_m)?;
    if r.size_min_m > r.size_max_m {
        return Err(Error::config("no_fly_random.size_min_m", "must not exceed size_max_m"));
    }
    finite("no_fly_random.building_fraction", r.building_fraction)?;
    if !(0.0..=1.0).contains(&r.building_fraction) {
        return Err(Error::config("no_fly_random.building_fraction", "must lie in [0, 1]"));
    }
    positive("no_fly_random.height_min_m", r.height_min_m)?;
    positive("no_fly_random.height_max_m", r.height_max_m)?;
    if r.height_min_m > r.height_max_m {
        return Err(Error::config("no_fly_random.height_min_m", "must not exceed height_max_m"));
    }
    non_negative("no_fly_random.clearance_m", r.clearance_m)?;
    Ok(())
}
