//! Zones and the map outline as linearised rows of every drone's QP (issue 9, item 2).
//!
//! For each edge of the free space's boundary within reach of the drone (the outline's edges,
//! and the edges of the zones that block at the drone's altitude: no-fly zones and buildings
//! not lower than it), the point q of the edge nearest to the measured s(0) gives the row
//! nᵀX(k) ≥ nᵀq + b with n = (s(0) − q)/‖·‖, b = R_safe for a zone and [`OUTLINE_EPS_M`] for
//! the outline (the drones fly up to the area's border, as on the plain rectangle). For a convex
//! zone the row through its nearest point is a supporting half-plane, so a plan that meets it
//! stays out of the buffered zone; on a non-convex one the rows of all near edges together keep
//! the drone out (each cuts off at most extra free space, never lets it in). Rows are static
//! (linear in X(k)), so k = 1…N_c and N_p suffice; each edge gets one hard slack (priced at
//! [`ZONE_SLACK_WEIGHT`] for a zone, [`HARD_SLACK_WEIGHT`] for the outline).
//!
//! A drone over a building lower than it keeps above the roof: the altitude floor of
//! [`altitude_floor_m`] raises the QP's z lower bound.

use swarmcover::map::ring::closest_on_segment;
use swarmcover::map::Map;

use crate::nmpc::HalfPlane;
use crate::separation::{RowContext, Rows, SlackKind, HARD_SLACK_WEIGHT};

/// Slack-penalty multiplier of a zone's rows, a tenth of [`HARD_SLACK_WEIGHT`] (the rows
/// against committed drones and the outline). A zone's row keeps R_safe of margin from the
/// zone, while crossing the outline or the distance 2·R_safe to another drone is the failure
/// itself; so a follower squeezed between a committed drone and a zone (two drones side by side
/// in a passage exactly 2·R_safe wide after buffering, or a follower pushed by the leader along
/// a zone's edge) gives way into the zone's margin, millimetres of its R_safe, instead of coming
/// under 2·R_safe of the drone (docs/decisions.md).
pub const ZONE_SLACK_WEIGHT: f64 = 10.0;

/// Margin kept from the map outline, metres (a hair inside, so that rounding does not make the
/// geofence stop a drone that flies along the border).
pub const OUTLINE_EPS_M: f64 = 1e-6;

/// High bit of the [`HalfPlane::source`] of a keep-out row (collision rows use drone index + 1).
pub const KEEP_OUT_SOURCE: u32 = 1 << 31;

/// Margin kept above a roof, metres.
pub const ROOF_EPS_M: f64 = 1e-6;

/// How far (beyond the buffer) an edge is looked at: the drone's reach over the horizon.
fn reach_m(ctx: &RowContext<'_>) -> f64 {
    ctx.dt * ctx.own_pred.len() as f64 * ctx.u_max[0].hypot(ctx.u_max[1])
}

/// Adds the keep-out rows of one drone at altitude `z_m` (module docs) to `out`.
pub fn keep_out_rows(ctx: &RowContext<'_>, map: &Map, z_m: f64, r_safe: f64, out: &mut Rows) {
    if map.plain {
        return;
    }
    let range = reach_m(ctx) + r_safe.max(OUTLINE_EPS_M);
    let p = [ctx.s0[0], ctx.s0[1]];
    // Row source: KEEP_OUT_SOURCE | ring (0 the outline, 1 + zone index) << 16 | edge.
    let ring_rows = |ring: &swarmcover::map::Ring, ring_ix: usize, buffer: f64, weight: f64, out: &mut Rows| {
        if ring.bbox_dist2(p[0], p[1]) > range * range {
            return;
        }
        for (e, (a, c)) in ring.edges().enumerate() {
            let q = closest_on_segment(p, a, c);
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            let d = dx.hypot(dy);
            if d > range || d < 1e-9 {
                continue;
            }
            let n = [dx / d, dy / d];
            let source = KEEP_OUT_SOURCE | ((ring_ix as u32) & 0x7fff) << 16 | (e as u32) & 0xffff;
            edge_rows(ctx, n, n[0] * q[0] + n[1] * q[1] + buffer, source, weight, out);
        }
    };
    ring_rows(&map.outline, 0, OUTLINE_EPS_M, HARD_SLACK_WEIGHT, out);
    for (iz, z) in map.zones.iter().enumerate().filter(|(_, z)| z.blocks_at(z_m)) {
        ring_rows(&z.ring, iz + 1, r_safe, ZONE_SLACK_WEIGHT, out);
    }
}

/// The static row nᵀX(k) ≥ c at k = 1…N_c and N_p (those within reach), one hard slack of
/// multiplier `weight`.
fn edge_rows(ctx: &RowContext<'_>, n: [f64; 2], c: f64, source: u32, weight: f64, out: &mut Rows) {
    let n_p = ctx.own_pred.len();
    let mut slack = None;
    for k in (1..=ctx.n_c.min(n_p)).chain(std::iter::once(n_p).filter(|&k| k > ctx.n_c)) {
        if ctx.out_of_reach(n, c, k) {
            continue;
        }
        let s = *slack.get_or_insert_with(|| out.new_slack(weight, SlackKind::Hard));
        out.rows.push(HalfPlane { k, slack: Some(s), n, c, source });
    }
}

/// The lowest altitude the drone may take over the horizon: above the roof of every building
/// lower than it whose buffered outline it may reach (it could not descend there without the
/// geofence lifting it), else `z_min_m`.
pub fn altitude_floor_m(ctx: &RowContext<'_>, map: &Map, z_m: f64, r_safe: f64, z_min_m: f64) -> f64 {
    let range = reach_m(ctx) + r_safe;
    let (x, y) = (ctx.s0[0], ctx.s0[1]);
    map.zones
        .iter()
        .filter(|z| !z.blocks_at(z_m) && z.height_m > z_min_m)
        .filter(|z| z.ring.bbox_dist2(x, y) <= range * range)
        .filter(|z| z.ring.contains(x, y) || z.ring.nearest_boundary(x, y).1 <= range * range)
        .map(|z| z.height_m + ROOF_EPS_M)
        .fold(z_min_m, f64::max)
        .min(z_m.max(z_min_m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmcover::map::{Ring, Zone};

    fn map_with(zone: Zone) -> Map {
        Map { outline: Ring::rect(0.0, 0.0, 100.0, 100.0), holes: vec![], zones: vec![zone], plain: false }
    }

    #[test]
    fn rows_keep_the_plan_out_of_the_buffered_zone() {
        // A no-fly square [50, 60]²; a drone 2.3 m left of it heading right at full speed.
        let map = map_with(Zone::new(Ring::rect(50.0, 50.0, 60.0, 60.0), f64::INFINITY, 15.0));
        let own = vec![[47.7, 55.0, 8.0]; 5];
        let ctx = RowContext { s0: own[0], own_pred: &own, dt: 0.1, u_max: [1.0, 1.0, 0.1], n_c: 2, id: 0 };
        let mut rows = Rows::default();
        keep_out_rows(&ctx, &map, 8.0, 2.0, &mut rows);
        assert!(!rows.rows.is_empty() && rows.kinds.iter().all(|&k| k == SlackKind::Hard));
        // Every row is x ≤ 48 (the left edge buffered by R_safe).
        for h in &rows.rows {
            assert!((h.n[0] + 1.0).abs() < 1e-12 && (h.c + 48.0).abs() < 1e-9, "{h:?}");
        }
        // A building lower than the drone does not block; its roof is a floor nearby.
        let low = map_with(Zone::new(Ring::rect(50.0, 50.0, 60.0, 60.0), 7.0, 15.0));
        let mut none = Rows::default();
        keep_out_rows(&ctx, &low, 8.0, 2.0, &mut none);
        assert!(none.rows.is_empty());
        assert!((altitude_floor_m(&ctx, &low, 8.0, 2.0, 6.0) - 7.0).abs() < 1e-5);
        assert_eq!(altitude_floor_m(&ctx, &map, 8.0, 2.0, 6.0), 6.0);
    }
}
