//! The SPEC §4 benchmark metrics, accumulated step by step. One definition, used by the
//! environment's `metrics()`, the `swarmcover bench` command and the leaderboard.

use serde::{Deserialize, Serialize};

/// Running sums behind [`MetricsReport`].
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    pub(crate) coverage_curve: Vec<f32>,
    pub(crate) t_90_s: Option<f64>,
    pub(crate) t_95_s: Option<f64>,
    pub(crate) t_99_s: Option<f64>,
    pub(crate) t_target_s: Option<f64>,
    pub(crate) alt_sq_sum: f64,
    pub(crate) alt_count: u64,
    pub(crate) stitch_steps: u64,
    pub(crate) overlap_sum: f64,
    pub(crate) min_distance_m: f64,
    pub(crate) unsafe_steps: u64,
    pub(crate) path_length_m: f64,
}

/// The SPEC §4 metrics of an episode so far.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsReport {
    /// Steps taken and simulated time, seconds.
    pub steps: u64,
    pub sim_time_s: f64,
    /// Covered fraction of the area now.
    pub coverage: f64,
    /// Area under the coverage curve over the horizon max_cycles·T_s, normalised to [0, 1]
    /// (coverage is held at its final value after an early end).
    pub coverage_auc: f64,
    /// Times to 90 / 95 / 99 % coverage and to the configured target, seconds (`None`: not yet).
    pub time_to_90_s: Option<f64>,
    pub time_to_95_s: Option<f64>,
    pub time_to_99_s: Option<f64>,
    pub time_to_target_s: Option<f64>,
    /// Mean best quality over the covered area.
    pub mean_quality: f64,
    /// RMSE of z − H(b) over all drones after the first `altitude_rmse_after_s` seconds, metres.
    pub altitude_rmse_m: Option<f64>,
    pub altitude_rmse_after_s: f64,
    /// Fraction of steps whose footprint overlap graph was connected.
    pub stitchable_fraction: f64,
    /// Mean over steps and drones of the largest overlap fraction with another drone.
    pub mean_neighbour_overlap: f64,
    /// Smallest planar distance between any two drones over the episode, metres.
    pub min_distance_m: Option<f64>,
    /// Steps in which some pair was closer than 2·R_safe.
    pub unsafe_steps: u64,
    /// Summed 3-D path length of all drones, metres, and its mean per drone.
    pub path_length_m: f64,
    pub path_length_per_drone_m: f64,
    /// Lower bound T_LB = A / (N · L(z_max) · v_max) on the mission time, seconds, with v_max the
    /// leader's speed bound (the swarm moves with its leader).
    pub t_lower_bound_s: f64,
    /// T_LB / T with T the time to the coverage target (`None` until it is reached).
    pub efficiency: Option<f64>,
    /// Coverage after every step (index k: after step k + 1).
    pub coverage_curve: Vec<f32>,
}

/// Time after which altitude errors count toward the RMSE (SPEC §4: the first 20 s are the climb).
pub const ALTITUDE_RMSE_AFTER_S: f64 = 20.0;

impl Metrics {
    pub(crate) fn new() -> Self {
        Metrics { min_distance_m: f64::INFINITY, ..Default::default() }
    }
}
