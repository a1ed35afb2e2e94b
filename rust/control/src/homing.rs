//! Flying home under `[battery]`: a drone below the reserve ([`World::returning`]) leaves the
//! formation (the NMPC swarm is the other drones) and flies straight to its launch point at its
//! horizontal bound, holding its altitude (climbing costs energy, descending recovers none). It
//! keeps clear of every other drone in the mission by a repulsion inside 2·d_safe (d_safe =
//! 2·R_safe) that also fades its pull home. Its action is decided before the formation's NMPC,
//! which sees the resulting straight-line plan as a committed obstacle ([`HomingPlan`]): the
//! next position is exact (the engine integrates (3)), so the formation keeps (5) against it
//! with hard rows, as against any drone solved earlier.

use swarmcover::World;

/// Repulsion range, in units of d_safe = 2·R_safe.
const AVOID_RANGE: f64 = 2.0;
/// Weight of the repulsion against the unit pull home at the edge of d_safe.
const AVOID_GAIN: f64 = 3.0;

/// One returning drone's step: its normalised action and the plan it implies.
#[derive(Clone, Debug, PartialEq)]
pub struct HomingPlan {
    /// World index of the drone.
    pub drone: usize,
    /// Normalised action (u/u_max).
    pub action: [f64; 3],
    /// Measured position now.
    pub pos: [f64; 3],
    /// X(k), k = 1…n_p, holding the action's velocity (exact at k = 1).
    pub traj: Vec<[f64; 3]>,
}

/// The plan of every returning drone (none without `[battery]`), `n_p` steps long.
pub fn plans(world: &World, n_p: usize) -> Vec<HomingPlan> {
    let Some(homes) = world.launch_points() else { return vec![] };
    let (act, ret) = (world.active(), world.returning());
    let p = world.measured_states();
    let cfg = world.config();
    let d_safe = 2.0 * cfg.drones.r_safe_m;
    (0..world.n_drones())
        .filter(|&k| act[k] && ret[k])
        .map(|k| {
            let u = world.u_max()[k];
            let action = action_home(p, act, k, homes[k], [u[0], u[1]], cfg.dt_s, d_safe);
            let v = [action[0] * u[0], action[1] * u[1], action[2] * u[2]];
            let traj = (1..=n_p)
                .map(|s| {
                    let t = s as f64 * cfg.dt_s;
                    [p[k][0] + t * v[0], p[k][1] + t * v[1], p[k][2] + t * v[2]]
                })
                .collect();
            HomingPlan { drone: k, action, pos: p[k], traj }
        })
        .collect()
}

/// Once the formation has chosen its step (`actions`, world-indexed, normalised): each returning
/// drone, in index order, keeps its planned action unless its next position would come within
/// d_safe of another active drone's next position (the formation's from `actions`, a returning
/// drone's from its final or planned action); then the action nearest to the planned one that
/// keeps every such pair at d_safe replaces it (tangent half-planes, which imply the circles, so
/// the pair is safe exactly; the formation's own step is never changed). A formation drone
/// caught between the leader, which ignores (5), and a homing drone it cannot out-run is kept
/// safe this way. Returns how many plans changed; a plan no action can make safe is kept.
pub fn yield_to_next_positions(plans: &mut [HomingPlan], actions: &[[f64; 3]], world: &World) -> u64 {
    let (act, p, u_max) = (world.active(), world.measured_states(), world.u_max());
    let cfg = world.config();
    let (dt, d_safe) = (cfg.dt_s, 2.0 * cfg.drones.r_safe_m);
    let next = |k: usize, a: [f64; 3]| [p[k][0] + dt * a[0] * u_max[k][0], p[k][1] + dt * a[1] * u_max[k][1]];
    let mut x1: Vec<[f64; 2]> = (0..p.len()).map(|k| next(k, actions[k])).collect();
    for h in plans.iter() {
        x1[h.drone] = next(h.drone, h.action);
    }
    let mut changed = 0;
    for h in plans.iter_mut() {
        let k = h.drone;
        let (u, reach) = (u_max[k], dt * u_max[k][0].hypot(u_max[k][1]));
        // Rows a·w ≥ b on the normalised horizontal action w, one per drone it could reach.
        let rows: Vec<([f64; 2], f64)> = (0..p.len())
            .filter(|&j| j != k && act[j])
            .filter_map(|j| {
                let c = [p[k][0] - x1[j][0], p[k][1] - x1[j][1]];
                let dist = c[0].hypot(c[1]);
                (dist < d_safe + reach && dist > 1e-9).then(|| {
                    let n = [c[0] / dist, c[1] / dist];
                    ([dt * u[0] * n[0], dt * u[1] * n[1]], d_safe - dist)
                })
            })
            .collect();
        let w0 = [h.action[0], h.action[1]];
        let unsafe_now = rows.iter().any(|(a, b)| a[0] * w0[0] + a[1] * w0[1] < *b);
        if !unsafe_now {
            continue;
        }
        let Some(w) = nearest_feasible(w0, &rows) else { continue };
        h.action = [w[0], w[1], h.action[2]];
        let v = [w[0] * u[0], w[1] * u[1], h.action[2] * u_max[k][2]];
        for (s, x) in h.traj.iter_mut().enumerate() {
            let t = (s + 1) as f64 * dt;
            *x = [h.pos[0] + t * v[0], h.pos[1] + t * v[1], h.pos[2] + t * v[2]];
        }
        x1[k] = next(k, h.action);
        changed += 1;
    }
    changed
}

/// The point of {w : a·w ≥ b for every row, |w_x|, |w_y| ≤ 1} nearest to `w0`, or `None` when
/// the set is empty. In two dimensions the nearest point is `w0` itself, its projection on one
/// row's line, or the meeting point of two rows' lines: every candidate is tried.
fn nearest_feasible(w0: [f64; 2], rows: &[([f64; 2], f64)]) -> Option<[f64; 2]> {
    let mut all = rows.to_vec();
    all.extend([([1.0, 0.0], -1.0), ([-1.0, 0.0], -1.0), ([0.0, 1.0], -1.0), ([0.0, -1.0], -1.0)]);
    let feasible = |w: [f64; 2]| all.iter().all(|(a, b)| a[0] * w[0] + a[1] * w[1] >= b - 1e-12);
    let mut cands = vec![w0];
    for (i, (a, b)) in all.iter().enumerate() {
        let aa = a[0] * a[0] + a[1] * a[1];
        if aa > 0.0 {
            let t = (b - (a[0] * w0[0] + a[1] * w0[1])) / aa;
            cands.push([w0[0] + t * a[0], w0[1] + t * a[1]]);
        }
        for (c, e) in &all[i + 1..] {
            let det = a[0] * c[1] - a[1] * c[0];
            if det.abs() > 1e-15 {
                cands.push([(b * c[1] - a[1] * e) / det, (a[0] * e - b * c[0]) / det]);
            }
        }
    }
    let d2 = |w: &[f64; 2]| (w[0] - w0[0]).powi(2) + (w[1] - w0[1]).powi(2);
    cands.into_iter().filter(|w| feasible(*w)).min_by(|x, y| d2(x).total_cmp(&d2(y)))
}

/// Writes the action of each plan into `out` (the other drones' actions unchanged).
pub fn add_actions(plans: &[HomingPlan], out: &mut [[f64; 3]]) {
    for h in plans {
        out[h.drone] = h.action;
    }
}

/// Drone `k`'s action: the pull to `home` (slowing to land on it within a step), faded out as
/// another active drone comes within the repulsion range, plus the repulsion from each of them
/// (0 at the range's edge, `AVOID_GAIN` at d_safe); clipped to the unit disc.
fn action_home(p: &[[f64; 3]], act: &[bool], k: usize, home: [f64; 2], u_max: [f64; 2], dt_s: f64, d_safe: f64) -> [f64; 3] {
    let (dx, dy) = (home[0] - p[k][0], home[1] - p[k][1]);
    let dist = dx.hypot(dy);
    let mut pull = [0.0, 0.0];
    if dist > 1e-9 {
        let speed = (dist / (u_max[0].max(u_max[1]) * dt_s)).min(1.0);
        pull = [speed * dx / dist, speed * dy / dist];
    }
    let range = AVOID_RANGE * d_safe;
    let (mut rep, mut near) = ([0.0, 0.0], 0.0f64);
    for j in (0..p.len()).filter(|&j| j != k && act[j]) {
        let (ex, ey) = (p[k][0] - p[j][0], p[k][1] - p[j][1]);
        let d = ex.hypot(ey);
        if d < range && d > 1e-9 {
            let c = ((range - d) / (range - d_safe).max(1e-9)).min(1.0);
            near = near.max(c);
            rep[0] += AVOID_GAIN * c * ex / d;
            rep[1] += AVOID_GAIN * c * ey / d;
        }
    }
    let mut v = [pull[0] * (1.0 - near) + rep[0], pull[1] * (1.0 - near) + rep[1]];
    // Never close in on a drone already within the inner band (d_safe + one step at the bound,
    // twice): the approach component toward each is removed (two passes of projections).
    let band = d_safe + 2.0 * u_max[0].max(u_max[1]) * dt_s;
    for _ in 0..2 {
        for j in (0..p.len()).filter(|&j| j != k && act[j]) {
            let (ex, ey) = (p[k][0] - p[j][0], p[k][1] - p[j][1]);
            let d = ex.hypot(ey);
            if d < band && d > 1e-9 {
                let radial = (v[0] * ex + v[1] * ey) / d;
                if radial < 0.0 {
                    v = [v[0] - radial * ex / d, v[1] - radial * ey / d];
                }
            }
        }
    }
    let n = v[0].hypot(v[1]);
    if n > 1.0 {
        v = [v[0] / n, v[1] / n];
    }
    [v[0], v[1], 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flies_home_and_gives_way() {
        let p = [[10.0, 0.0, 8.0], [50.0, 50.0, 8.0]];
        let a = action_home(&p, &[true, true], 0, [0.0, 0.0], [1.0, 1.0], 0.1, 4.0);
        assert_eq!(a, [-1.0, 0.0, 0.0]);
        // Close to home it slows so as to stop on it.
        let near = [[0.05, 0.0, 8.0], [50.0, 50.0, 8.0]];
        let a = action_home(&near, &[true, true], 0, [0.0, 0.0], [1.0, 1.0], 0.1, 4.0);
        assert!((a[0] + 0.5).abs() < 1e-12 && a[1] == 0.0);
        // A drone 5 m ahead on the way home pushes it back and aside.
        let blocked = [[10.0, 0.0, 8.0], [5.0, 0.5, 8.0]];
        let a = action_home(&blocked, &[true, true], 0, [0.0, 0.0], [1.0, 1.0], 0.1, 4.0);
        assert!(a[0] > 0.0 && a[1] < 0.0, "{a:?}");
        // Between two drones at d_safe it closes in on neither.
        let squeezed = [[10.0, 0.0, 8.0], [10.0, 4.0, 8.0], [14.0, 0.0, 8.0]];
        let a = action_home(&squeezed, &[true, true, true], 0, [20.0, 20.0], [1.0, 1.0], 0.1, 4.0);
        assert!(a[0] <= 1e-12 && a[1] <= 1e-12, "{a:?}");
        // An inactive drone is no obstacle.
        let a = action_home(&blocked, &[true, false], 0, [0.0, 0.0], [1.0, 1.0], 0.1, 4.0);
        assert_eq!(a, [-1.0, 0.0, 0.0]);
    }

    #[test]
    fn nearest_feasible_is_the_projection_on_the_box_and_rows() {
        // Unconstrained: the point itself; outside the box: clipped.
        assert_eq!(nearest_feasible([0.3, -0.2], &[]), Some([0.3, -0.2]));
        assert_eq!(nearest_feasible([2.0, 0.5], &[]), Some([1.0, 0.5]));
        // One row w_x ≥ 0.5: projected on its line.
        assert_eq!(nearest_feasible([0.0, 0.4], &[([1.0, 0.0], 0.5)]), Some([0.5, 0.4]));
        // Two rows meeting at a corner: w_x + w_y ≥ 1 and w_x − w_y ≥ 0.6 from the origin.
        let w = nearest_feasible([0.0, 0.0], &[([1.0, 1.0], 1.0), ([1.0, -1.0], 0.6)]).unwrap();
        assert!((w[0] - 0.8).abs() < 1e-12 && (w[1] - 0.2).abs() < 1e-12, "{w:?}");
        // No point of the box meets w_x ≥ 2.
        assert_eq!(nearest_feasible([0.0, 0.0], &[([1.0, 0.0], 2.0)]), None);
    }
}
