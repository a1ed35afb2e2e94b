//! The geofence: drones stay in the free space of the map ([`crate::map`]).
//!
//! A drone's step is first vertical (altitude limits (4), and never below the roof of a
//! building it is over), then horizontal against the boundary of the free space at its new
//! altitude. A horizontal move that would cross that boundary stops just short of it
//! ([`STANDOFF_M`]) and then slides: the rest of the move is tried along x alone, then along
//! y alone, each stopped the same way. So a drone pushing into a wall at an angle slides along
//! it, as the rectangle's border clamp lets it. A step that stopped anything counts as one
//! geofence hit for that drone.

use crate::map::Map;

/// Distance kept from the boundary after a stop, metres.
pub const STANDOFF_M: f64 = 1.0e-6;

/// The first t ∈ [0, 1] at which `p + t·d` reaches the boundary of the free space at `z_m`.
fn first_hit(map: &Map, p: [f64; 2], d: [f64; 2], z_m: f64) -> Option<f64> {
    let mut best = map.outline.first_hit(p, d);
    for z in map.zones.iter().filter(|z| z.blocks_at(z_m)) {
        if let Some(t) = z.ring.first_hit(p, d) {
            best = Some(best.map_or(t, |b: f64| b.min(t)));
        }
    }
    best
}

/// Moves `p` by `d` until the boundary; returns the new point and whether it stopped.
fn advance(map: &Map, p: [f64; 2], d: [f64; 2], z_m: f64) -> ([f64; 2], bool) {
    match first_hit(map, p, d, z_m) {
        None => ([p[0] + d[0], p[1] + d[1]], false),
        Some(t) => {
            let len = d[0].hypot(d[1]);
            let t = (t - STANDOFF_M / len).max(0.0);
            ([p[0] + t * d[0], p[1] + t * d[1]], true)
        }
    }
}

/// Applies one step to the state `s = [x, y, z]`: `dz` is the vertical move already limited
/// to [z_min, z_max] by the caller, `dxy` the horizontal one. Returns whether the geofence
/// stopped anything.
pub fn step(map: &Map, s: &mut [f64; 3], dxy: [f64; 2], z_new_m: f64) -> bool {
    let floor = map.floor_m(s[0], s[1]);
    let z = z_new_m.max(floor);
    let mut hit = z != z_new_m;
    let p = [s[0], s[1]];
    let (q, stopped) = advance(map, p, dxy, z);
    let mut q = q;
    if stopped {
        hit = true;
        let rest = [p[0] + dxy[0] - q[0], p[1] + dxy[1] - q[1]];
        for axis in [[rest[0], 0.0], [0.0, rest[1]]] {
            if axis != [0.0, 0.0] {
                q = advance(map, q, axis, z).0;
            }
        }
    }
    // Rounding can leave a point a hair outside; the start of the step was free (unless the
    // drone sits exactly on the border, where a rectangle may start it).
    if map.blocked(q[0], q[1], z) && !map.blocked(p[0], p[1], z) {
        q = p;
    }
    *s = [q[0], q[1], z];
    hit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{NoFlyConfig, ScenarioConfig};
    use proptest::prelude::*;

    fn map_with_zone(height_m: f64) -> Map {
        let mut cfg = ScenarioConfig::default();
        cfg.no_fly = vec![NoFlyConfig { polygon: vec![[40.0, 40.0], [60.0, 40.0], [60.0, 60.0], [40.0, 60.0]], height_m }];
        Map::from_config(&cfg)
    }

    #[test]
    fn a_drone_stops_at_a_zone_and_slides_along_it() {
        let map = map_with_zone(f64::INFINITY);
        let mut s = [39.95, 50.0, 10.0];
        assert!(step(&map, &mut s, [0.1, 0.05], 10.0));
        assert!(s[0] < 40.0 && s[0] > 40.0 - 1e-5, "stopped at the wall: {s:?}");
        assert!((s[1] - 50.05).abs() < 1e-9, "slid along y: {s:?}");
        let mut s = [30.0, 50.0, 10.0];
        assert!(!step(&map, &mut s, [0.1, 0.0], 10.0));
        assert_eq!(s, [30.1, 50.0, 10.0]);
    }

    #[test]
    fn buildings_block_below_their_height_only() {
        let map = map_with_zone(8.0);
        let mut low = [39.95, 50.0, 7.0];
        assert!(step(&map, &mut low, [0.1, 0.0], 7.0));
        let mut high = [39.95, 50.0, 9.0];
        assert!(!step(&map, &mut high, [0.1, 0.0], 9.0));
        // Over the roof a drone cannot descend below it.
        let mut over = [45.0, 50.0, 8.05];
        assert!(step(&map, &mut over, [0.0, 0.0], 7.95));
        assert_eq!(over[2], 8.0);
    }

    proptest! {
        /// From any free point, any move ends in the free space.
        #[test]
        fn moves_never_enter_the_keep_out(x in 0.0f64..100.0, y in 0.0f64..100.0, dx in -3.0f64..3.0, dy in -3.0f64..3.0, z in 6.0f64..15.0) {
            let map = map_with_zone(10.0);
            prop_assume!(!map.blocked(x, y, z));
            let mut s = [x, y, z];
            step(&map, &mut s, [dx, dy], z);
            prop_assert!(!map.blocked(s[0], s[1], s[2]), "{:?}", s);
        }
    }
}
