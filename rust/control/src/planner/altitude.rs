//! Overflying buildings: which ones the planner flies over, and the altitude floor that gets
//! every drone above a roof before it is over it.
//!
//! A building (a zone of finite height h) is overflown when h + [`ROOF_CLEARANCE_M`] ≤ z_max:
//! the planner leaves it in the sweep (its roof is coverable ground, seen from above) and
//! raises each drone's reference altitude to at least h + clearance while the drone is within
//! its look-ahead of the building's bounding box. The look-ahead is the distance the drone
//! covers at its current planar speed while climbing there at u_z,max, times
//! [`LOOKAHEAD_FACTOR`], plus [`WAYPOINT_MARGIN_M`]. Taller buildings are obstacles, like
//! no-fly zones. Over the roof the floor holds (the drone is inside the box).

use swarmcover::map::Map;

/// Height above a roof at which drones overfly it, metres.
pub const ROOF_CLEARANCE_M: f64 = 0.5;
/// Safety factor on the climb look-ahead (the NMPC tracks z̄ below u_z,max).
pub const LOOKAHEAD_FACTOR: f64 = 2.0;
/// Distance to a building's box within which the floor always holds, metres.
pub const WAYPOINT_MARGIN_M: f64 = 2.0;

/// Whether a building of `height_m` is overflown (else it is an obstacle of the sweep).
pub fn overflown(height_m: f64, z_max_m: f64) -> bool {
    height_m.is_finite() && height_m + ROOF_CLEARANCE_M <= z_max_m
}

/// Distance from `(x, y)` to the box `b` = [x0, y0, x1, y1], metres (0 inside).
fn box_distance(b: &[f64; 4], x: f64, y: f64) -> f64 {
    let dx = (b[0] - x).max(0.0).max(x - b[2]);
    let dy = (b[1] - y).max(0.0).max(y - b[3]);
    (dx * dx + dy * dy).sqrt()
}

/// The altitude floor of a drone at `s` = (x, y, z) moving at planar speed `speed_mps`: the
/// highest overflown roof + clearance within its look-ahead, else 0.
pub fn roof_floor_m(map: &Map, s: &[f64; 3], speed_mps: f64, u_z_max_mps: f64, z_max_m: f64) -> f64 {
    map.zones
        .iter()
        .filter(|z| overflown(z.height_m, z_max_m))
        .filter_map(|z| {
            let floor = z.height_m + ROOF_CLEARANCE_M;
            let climb_s = (floor - s[2]).max(0.0) / u_z_max_mps.max(1e-9);
            let look = LOOKAHEAD_FACTOR * climb_s * speed_mps + WAYPOINT_MARGIN_M;
            (box_distance(&z.ring.bbox, s[0], s[1]) <= look).then_some(floor)
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmcover::map::{Ring, Zone};

    #[test]
    fn floors_rise_near_low_buildings_only() {
        let map = Map {
            outline: Ring::rect(0.0, 0.0, 100.0, 100.0),
            holes: vec![],
            zones: vec![
                Zone::new(Ring::rect(40.0, 40.0, 60.0, 60.0), 8.0, 15.0),
                Zone::new(Ring::rect(80.0, 0.0, 90.0, 10.0), 14.8, 15.0),
            ],
            plain: false,
        };
        assert!(overflown(8.0, 15.0) && !overflown(14.8, 15.0) && !overflown(f64::INFINITY, 15.0));
        // At rest far away: no floor; moving toward it at 1 m/s from 6 m: 2·25 s·1 m/s + 2 m look-ahead.
        assert_eq!(roof_floor_m(&map, &[10.0, 50.0, 6.0], 0.0, 0.1, 15.0), 0.0);
        assert_eq!(roof_floor_m(&map, &[10.0, 50.0, 6.0], 1.0, 0.1, 15.0), 8.5);
        assert_eq!(roof_floor_m(&map, &[-20.0, 50.0, 6.0], 1.0, 0.1, 15.0), 0.0);
        // Over the roof the floor holds; the 14.8 m building is never a floor.
        assert_eq!(roof_floor_m(&map, &[50.0, 50.0, 9.0], 0.0, 0.1, 15.0), 8.5);
        assert_eq!(roof_floor_m(&map, &[85.0, 5.0, 6.0], 0.0, 0.1, 15.0), 0.0);
    }
}
