//! Scenario configuration: every number of the simulation and of the reference controller.
//!
//! Defaults are the paper's values (`shared/paper.txt` §IV, Table I) and the SPEC's decisions.
//! A config is parsed from TOML ([`ScenarioConfig::from_toml_str`]), JSON
//! ([`ScenarioConfig::from_json_str`]; Python dicts arrive as JSON) and validated once
//! ([`ScenarioConfig::validate`]). Unknown keys are errors, and every error names the dotted
//! field path, e.g. `drones.z_min_m`.
//!
//! ```
//! use swarmcover::config::ScenarioConfig;
//! let cfg = ScenarioConfig::from_toml_str("n_drones = 6\n[drones]\nz_max_m = 14.0").unwrap();
//! assert_eq!(cfg.n_drones, 6);
//! assert_eq!(cfg.drones.z_min_m, 6.0);
//! let err = ScenarioConfig::from_toml_str("[drones]\nz_min_m = 20.0").unwrap_err();
//! assert!(err.to_string().contains("drones.z_min_m"));
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The whole scenario: world, drones, bandwidth, quality, coverage raster, reward, observation
/// and the reference controller's parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// Number of drones N ≥ 1; drone 0 is the leader.
    pub n_drones: usize,
    /// Sampling time T_s of the dynamics (3), seconds. Paper: 0.1 s.
    pub dt_s: f64,
    /// Episode truncation after this many steps.
    pub max_cycles: u64,
    /// The episode terminates when the covered fraction reaches this value, in (0, 1].
    pub coverage_target: f64,
    pub area: AreaConfig,
    /// Keep-out zones (geofence): no-fly zones of all altitudes and buildings (see `map`).
    pub no_fly: Vec<NoFlyConfig>,
    /// Zones drawn anew at every reset from the episode seed (off while `count` = 0).
    pub no_fly_random: NoFlyRandomConfig,
    pub drones: DroneConfig,
    pub bandwidth: BandwidthConfig,
    pub quality: QualityConfig,
    pub coverage: CoverageConfig,
    pub reward: RewardConfig,
    pub observation: ObservationConfig,
    pub planner: PlannerConfig,
    pub nmpc: NmpcConfig,
    /// Mean wind, gusts and GPS noise (off by default; see `rules::wind`).
    pub wind: WindConfig,
    /// Drone failures: a schedule and/or a hazard rate (off by default; see `rules::failures`).
    pub failures: FailuresConfig,
    /// Batteries: capacity, the power model, the reserve and return home, spares (off while
    /// `capacity_wh` is 0; see `rules::battery`).
    pub battery: BatteryConfig,
    /// Communication range between drones, metres (unset: unlimited, the paper's). Neighbours
    /// beyond it are invisible in observations (zeros plus a mask) and the reference controller
    /// uses only drones within it (see `rules::comm_range`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub comm_range_m: Option<f64>,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig {
            n_drones: 3,
            dt_s: 0.1,
            max_cycles: 20_000,
            coverage_target: 0.99,
            area: AreaConfig::default(),
            no_fly: Vec::new(),
            no_fly_random: NoFlyRandomConfig::default(),
            drones: DroneConfig::default(),
            bandwidth: BandwidthConfig::default(),
            quality: QualityConfig::default(),
            coverage: CoverageConfig::default(),
            reward: RewardConfig::default(),
            observation: ObservationConfig::default(),
            planner: PlannerConfig::default(),
            nmpc: NmpcConfig::default(),
            wind: WindConfig::default(),
            failures: FailuresConfig::default(),
            battery: BatteryConfig::default(),
            comm_range_m: None,
        }
    }
}

/// Shape of the area to cover.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AreaKind {
    /// `[0, width_m] × [0, height_m]` (the paper's case).
    #[default]
    Rectangle,
    /// A simple polygon `outline` (metres, all coordinates ≥ 0) with optional `holes`.
    Polygon,
}

/// The area of interest, in metres; origin at the bottom-left corner, y up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AreaConfig {
    pub kind: AreaKind,
    /// Sides of the rectangle (`kind = "rectangle"`; ignored for polygons).
    pub width_m: f64,
    pub height_m: f64,
    /// Vertices of the outline (`kind = "polygon"`), either orientation, listed once.
    pub outline: Vec<[f64; 2]>,
    /// Ground inside the outline that need not be covered (flying allowed). A hole lying
    /// wholly inside another hole is an island: coverable again (even–odd rule).
    pub holes: Vec<Vec<[f64; 2]>>,
}

impl Default for AreaConfig {
    fn default() -> Self {
        AreaConfig { kind: AreaKind::Rectangle, width_m: 100.0, height_m: 100.0, outline: Vec::new(), holes: Vec::new() }
    }
}

/// One keep-out zone: a simple polygon over part of the area (parts past the outline do not
/// matter) and the height it reaches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoFlyConfig {
    pub polygon: Vec<[f64; 2]>,
    /// Metres above ground. `inf` (the default; the string "inf" in JSON) keeps drones out at
    /// every altitude and its ground is not coverable; a finite value is a building whose roof
    /// is coverable and which drones may overfly above this height.
    #[serde(default = "infinite", with = "height_serde")]
    pub height_m: f64,
}

fn infinite() -> f64 {
    f64::INFINITY
}

/// `height_m` as a number or `inf`; JSON has no infinity, so it travels as the string "inf".
mod height_serde {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if *v == f64::INFINITY { s.serialize_str("inf") } else { s.serialize_f64(*v) }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Height {
        Number(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Height::deserialize(d)? {
            Height::Number(v) => Ok(v),
            Height::Text(t) if t == "inf" || t == "+inf" || t == "infinity" => Ok(f64::INFINITY),
            Height::Text(t) => Err(serde::de::Error::custom(format!("expected a number or \"inf\", got {t:?}"))),
        }
    }
}

/// Shape of procedurally drawn zones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZoneShape {
    /// Axis-aligned boxes.
    #[default]
    Boxes,
    /// Random convex polygons (5–8 vertices on a perturbed ellipse).
    Convex,
}

/// Procedural keep-out zones, drawn at every `reset(seed)` from the episode seed. The layout
/// keeps the start free, the free space connected and every coverable cell reachable by a
/// footprint (see `map::procedural`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoFlyRandomConfig {
    /// Number of zones (0: off).
    pub count: usize,
    pub shape: ZoneShape,
    /// Range of a zone's side (boxes) or diameter (convex), metres.
    pub size_min_m: f64,
    pub size_max_m: f64,
    /// Share of zones that are buildings (finite height); the others are no-fly at all altitudes.
    pub building_fraction: f64,
    /// Range of building heights, metres.
    pub height_min_m: f64,
    pub height_max_m: f64,
    /// Free distance kept between zones, and between a zone and the start grid, metres.
    pub clearance_m: f64,
}

impl Default for NoFlyRandomConfig {
    fn default() -> Self {
        NoFlyRandomConfig {
            count: 0,
            shape: ZoneShape::Boxes,
            size_min_m: 8.0,
            size_max_m: 20.0,
            building_fraction: 0.5,
            height_min_m: 5.0,
            height_max_m: 20.0,
            clearance_m: 4.0,
        }
    }
}

/// Drone limits (4)–(6), camera and start formation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DroneConfig {
    /// Leader's |u_x|, |u_y| bound in (6), m/s. Paper: 0.7.
    pub leader_u_max_xy_mps: f64,
    /// Followers' |u_x|, |u_y| bound in (6), m/s. Paper: 1.0.
    pub follower_u_max_xy_mps: f64,
    /// Everyone's |u_z| bound in (6), m/s. Paper: 0.1.
    pub u_max_z_mps: f64,
    /// Altitude limits (4), metres. Paper: 6 and 15.
    pub z_min_m: f64,
    pub z_max_m: f64,
    /// Altitude at the start of an episode (the paper's drones start below their reference).
    pub z_start_m: f64,
    /// R_safe of (5): followers keep ‖X_i − X_j‖ ≥ 2·R_safe. Paper: 2 m.
    pub r_safe_m: f64,
    /// Camera aperture φ of L = 2·z·tan(φ/2), degrees. SPEC decision: 60°.
    pub fov_deg: f64,
    /// Spacing of the start grid (top-left corner of the area), metres.
    pub start_spacing_m: f64,
    /// Distance of the first drone from the top and left borders at the start, metres.
    pub start_margin_m: f64,
    /// Start of the leader `[x, y]`, metres; the start grid extends east and south of it.
    /// Unset: `start_margin_m` from the top-left corner of the area's bounding box.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_xy_m: Option<[f64; 2]>,
}

impl Default for DroneConfig {
    fn default() -> Self {
        DroneConfig {
            leader_u_max_xy_mps: 0.7,
            follower_u_max_xy_mps: 1.0,
            u_max_z_mps: 0.1,
            z_min_m: 6.0,
            z_max_m: 15.0,
            z_start_m: 6.0,
            r_safe_m: 2.0,
            fov_deg: 60.0,
            start_spacing_m: 5.0,
            start_margin_m: 4.0,
            start_xy_m: None,
        }
    }
}

/// Which spatial bandwidth field to draw at reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FieldKind {
    /// The paper's field (SPEC §1): i.i.d. U(b_min, b_max) on square cells of `cell_m`.
    #[default]
    UniformGrid,
    /// A spatially smooth Gaussian-correlated field (random Fourier features with correlation
    /// length `length_scale_m`), mapped to [b_min, b_max].
    Smooth,
    /// Distance-based cell towers: b = b_min + (b_max − b_min)·max_k exp(−d_k²/(2σ²)).
    Towers,
    /// A cellular uplink b(x, y, z): 3GPP path loss, LOS probability and shadowing to the best
    /// base station, truncated Shannon throughput (`bandwidth.cellular`, see `cellular.rs`).
    Cellular,
    /// A measured map: samples on a regular grid (`bandwidth.raster`, loaded from an `.npy` or
    /// CSV file by the Python package), nearest or bilinear between them.
    Raster,
}

/// The 3GPP deployment scenario of the `cellular` field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CellScenario {
    /// Urban macro (TR 38.901 UMa; TR 36.777 UMa-AV above 22.5 m).
    #[default]
    Uma,
    /// Urban micro, street canyon (TR 38.901 UMi; drones up to 22.5 m).
    Umi,
}

/// The `cellular` bandwidth field (`cellular.rs` has the formulas and their sources).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellularConfig {
    pub scenario: CellScenario,
    /// Base stations `[x, y, height]`, metres; empty: `n_base_stations` placed from the seed.
    pub base_stations: Vec<[f64; 3]>,
    /// Stations on a ring of `placement_radius_m` around the area's centre (random phase;
    /// 500 m: the area between UMa sites of TR 38.901's 500 m inter-site distance).
    pub n_base_stations: usize,
    pub placement_radius_m: f64,
    /// Height of the placed stations, metres (TR 38.901: 25 m UMa, 10 m UMi).
    pub bs_height_m: f64,
    /// Carrier frequency f_c, GHz.
    pub carrier_ghz: f64,
    /// Uplink bandwidth one drone is granted, MHz (2.5 MHz caps b at 5000 kbit/s).
    pub bandwidth_mhz: f64,
    /// Drone transmit power, dBm (23 dBm: a UE's maximum).
    pub tx_power_dbm: f64,
    /// Base-station receiver noise figure, dB.
    pub noise_figure_db: f64,
    /// Interference over thermal noise, dB (0: noise-limited; 10 dB: a loaded uplink).
    pub interference_margin_db: f64,
    /// Correlation distances of the shadowing and of the LOS state, metres.
    pub shadowing_corr_m: f64,
    pub los_corr_m: f64,
    /// Spacing of the grid the correlated fields are tabulated on, metres.
    pub grid_m: f64,
}

impl Default for CellularConfig {
    fn default() -> Self {
        CellularConfig {
            scenario: CellScenario::Uma,
            base_stations: Vec::new(),
            n_base_stations: 3,
            placement_radius_m: 500.0,
            bs_height_m: 25.0,
            carrier_ghz: 2.0,
            bandwidth_mhz: 2.5,
            tx_power_dbm: 23.0,
            noise_figure_db: 5.0,
            interference_margin_db: 10.0,
            shadowing_corr_m: 50.0,
            los_corr_m: 50.0,
            grid_m: 2.0,
        }
    }
}

/// Bandwidth field and the H mapping (17).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BandwidthConfig {
    pub field: FieldKind,
    /// b_min and b_max, kbit/s: the range of the field and the knee points of H (17).
    pub b_min_kbps: f64,
    pub b_max_kbps: f64,
    /// Cell side of the `uniform_grid` field, metres (SPEC: 10 m).
    pub cell_m: f64,
    /// Correlation length of the `smooth` field, metres.
    pub length_scale_m: f64,
    /// Number of towers of the `towers` field.
    pub n_towers: usize,
    /// σ of a tower's coverage, metres.
    pub tower_sigma_m: f64,
    /// The `cellular` field's base stations and radio.
    pub cellular: CellularConfig,
    /// The `raster` field's samples.
    pub raster: RasterConfig,
    /// A drift in time of whichever field is on (off while all zeros; see
    /// `bandwidth::TimeVarying`).
    pub time_varying: TimeVaryingConfig,
}

/// How the `raster` field is read between its samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// The nearest sample.
    #[default]
    Nearest,
    /// Bilinear between the four samples around the point.
    Bilinear,
}

/// A measured bandwidth map (`bandwidth.field = "raster"`): sample (i, j) is at
/// `origin_m + (i·cell_m, j·cell_m)` and `values_kbps[j·nx + i]` (row 0 south); outside the
/// samples the nearest edge holds. The Python package fills `nx`, `ny`, `values_kbps` (and,
/// for CSV, `cell_m` and `origin_m`) from `path`; a config carries its values, so it
/// round-trips through JSON, snapshots and the batch without the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RasterConfig {
    /// The `.npy` (2-D, row 0 south) or CSV (`x, y, kbps` rows on a full regular grid) file
    /// the values come from; relative paths are resolved against the TOML file's directory
    /// (scenario library and `config=` files) or the working directory (dicts, keywords).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// Spacing of the samples, metres.
    pub cell_m: f64,
    /// Position of sample (0, 0), metres.
    pub origin_m: [f64; 2],
    pub interpolation: Interpolation,
    /// Samples per row (x) and rows (y).
    pub nx: usize,
    pub ny: usize,
    /// The samples, kbit/s, row-major from the south.
    pub values_kbps: Vec<f64>,
}

impl Default for RasterConfig {
    fn default() -> Self {
        RasterConfig { path: None, cell_m: 10.0, origin_m: [0.0, 0.0], interpolation: Interpolation::Nearest, nx: 0, ny: 0, values_kbps: Vec::new() }
    }
}

/// A drift in time of the bandwidth field (`bandwidth::TimeVarying`): every `bandwidth.cell_m`
/// cell adds `amplitude_kbps`·g to the field, g a unit AR(1) updated every `period_s` with time
/// constant `tau_s`; and `n_spots` congestion spots cross the area at `spot_speed_mps`, taking
/// up to `spot_depth` of the bandwidth within about `spot_radius_m`. All zeros: constant in time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeVaryingConfig {
    /// Stationary standard deviation of each cell's drift, kbit/s (0: no drift).
    pub amplitude_kbps: f64,
    /// Time constant τ of the drift, seconds: g(m+1) = a·g(m) + √(1 − a²)·ξ, a = exp(−period/τ).
    pub tau_s: f64,
    /// The drift's update period, seconds (rounded to a whole number of steps, at least one).
    pub period_s: f64,
    /// Moving congestion spots (0: none).
    pub n_spots: usize,
    /// σ of a spot's Gaussian profile, metres.
    pub spot_radius_m: f64,
    /// Share of the bandwidth a spot takes at its centre, in [0, 1].
    pub spot_depth: f64,
    /// Speed of the spots (straight lines, reflected at the area's borders), m/s.
    pub spot_speed_mps: f64,
}

impl Default for TimeVaryingConfig {
    fn default() -> Self {
        TimeVaryingConfig { amplitude_kbps: 0.0, tau_s: 30.0, period_s: 1.0, n_spots: 0, spot_radius_m: 15.0, spot_depth: 0.7, spot_speed_mps: 1.0 }
    }
}

impl TimeVaryingConfig {
    /// Whether the field changes in time.
    pub fn is_on(&self) -> bool {
        self.amplitude_kbps != 0.0 || self.n_spots > 0
    }
}

impl Default for BandwidthConfig {
    fn default() -> Self {
        BandwidthConfig {
            field: FieldKind::UniformGrid,
            b_min_kbps: 500.0,
            b_max_kbps: 5000.0,
            cell_m: 10.0,
            length_scale_m: 20.0,
            n_towers: 4,
            tower_sigma_m: 30.0,
            cellular: CellularConfig::default(),
            raster: RasterConfig::default(),
            time_varying: TimeVaryingConfig::default(),
        }
    }
}

/// Video quality model (SPEC §1): a bounded, increasing function of the ground bit density
/// ρ = b / L(z)² (kbit/s per m²).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QualityKind {
    /// q = 1 − exp(−ρ/ρ₀) (SPEC default).
    #[default]
    Exponential,
    /// q = ρ / (ρ + ρ₀).
    Saturating,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QualityConfig {
    pub model: QualityKind,
    /// ρ₀, kbit/s per m² of ground. SPEC: 10.
    pub rho0_kbps_per_m2: f64,
}

impl Default for QualityConfig {
    fn default() -> Self {
        QualityConfig { model: QualityKind::Exponential, rho0_kbps_per_m2: 10.0 }
    }
}

/// Coverage raster (SPEC §1, "Coverage accounting").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoverageConfig {
    /// Raster cell side h, metres. SPEC: 0.1 m keeps the area error under 0.5 % for unions of
    /// five or more footprints.
    pub cell_m: f64,
    /// Side of the coarse coverage grid behind the observation patches and `state()`, metres.
    /// Must be a whole multiple of `cell_m`, at most
    /// [`MAP_K_MAX`](crate::coverage::MAP_K_MAX) = 255 times it (a map cell's count of covered
    /// cells is 16-bit).
    pub map_cell_m: f64,
}

impl Default for CoverageConfig {
    fn default() -> Self {
        CoverageConfig { cell_m: 0.1, map_cell_m: 1.0 }
    }
}

/// Shared team reward (see `reward.rs` for the formula).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Multiplies the coverage terms (which are fractions of the area).
    pub scale: f64,
    /// Weight of the newly covered area ΔA/A.
    pub w_area: f64,
    /// Weight of the quality gained ΔQ/A (area-weighted increase of the best quality per cell).
    pub w_quality: f64,
    /// Weight of the mean squared normalised altitude error ((z − H(b))/(z_max − z_min))².
    pub w_altitude: f64,
    /// Penalty per step in which the footprint overlap graph is not connected.
    pub w_stitch: f64,
    /// Penalty per pair closer than 2·R_safe.
    pub w_separation: f64,
    /// Penalty per drone stopped by the geofence in a step (border, zone or building). 0 by
    /// default so the paper scenario's reward is unchanged; the shipped maps set it.
    pub w_geofence: f64,
    /// Who gets which reward (credit assignment); the metrics and the score never depend on it.
    pub mode: RewardMode,
    /// Weight λ ∈ [0, 1] of the individual reward in `mode = "mixed"`:
    /// r_i = (1 − λ)·r_team + λ·r_i^own.
    pub mix: f64,
}

/// How the reward is assigned to the drones ([`crate::rules::paper`] has the terms).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// Every drone gets the team reward (the paper's, the default).
    #[default]
    Shared,
    /// Each drone gets its own terms: the area and quality it added, its altitude error, its
    /// separation from the leader's footprint component, its unsafe pairs and geofence stops.
    Individual,
    /// (1 − mix)·shared + mix·individual.
    Mixed,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            scale: 100.0,
            w_area: 1.0,
            w_quality: 1.0,
            w_altitude: 0.01,
            w_stitch: 0.01,
            w_separation: 0.1,
            w_geofence: 0.0,
            mode: RewardMode::Shared,
            mix: 0.5,
        }
    }
}

/// Observation layout parameters (see `observation.rs`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Number of nearest neighbours K in each observation (padded with zeros when N − 1 < K).
    pub n_neighbours: usize,
    /// Relative positions are divided by this range and clipped to [−1, 1], metres.
    pub neighbour_range_m: f64,
    /// The egocentric coverage patch has `patch_cells` × `patch_cells` cells (odd).
    pub patch_cells: usize,
    /// Side of one patch cell, metres.
    pub patch_cell_m: f64,
    /// `state()` carries a `state_map_cells` × `state_map_cells` coverage map of the area.
    pub state_map_cells: usize,
    /// Side of the blocks the frontier target is chosen among (see `frontier.rs`), metres; a
    /// whole multiple of `coverage.map_cell_m`.
    pub frontier_cell_m: f64,
    /// A block (and a map cell inside it) is open while its covered fraction is below this.
    pub frontier_open_below: f64,
    /// Keep-out blocks in the observation (direction and distance to the nearest keep-out
    /// boundary, a keep-out channel beside the patch). Unset: on exactly when the map has more
    /// than the plain rectangle (a polygon, holes or zones).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keep_out: Option<bool>,
    /// Keep-out distances are divided by this range and clipped to 1, metres.
    pub keep_out_range_m: f64,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        ObservationConfig {
            n_neighbours: 4,
            neighbour_range_m: 30.0,
            patch_cells: 11,
            patch_cell_m: 2.0,
            state_map_cells: 16,
            frontier_cell_m: 5.0,
            frontier_open_below: 0.95,
            keep_out: None,
            keep_out_range_m: 30.0,
        }
    }
}

/// The leader's path planner, Algorithm 1 (paper §III).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// L_p and H_p: the band of overlap percentage p that the planner keeps, percent.
    pub l_p_pct: f64,
    pub h_p_pct: f64,
    /// d_xmax and d_ymax, metres per step.
    pub dx_max_m: f64,
    pub dy_max_m: f64,
    /// γ: the turning phase lasts ⌊γ·V⌋ steps (V in metres).
    pub gamma: f64,
    /// Union shapes of the last `recent_steps` steps are candidates for the lateral-overlap
    /// discard of §III before they join the overall polygon.
    pub recent_steps: usize,
    /// When a turning phase ends, commit every shape recorded before it began (the pass just
    /// flown) to the overall polygon, so the next pass's p counts the pass above it from its
    /// first step. Off: those shapes wait until they no longer meet the current union shape,
    /// and the new pass starts with p ≈ 0 and climbs back towards the pass above
    /// (`docs/decisions.md`, "Scaling with N").
    pub commit_pass_after_turn: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            l_p_pct: 20.0,
            h_p_pct: 60.0,
            dx_max_m: 0.1,
            dy_max_m: 0.1,
            gamma: 15.0,
            recent_steps: 200,
            commit_pass_after_turn: false,
        }
    }
}

/// Weights of one NMPC cost (Table I). A weight the cost does not use is ignored; the default
/// is all zeros.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostWeights {
    pub w_l: f64,
    pub w_p: f64,
    pub w_f: f64,
    pub w_z: f64,
    pub w_u: f64,
    pub w_du: f64,
}

/// The per-drone NMPC (2)–(16) and the Tracking/Recovery machine (SPEC §2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcConfig {
    /// Prediction horizon N_p and control horizon N_c. Paper: 5 and 2.
    pub n_p: usize,
    pub n_c: usize,
    /// r of (13), (16): desired distance as a fraction of R_i + R_j. Paper: 0.4.
    pub r: f64,
    /// Detachment thresholds on ρ_ij = ‖X_i − X_j‖/(R_i + R_j): T→S above `rho_enter`,
    /// S→T below `rho_exit` (SPEC §2 decision).
    pub rho_enter: f64,
    pub rho_exit: f64,
    /// Table I rows.
    pub leader_tracking: CostWeights,
    pub follower_tracking: CostWeights,
    pub leader_recovery: CostWeights,
    pub follower_recovery: CostWeights,
    /// L1 penalty on the slack of the linearised collision rows (keeps the QP feasible).
    pub slack_penalty: f64,
    /// Gauss–Newton QPs per control step (1 = real-time iteration).
    pub qp_iterations: usize,
    /// Interior-point tolerance handed to Clarabel (gap and feasibility).
    pub solver_tol: f64,
    /// Clarabel iteration cap per QP.
    pub solver_max_iter: u32,
    /// Reference altitude of the bandwidth-blind variant, metres (`None`: z_max).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blind_altitude_m: Option<f64>,
    /// Time constant of the reference controller's wind observer, seconds (`None`: off, the
    /// paper's controller; see `swarmcover_control::wind`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wind_observer_tau_s: Option<f64>,
    /// Followers in Tracking fly a line abreast below the leader (across the pass, on the side
    /// still to cover) instead of the paper's ring of J_l round it: follower k (by y, highest
    /// first) tracks the leader's predicted positions offset by −Σ ρ·(R_i + R_j) in y over the
    /// line so far, with the weight of J_l (`None`: off, the paper's controller; a departure,
    /// see `swarmcover_control::swarm`). The value is the spacing ρ of neighbours in the line,
    /// in (0, `rho_enter`). On a map the line hangs in the cell being swept; in transit,
    /// clean-up and cells lower than the line the followers keep the ring.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_abreast_rho: Option<f64>,
    /// How much more than 2·R_safe a follower keeps from the drones solved before it at the
    /// next step, metres (not in the paper; 0: rows at exactly 2·R_safe, the controller before
    /// the buffer). A second row this far beyond the hard row (5) at k = 1, with a slack priced
    /// below a zone's margin: a follower pressed against the outline or a zone by a drone it
    /// cannot outrun (the leader ignores (5)) gives up the buffer first, and (5) itself holds.
    /// Buffer slack is counted as `buffer_used`, not as `slack_active`.
    pub separation_buffer_m: f64,
}

impl Default for NmpcConfig {
    fn default() -> Self {
        NmpcConfig {
            n_p: 5,
            n_c: 2,
            r: 0.4,
            rho_enter: 0.8,
            rho_exit: 0.6,
            leader_tracking: CostWeights { w_p: 15.0, w_z: 2.0, w_u: 0.001, w_du: 0.001, ..Default::default() },
            follower_tracking: CostWeights { w_l: 15.0, w_z: 3.0, w_u: 0.001, w_du: 0.001, ..Default::default() },
            leader_recovery: CostWeights { w_z: 2.0, w_u: 0.001, w_du: 0.001, ..Default::default() },
            follower_recovery: CostWeights { w_l: 3.0, w_f: 7.0, w_z: 3.0, ..Default::default() },
            slack_penalty: 1.0e4,
            qp_iterations: 1,
            solver_tol: 1.0e-7,
            solver_max_iter: 50,
            blind_altitude_m: None,
            wind_observer_tau_s: None,
            line_abreast_rho: None,
            separation_buffer_m: 0.1,
        }
    }
}

/// Wind and GPS noise (`rules::wind`): the air's velocity is added to every drone's commanded
/// velocity in (3), and observations and the reference controller see positions with GPS error.
/// All zeros (the default) is still air and exact positions: the paper's scenario.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Mean wind (east, north), m/s.
    pub mean_mps: [f64; 2],
    /// Stationary standard deviation of the horizontal gusts, per axis, m/s (0: no gusts).
    pub gust_sigma_mps: f64,
    /// Stationary standard deviation of the vertical gusts, m/s.
    pub gust_sigma_z_mps: f64,
    /// Correlation time τ of the gusts (Ornstein–Uhlenbeck), seconds.
    pub gust_tau_s: f64,
    /// Standard deviation of the horizontal GPS error, per axis, metres (0: exact positions).
    pub gps_sigma_m: f64,
    /// Standard deviation of the vertical position error, metres.
    pub gps_sigma_z_m: f64,
    /// Correlation time of the GPS error (first-order Gauss–Markov), seconds; 0 draws it afresh
    /// every step (white).
    pub gps_tau_s: f64,
}

impl WindConfig {
    /// Still air and exact positions.
    pub fn is_off(&self) -> bool {
        !self.moves_air() && !self.has_gps_error()
    }
    /// Whether the air moves the drones.
    pub fn moves_air(&self) -> bool {
        self.mean_mps != [0.0, 0.0] || self.gust_sigma_mps != 0.0 || self.gust_sigma_z_mps != 0.0
    }
    /// Whether measured positions differ from the true ones.
    pub fn has_gps_error(&self) -> bool {
        self.gps_sigma_m != 0.0 || self.gps_sigma_z_m != 0.0
    }
}

/// One scheduled failure: drone `agent` fails at `time_s`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureEvent {
    /// Index of the drone (0 is the first leader).
    pub agent: usize,
    /// Simulated time of the failure, seconds (the drone stops before the step that starts at
    /// or after it).
    pub time_s: f64,
}

/// Drone failures (`rules::failures`): a failed drone stops and leaves the mission.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FailuresConfig {
    /// Scheduled failures, at most one per drone.
    pub schedule: Vec<FailureEvent>,
    /// Failure rate per drone and flight hour λ (0: none): each drone fails after an
    /// exponential time of mean 1/λ drawn from the episode seed.
    pub hazard_per_hour: f64,
}

impl FailuresConfig {
    /// Whether the section asks for nothing (the rule is off).
    pub fn is_off(&self) -> bool {
        self.schedule.is_empty() && self.hazard_per_hour == 0.0
    }
}

/// Batteries (`rules::battery`): every drone draws the rotary-wing power of Zeng, Xu & Zhang
/// (IEEE TWC 18(4), 2019, eq. (12)) plus a climb term from its battery; a drone below the reserve
/// within `home_radius_m` of its launch point lands (a return), one run dry away from it is
/// lost. The power-model defaults are that paper's Table I (a 20 N rotary-wing drone).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryConfig {
    /// Usable energy per drone at launch, Wh (0: no batteries, the rule is off).
    pub capacity_wh: f64,
    /// Reserve as a fraction of `capacity_wh`: below it a drone within `home_radius_m` of its
    /// launch point lands (a return home). In [0, 0.9].
    pub reserve_fraction: f64,
    /// Horizontal distance from the launch point within which a drone counts as home, metres.
    pub home_radius_m: f64,
    /// Spare drones: the last `spares` of the `n_drones` slots wait on the ground at their
    /// launch points, and one launches (full charge) whenever a drone leaves the mission.
    pub spares: usize,
    /// Mass m of the climb term m·g·max(v_z, 0), kg (Zeng's W = 20 N).
    pub mass_kg: f64,
    /// Blade profile power in hover P0, W.
    pub p0_w: f64,
    /// Induced power in hover P_i, W.
    pub pi_w: f64,
    /// Rotor blade tip speed U_tip, m/s.
    pub u_tip_mps: f64,
    /// Mean rotor induced velocity in hover v0, m/s.
    pub v0_mps: f64,
    /// Fuselage drag ratio d0.
    pub d0: f64,
    /// Air density ρ, kg/m³.
    pub rho_kg_m3: f64,
    /// Rotor solidity s.
    pub solidity: f64,
    /// Rotor disc area A, m².
    pub disc_area_m2: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        BatteryConfig {
            capacity_wh: 0.0,
            reserve_fraction: 0.1,
            home_radius_m: 3.0,
            spares: 0,
            mass_kg: 20.0 / 9.81,
            p0_w: 79.8563,
            pi_w: 88.6279,
            u_tip_mps: 120.0,
            v0_mps: 4.03,
            d0: 0.6,
            rho_kg_m3: 1.225,
            solidity: 0.05,
            disc_area_m2: 0.503,
        }
    }
}

impl BatteryConfig {
    /// Whether drones carry batteries (the rule is on).
    pub fn is_on(&self) -> bool {
        self.capacity_wh > 0.0
    }
}

fn parse_error(path: &str, message: impl std::fmt::Display) -> Error {
    let field = if path.is_empty() || path == "." { "<root>".to_string() } else { path.to_string() };
    Error::config(field, message.to_string())
}

impl ScenarioConfig {
    /// Parses TOML and validates. Errors name the field.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let de = toml::Deserializer::parse(text).map_err(|e| parse_error("<root>", e.message()))?;
        let cfg: ScenarioConfig = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            parse_error(&path, e.into_inner().message())
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parses JSON and validates. Errors name the field.
    pub fn from_json_str(text: &str) -> Result<Self> {
        let mut de = serde_json::Deserializer::from_str(text);
        let cfg: ScenarioConfig = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            parse_error(&path, inner)
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads a `.toml` or `.json` file (by extension; anything else is tried as TOML).
    pub fn from_path(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::config("<file>", format!("cannot read {}: {e}", path.display())))?;
        match path.extension().and_then(|e| e.to_str()) {
            Some("json") => Self::from_json_str(&text),
            _ => Self::from_toml_str(&text),
        }
    }

    /// The config as JSON (all fields, defaults filled in).
    pub fn to_json_string(&self) -> String {
        serde_json::to_string(self).expect("config serialises")
    }

    /// The config as TOML (all fields, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }

    /// Checks every field's range and the relations between fields.
    pub fn validate(&self) -> Result<()> {
        self.check_bounds()?;
        let d = &self.drones;
        if self.n_drones < 1 {
            return Err(Error::config("n_drones", "must be at least 1"));
        }
        if self.n_drones > 256 {
            return Err(Error::config("n_drones", "must be at most 256"));
        }
        positive("dt_s", self.dt_s)?;
        if self.max_cycles < 1 {
            return Err(Error::config("max_cycles", "must be at least 1"));
        }
        if !(self.coverage_target > 0.0 && self.coverage_target <= 1.0) {
            return Err(Error::config("coverage_target", "must lie in (0, 1]"));
        }
        crate::map::validate::area(self)?;
        positive("drones.leader_u_max_xy_mps", d.leader_u_max_xy_mps)?;
        positive("drones.follower_u_max_xy_mps", d.follower_u_max_xy_mps)?;
        positive("drones.u_max_z_mps", d.u_max_z_mps)?;
        positive("drones.z_min_m", d.z_min_m)?;
        finite("drones.z_max_m", d.z_max_m)?;
        if d.z_min_m >= d.z_max_m {
            return Err(Error::config("drones.z_min_m", format!("must be below drones.z_max_m ({} >= {})", d.z_min_m, d.z_max_m)));
        }
        finite("drones.z_start_m", d.z_start_m)?;
        if d.z_start_m < d.z_min_m || d.z_start_m > d.z_max_m {
            return Err(Error::config("drones.z_start_m", "must lie within [z_min_m, z_max_m]"));
        }
        non_negative("drones.r_safe_m", d.r_safe_m)?;
        finite("drones.fov_deg", d.fov_deg)?;
        if !(d.fov_deg > 0.0 && d.fov_deg < 170.0) {
            return Err(Error::config("drones.fov_deg", "must lie in (0, 170) degrees"));
        }
        positive("drones.start_spacing_m", d.start_spacing_m)?;
        non_negative("drones.start_margin_m", d.start_margin_m)?;
        if let Some([x, y]) = d.start_xy_m {
            finite("drones.start_xy_m", x)?;
            finite("drones.start_xy_m", y)?;
        }
        crate::map::validate::start_grid(self)?;

        let b = &self.bandwidth;
        positive("bandwidth.b_min_kbps", b.b_min_kbps)?;
        finite("bandwidth.b_max_kbps", b.b_max_kbps)?;
        if b.b_min_kbps >= b.b_max_kbps {
            return Err(Error::config("bandwidth.b_min_kbps", format!("must be below bandwidth.b_max_kbps ({} >= {})", b.b_min_kbps, b.b_max_kbps)));
        }
        positive("bandwidth.cell_m", b.cell_m)?;
        positive("bandwidth.length_scale_m", b.length_scale_m)?;
        if b.n_towers < 1 || b.n_towers > 1024 {
            return Err(Error::config("bandwidth.n_towers", "must lie in [1, 1024]"));
        }
        positive("bandwidth.tower_sigma_m", b.tower_sigma_m)?;
        crate::cellular::validate(self)?;
        crate::bandwidth::validate_raster(self)?;
        crate::bandwidth::validate_time_varying(self)?;

        positive("quality.rho0_kbps_per_m2", self.quality.rho0_kbps_per_m2)?;

        let c = &self.coverage;
        positive("coverage.cell_m", c.cell_m)?;
        let bb = crate::map::validate::bounds(&self.area);
        let nx = (bb[0] / c.cell_m).round();
        let ny = (bb[1] / c.cell_m).round();
        if nx * ny > 64.0e6 {
            return Err(Error::config("coverage.cell_m", format!("raster of {nx}×{ny} cells is too large (max 64 million)")));
        }
        if nx < 1.0 || ny < 1.0 {
            return Err(Error::config("coverage.cell_m", "larger than the area"));
        }
        positive("coverage.map_cell_m", c.map_cell_m)?;
        let k = c.map_cell_m / c.cell_m;
        if (k - k.round()).abs() > 1e-6 || k.round() < 1.0 {
            return Err(Error::config("coverage.map_cell_m", "must be a whole multiple of coverage.cell_m"));
        }
        if k.round() > crate::coverage::MAP_K_MAX as f64 {
            return Err(Error::config("coverage.map_cell_m", format!("must be at most {} times coverage.cell_m", crate::coverage::MAP_K_MAX)));
        }

        let r = &self.reward;
        finite("reward.scale", r.scale)?;
        non_negative("reward.w_area", r.w_area)?;
        non_negative("reward.w_quality", r.w_quality)?;
        non_negative("reward.w_altitude", r.w_altitude)?;
        non_negative("reward.w_stitch", r.w_stitch)?;
        non_negative("reward.w_separation", r.w_separation)?;
        non_negative("reward.w_geofence", r.w_geofence)?;
        if !(r.mix.is_finite() && (0.0..=1.0).contains(&r.mix)) {
            return Err(Error::config("reward.mix", format!("must be in [0, 1], got {}", num(r.mix))));
        }

        let o = &self.observation;
        if o.n_neighbours > 64 {
            return Err(Error::config("observation.n_neighbours", "must be at most 64"));
        }
        positive("observation.neighbour_range_m", o.neighbour_range_m)?;
        if o.patch_cells % 2 == 0 || o.patch_cells > 63 {
            return Err(Error::config("observation.patch_cells", "must be odd and at most 63"));
        }
        positive("observation.patch_cell_m", o.patch_cell_m)?;
        if o.state_map_cells < 1 || o.state_map_cells > 256 {
            return Err(Error::config("observation.state_map_cells", "must lie in [1, 256]"));
        }
        positive("observation.frontier_cell_m", o.frontier_cell_m)?;
        let k = o.frontier_cell_m / self.coverage.map_cell_m;
        if (k - k.round()).abs() > 1e-6 || k.round() < 1.0 {
            return Err(Error::config("observation.frontier_cell_m", "must be a whole multiple of coverage.map_cell_m"));
        }
        finite("observation.frontier_open_below", o.frontier_open_below)?;
        if !(o.frontier_open_below > 0.0 && o.frontier_open_below <= 1.0) {
            return Err(Error::config("observation.frontier_open_below", "must lie in (0, 1]"));
        }
        positive("observation.keep_out_range_m", o.keep_out_range_m)?;

        let p = &self.planner;
        non_negative("planner.l_p_pct", p.l_p_pct)?;
        finite("planner.h_p_pct", p.h_p_pct)?;
        if p.l_p_pct >= p.h_p_pct || p.h_p_pct > 100.0 || p.l_p_pct <= 0.0 {
            return Err(Error::config("planner.l_p_pct", "need 0 < l_p_pct < h_p_pct <= 100"));
        }
        positive("planner.dx_max_m", p.dx_max_m)?;
        positive("planner.dy_max_m", p.dy_max_m)?;
        non_negative("planner.gamma", p.gamma)?;
        if p.recent_steps < 1 {
            return Err(Error::config("planner.recent_steps", "must be at least 1"));
        }

        let m = &self.nmpc;
        if m.n_p < 1 || m.n_p > 50 {
            return Err(Error::config("nmpc.n_p", "must lie in [1, 50]"));
        }
        if m.n_c < 1 || m.n_c > m.n_p {
            return Err(Error::config("nmpc.n_c", "must lie in [1, n_p]"));
        }
        finite("nmpc.r", m.r)?;
        if !(m.r > 0.0 && m.r < 1.0) {
            return Err(Error::config("nmpc.r", "must lie in (0, 1)"));
        }
        positive("nmpc.rho_exit", m.rho_exit)?;
        finite("nmpc.rho_enter", m.rho_enter)?;
        if m.rho_exit >= m.rho_enter {
            return Err(Error::config("nmpc.rho_exit", "must be below nmpc.rho_enter (hysteresis)"));
        }
        for (name, w) in [
            ("nmpc.leader_tracking", &m.leader_tracking),
            ("nmpc.follower_tracking", &m.follower_tracking),
            ("nmpc.leader_recovery", &m.leader_recovery),
            ("nmpc.follower_recovery", &m.follower_recovery),
        ] {
            for (f, v) in [("w_l", w.w_l), ("w_p", w.w_p), ("w_f", w.w_f), ("w_z", w.w_z), ("w_u", w.w_u), ("w_du", w.w_du)] {
                non_negative(&format!("{name}.{f}"), v)?;
            }
        }
        positive("nmpc.slack_penalty", m.slack_penalty)?;
        if m.qp_iterations < 1 || m.qp_iterations > 20 {
            return Err(Error::config("nmpc.qp_iterations", "must lie in [1, 20]"));
        }
        positive("nmpc.solver_tol", m.solver_tol)?;
        if m.solver_max_iter < 1 {
            return Err(Error::config("nmpc.solver_max_iter", "must be at least 1"));
        }
        if let Some(z) = m.blind_altitude_m {
            finite("nmpc.blind_altitude_m", z)?;
            if z < d.z_min_m || z > d.z_max_m {
                return Err(Error::config("nmpc.blind_altitude_m", "must lie within [z_min_m, z_max_m]"));
            }
        }
        if let Some(tau) = m.wind_observer_tau_s {
            within("nmpc.wind_observer_tau_s", tau, self.dt_s, crate::rules::wind::MAX_TAU_S)?;
        }
        if let Some(rho) = m.line_abreast_rho {
            finite("nmpc.line_abreast_rho", rho)?;
            // Spaced at ρ_enter or more, a line in Tracking is detached by definition.
            if rho <= 0.0 || rho >= m.rho_enter {
                return Err(Error::config("nmpc.line_abreast_rho", "must lie in (0, nmpc.rho_enter)"));
            }
        }
        within("nmpc.separation_buffer_m", m.separation_buffer_m, 0.0, MAX_SEPARATION_BUFFER_M)?;
        crate::map::validate::zones(self)?;
        crate::rules::wind::validate(&self.wind)?;
        crate::rules::failures::validate(self)?;
        crate::rules::battery::validate(self)?;
        crate::rules::comm_range::validate(self)?;
        self.check_memory()
    }

    /// The area's extent (width, height), metres: what every grid is sized from.
    fn extent_m(&self) -> (f64, f64) {
        let [w, h] = crate::map::validate::bounds(&self.area);
        (w, h)
    }

    /// Documented bounds (README "Reliability") that keep every reward and observation finite:
    /// with them |reward| ≤ |scale|·(w_area + w_quality) + w_altitude + w_stitch +
    /// w_separation·N(N−1)/2 < 1e17 and no division meets a zero or an overflow (footprint side
    /// ≥ 2·0.1 m·tan(0.5°), bandwidth ≤ 1e9 kbit/s, σ and length scales ≥ 1 cm, area ≤ 1e10 m²).
    fn check_bounds(&self) -> Result<()> {
        let (d, b, r, o) = (&self.drones, &self.bandwidth, &self.reward, &self.observation);
        within("dt_s", self.dt_s, 1e-4, 60.0)?;
        if self.area.kind == AreaKind::Rectangle {
            within("area.width_m", self.area.width_m, 1.0, MAX_AREA_SIDE_M)?;
            within("area.height_m", self.area.height_m, 1.0, MAX_AREA_SIDE_M)?;
        }
        within("drones.leader_u_max_xy_mps", d.leader_u_max_xy_mps, 1e-6, 100.0)?;
        within("drones.follower_u_max_xy_mps", d.follower_u_max_xy_mps, 1e-6, 100.0)?;
        within("drones.u_max_z_mps", d.u_max_z_mps, 1e-6, 100.0)?;
        within("drones.z_min_m", d.z_min_m, 0.1, 1e4)?;
        within("drones.z_max_m", d.z_max_m, 0.1, 1e4)?;
        within("drones.fov_deg", d.fov_deg, 1.0, 170.0)?;
        within("drones.r_safe_m", d.r_safe_m, 0.0, 1e4)?;
        within("drones.start_spacing_m", d.start_spacing_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("drones.start_margin_m", d.start_margin_m, 0.0, MAX_AREA_SIDE_M)?;
        within("bandwidth.b_min_kbps", b.b_min_kbps, 1e-3, 1e9)?;
        within("bandwidth.b_max_kbps", b.b_max_kbps, 1e-3, 1e9)?;
        within("bandwidth.cell_m", b.cell_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("bandwidth.length_scale_m", b.length_scale_m, 0.01, 1e7)?;
        within("bandwidth.tower_sigma_m", b.tower_sigma_m, 0.01, 1e7)?;
        within("quality.rho0_kbps_per_m2", self.quality.rho0_kbps_per_m2, 1e-6, 1e9)?;
        within("coverage.cell_m", self.coverage.cell_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("coverage.map_cell_m", self.coverage.map_cell_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("reward.scale", r.scale, -MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT)?;
        for (f, v) in [("w_area", r.w_area), ("w_quality", r.w_quality), ("w_altitude", r.w_altitude), ("w_stitch", r.w_stitch), ("w_separation", r.w_separation), ("w_geofence", r.w_geofence)] {
            within(&format!("reward.{f}"), v, 0.0, MAX_REWARD_WEIGHT)?;
        }
        within("observation.neighbour_range_m", o.neighbour_range_m, 1e-3, 1e6)?;
        within("observation.patch_cell_m", o.patch_cell_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("observation.frontier_cell_m", o.frontier_cell_m, 1e-3, MAX_AREA_SIDE_M)?;
        within("observation.keep_out_range_m", o.keep_out_range_m, 1e-3, 1e6)
    }

    /// Estimated peak bytes one `World` of this config allocates, all sized from the config: the
    /// raster (three bits per cell, four bytes per quality cell), the coarse map (u32 counts and
    /// first steps per map cell),
    /// two block grids (≤ 24 B per map cell each: one is replaced while the other exists) and
    /// the `uniform_grid` bandwidth values twice (8 B per cell: a reset draws the new field
    /// before the old one is dropped), plus 1 MiB for everything per drone.
    pub fn estimated_world_bytes(&self) -> f64 {
        let (raster, map, band) = self.grid_cells();
        crate::coverage::estimated_raster_bytes(raster, self.coverage.cell_m) + 52.0 * map + 16.0 * band + f64::from(1u32 << 20)
    }

    /// Cells of the raster, of the coarse map and of the bandwidth grid (0 unless
    /// `uniform_grid`), as floats (they may be astronomically large before validation).
    fn grid_cells(&self) -> (f64, f64, f64) {
        let ((w, h), c) = (self.extent_m(), &self.coverage);
        let (nx, ny) = ((w / c.cell_m).round().max(1.0), (h / c.cell_m).round().max(1.0));
        let k = (c.map_cell_m / c.cell_m).round().max(1.0);
        let band = match self.bandwidth.field {
            FieldKind::UniformGrid => {
                let (bx, by) = crate::bandwidth::uniform_grid_dims(w, h, self.bandwidth.cell_m);
                bx * by
            }
            // Two f32 fields per station (half a uniform_grid cell each).
            FieldKind::Cellular => {
                let c = &self.bandwidth.cellular;
                let (gx, gy) = crate::cellular::grid_dims(w, h, c.grid_m);
                let n = if c.base_stations.is_empty() { c.n_base_stations } else { c.base_stations.len() };
                gx * gy * n as f64
            }
            // The samples live in the config (8 B each, once per world).
            FieldKind::Raster => 0.5 * self.bandwidth.raster.values_kbps.len() as f64,
            _ => 0.0,
        };
        (nx * ny, (nx / k).ceil() * (ny / k).ceil(), band + self.drift_cells())
    }

    /// Cells of the time-varying drift (16 B each: its period index and value), 0 when off.
    fn drift_cells(&self) -> f64 {
        if self.bandwidth.time_varying.amplitude_kbps == 0.0 {
            return 0.0;
        }
        let (w, h) = self.extent_m();
        let (bx, by) = crate::bandwidth::uniform_grid_dims(w, h, self.bandwidth.cell_m);
        bx * by
    }

    /// Every allocation sized from the config is bounded here, before any of it happens.
    fn check_memory(&self) -> Result<()> {
        let (_, map, band) = self.grid_cells();
        let drift = self.drift_cells();
        if drift > MAX_BANDWIDTH_CELLS {
            return Err(Error::config(
                "bandwidth.cell_m",
                format!("the time-varying drift would have {} cells, above the limit of {} (16 million); raise bandwidth.cell_m", num(drift.round()), num(MAX_BANDWIDTH_CELLS)),
            ));
        }
        if band > MAX_BANDWIDTH_CELLS && self.bandwidth.field == FieldKind::Cellular {
            return Err(Error::config(
                "bandwidth.cellular.grid_m",
                format!("the cellular field's tables would have {} points, above the limit of {} (16 million); raise bandwidth.cellular.grid_m", num(band.round()), num(MAX_BANDWIDTH_CELLS)),
            ));
        }
        if band > MAX_BANDWIDTH_CELLS {
            return Err(Error::config(
                "bandwidth.cell_m",
                format!("the uniform_grid field would have {} cells, above the limit of {} (16 million); raise bandwidth.cell_m", num(band.round()), num(MAX_BANDWIDTH_CELLS)),
            ));
        }
        let bytes = self.estimated_world_bytes();
        if bytes > MAX_WORLD_BYTES {
            let field = if 52.0 * map > 0.5 * bytes { "coverage.map_cell_m" } else { "coverage.cell_m" };
            let mib = |v: f64| v / f64::from(1u32 << 20);
            return Err(Error::config(
                field,
                format!("one environment would need about {:.0} MiB, above the limit of {:.0} MiB; raise coverage.cell_m or coverage.map_cell_m", mib(bytes), mib(MAX_WORLD_BYTES)),
            ));
        }
        Ok(())
    }
}

/// Largest area side, metres (100 km): keeps areas and cell areas far from overflow.
pub const MAX_AREA_SIDE_M: f64 = 1.0e5;
/// Largest |reward.scale| and reward weight: keeps the reward finite (see `check_bounds`).
pub const MAX_REWARD_WEIGHT: f64 = 1.0e6;
/// Largest `uniform_grid` bandwidth field, cells (128 MB of values).
pub const MAX_BANDWIDTH_CELLS: f64 = 16.0e6;
/// Largest `nmpc.separation_buffer_m`, metres: five times the paper's R_safe, far above any
/// useful buffer.
pub const MAX_SEPARATION_BUFFER_M: f64 = 10.0;
/// Largest estimated memory of one environment, bytes (1 GiB; the default scenario needs about 8 MB).
pub const MAX_WORLD_BYTES: f64 = (1u64 << 30) as f64;

/// `v` finite and within [lo, hi], else an error naming the field and the bounds.
pub(crate) fn within(field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(Error::config(field, format!("must lie in [{}, {}], got {}", num(lo), num(hi), num(v))))
    }
}

/// A number for messages: plain when moderate, scientific when tiny or huge (1e-3, 1e308).
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

pub(crate) fn finite(field: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::config(field, format!("must be finite, got {v}")))
    }
}

pub(crate) fn positive(field: &str, v: f64) -> Result<()> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(Error::config(field, format!("must be > 0, got {v}")))
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<()> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(field, format!("must be >= 0, got {v}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_papers() {
        let c = ScenarioConfig::default();
        c.validate().unwrap();
        assert_eq!(c.drones.leader_u_max_xy_mps, 0.7);
        assert_eq!(c.nmpc.follower_recovery.w_f, 7.0);
        assert_eq!(c.planner.gamma, 15.0);
    }

    #[test]
    fn unknown_key_names_the_field() {
        let e = ScenarioConfig::from_toml_str("[drones]\nz_mni_m = 3.0").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("drones") && s.contains("z_mni_m"), "{s}");
        let e = ScenarioConfig::from_json_str(r#"{"nmpc": {"n_p": "five"}}"#).unwrap_err();
        assert!(e.to_string().contains("nmpc.n_p"), "{e}");
    }

    #[test]
    fn relations_are_checked() {
        let e = ScenarioConfig::from_json_str(r#"{"bandwidth": {"b_min_kbps": 6000}}"#).unwrap_err();
        assert!(matches!(e, Error::Config { ref field, .. } if field == "bandwidth.b_min_kbps"));
        let e = ScenarioConfig::from_json_str(r#"{"n_drones": 0}"#).unwrap_err();
        assert!(matches!(e, Error::Config { ref field, .. } if field == "n_drones"));
        let e = ScenarioConfig::from_json_str(r#"{"coverage": {"cell_m": -1}}"#).unwrap_err();
        assert!(matches!(e, Error::Config { ref field, .. } if field == "coverage.cell_m"));
    }

    fn config_err(json: &str) -> String {
        match ScenarioConfig::from_json_str(json) {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{json}: {other:?}"),
        }
    }

    /// Issue 13: sizes that used to abort, panic or silently degrade name their field.
    #[test]
    fn oversized_grids_are_refused_before_allocating() {
        for cell in ["1e-3", "1e-9", "1e-20"] {
            assert_eq!(config_err(&format!(r#"{{"bandwidth": {{"cell_m": {cell}}}}}"#)), "bandwidth.cell_m");
        }
        let big = r#"{"area": {"width_m": 1e6, "height_m": 1e6}, "coverage": {"cell_m": 100, "map_cell_m": 100}}"#;
        assert_eq!(config_err(big), "area.width_m");
        let band = r#"{"area": {"width_m": 1e5, "height_m": 1e5}, "coverage": {"cell_m": 20, "map_cell_m": 100}, "observation": {"frontier_cell_m": 100}}"#;
        assert_eq!(config_err(band), "bandwidth.cell_m");
        let map = r#"{"area": {"width_m": 800, "height_m": 800}, "coverage": {"cell_m": 0.1, "map_cell_m": 0.1}, "observation": {"frontier_cell_m": 0.1}}"#;
        assert_eq!(config_err(map), "coverage.map_cell_m");
        assert!(ScenarioConfig::default().estimated_world_bytes() < 8.0e6);
    }

    /// Issue 13: values that validated but made every reward NaN or infinite.
    #[test]
    fn bounds_keep_the_reward_finite() {
        assert_eq!(config_err(r#"{"area": {"width_m": 1e200, "height_m": 1e200}}"#), "area.width_m");
        assert_eq!(config_err(r#"{"area": {"width_m": 1e-200}}"#), "area.width_m");
        assert_eq!(config_err(r#"{"reward": {"scale": 1e308}}"#), "reward.scale");
        assert_eq!(config_err(r#"{"reward": {"w_area": 1e308}}"#), "reward.w_area");
        assert_eq!(config_err(r#"{"bandwidth": {"tower_sigma_m": 1e-200}}"#), "bandwidth.tower_sigma_m");
        let mut c = ScenarioConfig::default();
        c.reward.scale = -MAX_REWARD_WEIGHT;
        c.validate().unwrap();
    }

    #[test]
    fn round_trips_through_toml_and_json() {
        let mut c = ScenarioConfig::default();
        c.n_drones = 7;
        c.bandwidth.field = FieldKind::Smooth;
        assert_eq!(ScenarioConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
        assert_eq!(ScenarioConfig::from_json_str(&c.to_json_string()).unwrap(), c);
    }
}
