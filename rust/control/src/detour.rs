//! Formation targets around zones (maps only). A follower's formation terms J_l and J_f pull it
//! straight towards the leader's and its chain neighbours' predicted positions; behind a wall
//! that pull points into the zone, the keep-out rows stop it, and nothing moves it along the
//! wall to the passage (the swarm then stays in Recovery for good: a corridor's 8 m passage held
//! six drones at 49 % coverage). When the segment from the follower to a target comes within
//! [`follower_erosion_m`] of a zone that blocks (exactly, on the zones' polygons) or crosses the
//! outline, the target is replaced, for this step, by the point the formation's ring distance
//! past the first corner of the shortest path through the followers' free space F (the map's
//! free space eroded by [`follower_erosion_m`], on a grid), on the ray from the follower through
//! that corner; the corner is the path's farthest node in sight, moved out to
//! [`corner_clear_m`] from the zones. The formation term, which holds the follower at the ring
//! distance from its target, then pulls it along the path's first leg to the corner, and the
//! next steps' paths take it on round the zone. On the plain rectangle there is no F and nothing changes (the
//! paper's behaviour).

use crate::planner::decompose::{Decomposition, Obstacles};
use std::sync::{Arc, Mutex};

use crate::planner::transit::{grid_size, nearest_free_node, DistanceField};
use swarmcover::map::ring::{closest_on_segment, segments_intersect};
use swarmcover::map::{Map, Ring};

/// Row height of F, metres (coarser than the leader's grid: F only routes, it does not cover).
pub const FOLLOWER_ROW_M: f64 = 1.0;

/// Erosion of F and the clearance of a visible segment: half of R_safe, metres. A follower
/// keeps R_safe from every zone (its keep-out rows), so its own position is well inside F.
pub fn follower_erosion_m(r_safe_m: f64) -> f64 {
    0.5 * r_safe_m
}

/// How far a detour's corner is kept from the zones: R_safe, the keep-out rows' buffer, and
/// a quarter more, metres.
pub fn corner_clear_m(r_safe_m: f64) -> f64 {
    1.25 * r_safe_m
}

/// Distance fields kept, most recent first (a few targets per step, each moving a node every
/// few steps).
const CACHED_FIELDS: usize = 16;

/// The followers' free space of one map.
#[derive(Debug)]
pub struct FollowerSpace {
    /// F on a grid, for the shortest paths.
    grid: Decomposition,
    /// The zones F is eroded from, and the outline.
    zones: Vec<Ring>,
    outline: Ring,
    clearance_m: f64,
    r_safe_m: f64,
    /// Shortest-path trees towards recent targets, by the target's grid node. A pure cache: a
    /// field depends on the node alone, so what it holds never changes a result.
    fields: Mutex<Vec<(usize, Arc<DistanceField>)>>,
}

impl FollowerSpace {
    /// The followers' free space of `map` (None on the plain rectangle); `overflown(h)` says
    /// whether a building of height h is flown over (as the planner decides).
    pub fn of_map(map: &Map, r_safe_m: f64, overflown: impl Fn(f64) -> bool) -> Option<FollowerSpace> {
        if map.plain {
            return None;
        }
        let beta = follower_erosion_m(r_safe_m);
        let obs = Obstacles::of_map(map, beta, overflown);
        let b = map.bounds();
        let grid = Decomposition::new(&obs, b.y1, FOLLOWER_ROW_M.max(crate::planner::row_height_m(b.x1, b.y1)));
        Some(FollowerSpace { grid, zones: obs.zones, outline: map.outline.clone(), clearance_m: beta, r_safe_m, fields: Mutex::new(vec![]) })
    }

    /// The shortest-path tree from the free node nearest `goal` (cached).
    fn field_towards(&self, goal: [f64; 2]) -> Option<Arc<DistanceField>> {
        let (nx, _) = grid_size(&self.grid);
        let node = nearest_free_node(&self.grid, goal, nx)?;
        let mut cache = self.fields.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = cache.iter().position(|(n, _)| *n == node) {
            let hit = cache.remove(i);
            cache.insert(0, hit.clone());
            return Some(hit.1);
        }
        let field = Arc::new(DistanceField::new(&self.grid, goal)?);
        cache.insert(0, (node, field.clone()));
        cache.truncate(CACHED_FIELDS);
        Some(field)
    }

    /// The length of the shortest path through F from `goal` to `p`, metres (∞ when there is
    /// none).
    pub fn path_length_m(&self, goal: [f64; 2], p: [f64; 2]) -> f64 {
        match self.field_towards(goal) {
            Some(f) => f.distance_to(&self.grid, p),
            None => f64::INFINITY,
        }
    }

    /// `p` moved straight away from the nearest zone to [`corner_clear_m`] from it (unchanged
    /// when it is that far already).
    fn clear_of_zones(&self, p: [f64; 2]) -> [f64; 2] {
        let nearest = self
            .zones
            .iter()
            .flat_map(|z| z.edges())
            .map(|(a, b)| closest_on_segment(p, a, b))
            .min_by(|a, b| dist(p, *a).total_cmp(&dist(p, *b)));
        let Some(q) = nearest else { return p };
        let d = dist(p, q);
        let want = corner_clear_m(self.r_safe_m);
        if d >= want || d <= 1e-9 {
            return p;
        }
        let t = want / d;
        [q[0] + t * (p[0] - q[0]), q[1] + t * (p[1] - q[1])]
    }

    /// Whether the segment `a`–`b` keeps the clearance from every zone (and does not cross
    /// the outline), exactly.
    pub fn visible(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let c2 = self.clearance_m * self.clearance_m;
        let crosses = |ring: &Ring| ring.edges().any(|(p, q)| segments_intersect(a, b, p, q));
        if crosses(&self.outline) {
            return false;
        }
        self.zones.iter().all(|z| {
            !z.contains(a[0], a[1]) && !crosses(z) && z.edges().all(|(p, q)| segment_dist2(a, b, p, q) >= c2)
        })
    }
}

/// The target trajectory a follower at `from` should use instead of `target` (predicted X(k),
/// k = 1…N_p), or `None` when the segment to the target's first point is visible (or F has no
/// path to it): every k gets the detour point, at the target's own altitude.
pub fn around_zones(space: &FollowerSpace, from: [f64; 2], target: &[[f64; 3]], ring_m: f64) -> Option<Vec<[f64; 3]>> {
    let goal = [target.first()?[0], target[0][1]];
    if space.visible(from, goal) {
        return None;
    }
    // The shortest path's nodes from the follower on towards the target; its first corner is
    // the farthest of them in sight (the first node if none is), moved out to `corner_clear_m`
    // from the zones: a corner nearer a zone than the follower's keep-out rows allow pulled a
    // follower held on them straight into the zone, and it stayed there.
    let path = space.field_towards(goal)?.nodes_back_from(&space.grid, from)?;
    let corner = path.iter().take_while(|&&q| space.visible(from, q)).last().copied().unwrap_or(path[0]);
    let p = beyond(from, space.clear_of_zones(corner), ring_m);
    Some(target.iter().map(|t| [p[0], p[1], t[2]]).collect())
}

/// The point `ring_m` past `corner` on the ray from `from` through it (`corner` itself when the
/// two coincide).
fn beyond(from: [f64; 2], corner: [f64; 2], ring_m: f64) -> [f64; 2] {
    let l = dist(from, corner);
    if l <= 1e-9 {
        return corner;
    }
    let t = ring_m / l;
    [corner[0] + t * (corner[0] - from[0]), corner[1] + t * (corner[1] - from[1])]
}

/// Squared distance between the segments `a`–`b` and `p`–`q`.
fn segment_dist2(a: [f64; 2], b: [f64; 2], p: [f64; 2], q: [f64; 2]) -> f64 {
    if segments_intersect(a, b, p, q) {
        return 0.0;
    }
    let d2 = |x: [f64; 2], y: [f64; 2]| (x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2);
    [d2(a, closest_on_segment(a, p, q)), d2(b, closest_on_segment(b, p, q)), d2(p, closest_on_segment(p, a, b)), d2(q, closest_on_segment(q, a, b))]
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_detour_point_lies_a_ring_past_the_corner() {
        assert_eq!(beyond([0.0, 0.0], [10.0, 0.0], 5.0), [15.0, 0.0]);
        assert_eq!(beyond([1.0, 1.0], [1.0, 1.0], 5.0), [1.0, 1.0]);
    }

    /// A wall x ∈ [55, 58] with a passage y ∈ [10, 18] (the `corridor` map's first wall): a
    /// follower behind it at (60, 3) with its neighbour at (51, 5) is sent up towards the
    /// passage, not into the wall; with the passage in sight nothing changes.
    #[test]
    fn a_target_behind_a_wall_is_reached_through_the_passage() {
        let path = format!("{}/../../pettingzoo_env/swarmcover/scenarios/corridor.toml", env!("CARGO_MANIFEST_DIR"));
        let cfg = swarmcover::config::ScenarioConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let map = Map::from_config(&cfg);
        let space = FollowerSpace::of_map(&map, 2.0, |_| false).unwrap();
        let target = vec![[51.0, 5.0, 12.0]; 5];
        let t = around_zones(&space, [60.0, 3.0], &target, 10.0).expect("the wall is in the way");
        assert!(t[0][1] > 10.0 && (t[0][0] - 60.0).abs() < 3.0 && t[0][2] == 12.0, "{t:?}");
        assert_eq!(t.len(), 5);
        let seen = vec![[51.0, 14.0, 12.0]; 5];
        assert_eq!(around_zones(&space, [62.0, 14.0], &seen, 10.0), None);
        // Exactly: a follower R_safe from the passage's corner sees through the passage.
        assert!(space.visible([54.13, 16.2], [70.89, 13.5]));
        assert!(!space.visible([60.0, 3.0], [51.0, 5.0]));
        // The rectangle has no follower space.
        let plain = Map::from_config(&swarmcover::config::ScenarioConfig::default());
        assert!(FollowerSpace::of_map(&plain, 2.0, |_| false).is_none());
    }
}
