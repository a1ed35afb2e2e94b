//! Drone dynamics: the single integrator (1), (3) with the altitude limits (4) and the per-role
//! input bounds (6).

use crate::config::DroneConfig;
use crate::geometry::Area;
use crate::map::Map;

/// A drone's role: drone 0 is the leader (it runs the planner and, in the paper, moves slower).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Leader,
    Follower,
}

impl Role {
    pub fn of(index: usize) -> Role {
        if index == 0 { Role::Leader } else { Role::Follower }
    }
}

/// Per-axis input bound u_max of (6) for a role, m/s: `[u_x, u_y, u_z]`.
pub fn input_bounds(cfg: &DroneConfig, role: Role) -> [f64; 3] {
    let xy = match role {
        Role::Leader => cfg.leader_u_max_xy_mps,
        Role::Follower => cfg.follower_u_max_xy_mps,
    };
    [xy, xy, cfg.u_max_z_mps]
}

/// Maps a normalised action a ∈ [−1, 1]³ to a velocity u = clip(a, −1, 1) ⊙ u_max (6).
/// Finite out-of-range values are clipped; non-finite values are rejected earlier.
#[inline]
pub fn scale_action(a: &[f64; 3], u_max: &[f64; 3]) -> [f64; 3] {
    [a[0].clamp(-1.0, 1.0) * u_max[0], a[1].clamp(-1.0, 1.0) * u_max[1], a[2].clamp(-1.0, 1.0) * u_max[2]]
}

/// One step of (3): s(k+1) = s(k) + T_s·u(k), then the altitude limits (4) and the border rule
/// ([`Area::clamp`]). Returns the velocity actually applied (after both clamps) and whether the
/// border stopped the drone (a geofence hit).
pub fn integrate(s: &mut [f64; 3], u: &[f64; 3], dt_s: f64, cfg: &DroneConfig, area: &Area) -> ([f64; 3], bool) {
    let old = *s;
    s[0] += dt_s * u[0];
    s[1] += dt_s * u[1];
    s[2] = (s[2] + dt_s * u[2]).clamp(cfg.z_min_m, cfg.z_max_m);
    let (mut x, mut y) = (s[0], s[1]);
    let (hx, hy) = area.clamp(&mut x, &mut y);
    s[0] = x;
    s[1] = y;
    ([(s[0] - old[0]) / dt_s, (s[1] - old[1]) / dt_s, (s[2] - old[2]) / dt_s], hx || hy)
}

/// (3) with the altitude limits (4) on a map with zones: the geofence ([`crate::geofence`])
/// keeps the drone in the free space. Returns the applied velocity and whether it was stopped.
pub fn integrate_on_map(s: &mut [f64; 3], u: &[f64; 3], dt_s: f64, cfg: &DroneConfig, map: &Map) -> ([f64; 3], bool) {
    let old = *s;
    let z = (s[2] + dt_s * u[2]).clamp(cfg.z_min_m, cfg.z_max_m);
    let hit = crate::geofence::step(map, s, [dt_s * u[0], dt_s * u[1]], z);
    ([(s[0] - old[0]) / dt_s, (s[1] - old[1]) / dt_s, (s[2] - old[2]) / dt_s], hit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScenarioConfig;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn velocity_and_altitude_stay_in_bounds(a in prop::array::uniform3(-5.0f64..5.0),
                                                 s0 in prop::array::uniform3(0.0f64..100.0),
                                                 leader in any::<bool>()) {
            let cfg = ScenarioConfig::default();
            let area = Area::from_config(&cfg.area);
            let role = if leader { Role::Leader } else { Role::Follower };
            let umax = input_bounds(&cfg.drones, role);
            let u = scale_action(&a, &umax);
            for k in 0..3 { prop_assert!(u[k].abs() <= umax[k] + 1e-12); }
            let mut s = [s0[0], s0[1], s0[2].clamp(6.0, 15.0)];
            let (applied, _) = integrate(&mut s, &u, cfg.dt_s, &cfg.drones, &area);
            prop_assert!(s[2] >= 6.0 && s[2] <= 15.0);
            prop_assert!(area.contains(s[0], s[1]));
            for k in 0..3 { prop_assert!(applied[k].abs() <= umax[k] + 1e-9); }
        }
    }

    #[test]
    fn per_role_bounds_are_the_papers() {
        let cfg = DroneConfig::default();
        assert_eq!(input_bounds(&cfg, Role::Leader), [0.7, 0.7, 0.1]);
        assert_eq!(input_bounds(&cfg, Role::Follower), [1.0, 1.0, 0.1]);
    }
}
