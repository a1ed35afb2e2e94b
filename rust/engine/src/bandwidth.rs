//! Bandwidth fields b(x, y, z, t) in kbit/s and the bandwidth-to-altitude mapping H (17).
//!
//! Every field implements [`BandwidthField`]; the time argument is there for time-varying
//! fields (the paper's field is constant in time and altitude).

use std::sync::Mutex;

use crate::config::{within, BandwidthConfig, DroneConfig, FieldKind, Interpolation, ScenarioConfig};
use crate::error::{Error, Result};
use crate::geometry::Area;
use crate::rng::SimRng;

/// A spatial (and possibly time-varying) available-bandwidth field.
pub trait BandwidthField: Send + Sync + std::fmt::Debug {
    /// Available bandwidth at `(x_m, y_m)` and altitude `z_m` at time `t_s`, kbit/s.
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, z_m: f64, t_s: f64) -> f64;
    /// [`BandwidthField::bandwidth_kbps`] at each of `states` (x, y, z, metres) into `out`, in
    /// order, the same values; a field may evaluate the positions together (the cellular field
    /// interleaves them).
    fn bandwidth_many_kbps(&self, states: &[[f64; 3]], t_s: f64, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(states) {
            *o = self.bandwidth_kbps(s[0], s[1], s[2], t_s);
        }
    }
    /// A short name for reports.
    fn name(&self) -> &'static str;
    /// Asks the cache for what [`BandwidthField::bandwidth_kbps`] at `(x_m, y_m)` will read
    /// (the batch calls it for the next env); changes nothing. Does nothing by default.
    fn prefetch(&self, _x_m: f64, _y_m: f64) {}
}

/// The paper's field (SPEC §1): i.i.d. U(b_min, b_max) on square cells, piecewise constant.
#[derive(Clone, Debug)]
pub struct UniformGridField {
    cell_m: f64,
    nx: usize,
    ny: usize,
    values_kbps: Vec<f64>,
}

/// Cells per axis of the `uniform_grid` field over a `width_m` × `height_m` extent (at least
/// one each), as floats so `ScenarioConfig::validate` can bound them before any allocation.
pub fn uniform_grid_dims(width_m: f64, height_m: f64, cell_m: f64) -> (f64, f64) {
    ((width_m / cell_m).ceil().max(1.0), (height_m / cell_m).ceil().max(1.0))
}

impl UniformGridField {
    /// Draws the field; its size was bounded by `ScenarioConfig::validate`
    /// (`MAX_BANDWIDTH_CELLS`).
    pub fn new(cfg: &BandwidthConfig, area: &Area, rng: &mut SimRng) -> Self {
        let b = area.bounds();
        let (fx, fy) = uniform_grid_dims(b.width(), b.height(), cfg.cell_m);
        let (nx, ny) = (fx as usize, fy as usize);
        let values_kbps = (0..nx * ny).map(|_| rng.uniform_in(cfg.b_min_kbps, cfg.b_max_kbps)).collect();
        UniformGridField { cell_m: cfg.cell_m, nx, ny, values_kbps }
    }

    /// Index of the cell holding `(x_m, y_m)` (points off the grid take the nearest edge cell).
    #[inline]
    fn cell_index(&self, x_m: f64, y_m: f64) -> usize {
        let i = ((x_m / self.cell_m).floor().max(0.0) as usize).min(self.nx - 1);
        let j = ((y_m / self.cell_m).floor().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }
}

impl BandwidthField for UniformGridField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, _z_m: f64, _t_s: f64) -> f64 {
        self.values_kbps[self.cell_index(x_m, y_m)]
    }
    fn name(&self) -> &'static str {
        "uniform_grid"
    }
    fn prefetch(&self, x_m: f64, y_m: f64) {
        crate::prefetch::at(&self.values_kbps[self.cell_index(x_m, y_m)]);
    }
}

/// A smooth Gaussian-correlated field: a sum of `K` random Fourier features of a squared
/// exponential kernel with length scale ℓ, g(x) = √(2/K)·Σ cos(ω_k·x + β_k), ω_k ~ N(0, I/ℓ²),
/// which is approximately a unit Gaussian process; it is mapped to [b_min, b_max] by
/// b = b_min + (b_max − b_min)·Φ(g) with the normal CDF Φ, so the marginal is close to uniform
/// like the paper's field but neighbouring points are correlated.
#[derive(Clone, Debug)]
pub struct SmoothField {
    omegas: Vec<[f64; 2]>,
    phases: Vec<f64>,
    b_min: f64,
    b_max: f64,
}

/// Number of random features of [`SmoothField`].
pub const SMOOTH_FEATURES: usize = 64;

impl SmoothField {
    pub fn new(cfg: &BandwidthConfig, rng: &mut SimRng) -> Self {
        let mut omegas = Vec::with_capacity(SMOOTH_FEATURES);
        let mut phases = Vec::with_capacity(SMOOTH_FEATURES);
        for _ in 0..SMOOTH_FEATURES {
            omegas.push([rng.normal() / cfg.length_scale_m, rng.normal() / cfg.length_scale_m]);
            phases.push(rng.uniform_in(0.0, std::f64::consts::TAU));
        }
        SmoothField { omegas, phases, b_min: cfg.b_min_kbps, b_max: cfg.b_max_kbps }
    }
}

/// Normal CDF Φ via the Abramowitz–Stegun 7.1.26 erf approximation (|error| < 1.5e-7).
pub(crate) fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.3275911 * z);
    let poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

impl BandwidthField for SmoothField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, _z_m: f64, _t_s: f64) -> f64 {
        let mut g = 0.0;
        for (w, p) in self.omegas.iter().zip(&self.phases) {
            g += (w[0] * x_m + w[1] * y_m + p).cos();
        }
        g *= (2.0 / SMOOTH_FEATURES as f64).sqrt();
        self.b_min + (self.b_max - self.b_min) * normal_cdf(g)
    }
    fn name(&self) -> &'static str {
        "smooth"
    }
}

/// Distance-based towers at uniform random positions in the area:
/// b = b_min + (b_max − b_min)·max_k exp(−d_k²/(2σ²)).
#[derive(Clone, Debug)]
pub struct TowersField {
    towers: Vec<[f64; 2]>,
    inv_two_sigma2: f64,
    b_min: f64,
    b_max: f64,
}

impl TowersField {
    pub fn new(cfg: &BandwidthConfig, area: &Area, rng: &mut SimRng) -> Self {
        let b = area.bounds();
        let towers = (0..cfg.n_towers).map(|_| [rng.uniform_in(b.x0, b.x1), rng.uniform_in(b.y0, b.y1)]).collect();
        TowersField {
            towers,
            inv_two_sigma2: 1.0 / (2.0 * cfg.tower_sigma_m * cfg.tower_sigma_m),
            b_min: cfg.b_min_kbps,
            b_max: cfg.b_max_kbps,
        }
    }
}

impl BandwidthField for TowersField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, _z_m: f64, _t_s: f64) -> f64 {
        let d2 = self.towers.iter().map(|t| (t[0] - x_m).powi(2) + (t[1] - y_m).powi(2)).fold(f64::INFINITY, f64::min);
        self.b_min + (self.b_max - self.b_min) * (-d2 * self.inv_two_sigma2).exp()
    }
    fn name(&self) -> &'static str {
        "towers"
    }
}

/// Draws the configured field from the environment's RNG (constant in time).
pub fn make_field(cfg: &BandwidthConfig, area: &Area, rng: &mut SimRng) -> Box<dyn BandwidthField> {
    match cfg.field {
        FieldKind::UniformGrid => Box::new(UniformGridField::new(cfg, area, rng)),
        FieldKind::Smooth => Box::new(SmoothField::new(cfg, rng)),
        FieldKind::Towers => Box::new(TowersField::new(cfg, area, rng)),
        FieldKind::Cellular => Box::new(crate::cellular::CellularField::new(cfg, area, rng)),
        FieldKind::Raster => Box::new(RasterField::new(&cfg.raster)),
    }
}

/// The episode's field: [`make_field`], wrapped in [`TimeVarying`] when
/// `bandwidth.time_varying` is on (which then draws its key after the field's draws, so a
/// config without it draws exactly the paper's numbers).
pub fn make_episode_field(cfg: &ScenarioConfig, area: &Area, rng: &mut SimRng) -> Box<dyn BandwidthField> {
    let base = make_field(&cfg.bandwidth, area, rng);
    if cfg.bandwidth.time_varying.is_on() {
        Box::new(TimeVarying::new(base, cfg, area, rng))
    } else {
        base
    }
}

/// Largest `raster` map, samples (32 MB of values; the Python loader checks a file's shape
/// against it before reading the values).
pub const MAX_RASTER_CELLS: usize = 4_000_000;
/// Largest number of congestion spots.
pub const MAX_SPOTS: usize = 256;
/// Largest time constant and update period of the drift, seconds (one day).
pub const MAX_DRIFT_TAU_S: f64 = 86_400.0;

/// Checks `bandwidth.raster` (always; its samples only when the field is `raster`).
pub fn validate_raster(cfg: &ScenarioConfig) -> Result<()> {
    let r = &cfg.bandwidth.raster;
    within("bandwidth.raster.cell_m", r.cell_m, 1e-3, crate::config::MAX_AREA_SIDE_M)?;
    let side = crate::config::MAX_AREA_SIDE_M;
    within("bandwidth.raster.origin_m[0]", r.origin_m[0], -side, side)?;
    within("bandwidth.raster.origin_m[1]", r.origin_m[1], -side, side)?;
    let cells = r.nx.checked_mul(r.ny).filter(|&c| c <= MAX_RASTER_CELLS);
    let Some(cells) = cells else {
        return Err(Error::config("bandwidth.raster.nx", format!("nx·ny must be at most {MAX_RASTER_CELLS} samples, got {} × {}", r.nx, r.ny)));
    };
    if r.values_kbps.len() != cells {
        return Err(Error::config("bandwidth.raster.values_kbps", format!("has {} values, expected nx·ny = {} × {} = {cells}", r.values_kbps.len(), r.nx, r.ny)));
    }
    if let Some(i) = r.values_kbps.iter().position(|v| !(v.is_finite() && (0.0..=1e9).contains(v))) {
        return Err(Error::config(format!("bandwidth.raster.values_kbps[{i}]"), format!("must be finite and in [0, 1e9] kbit/s, got {}", r.values_kbps[i])));
    }
    if cfg.bandwidth.field == FieldKind::Raster && cells == 0 {
        let hint = match &r.path {
            Some(p) => format!("no samples were loaded from {p:?} (the Python package loads bandwidth.raster.path; the engine reads no files)"),
            None => "is empty: set bandwidth.raster.path (an .npy or CSV file) or nx, ny and values_kbps".to_string(),
        };
        return Err(Error::config("bandwidth.raster.values_kbps", hint));
    }
    Ok(())
}

/// Checks `bandwidth.time_varying`; errors name the field.
pub fn validate_time_varying(cfg: &ScenarioConfig) -> Result<()> {
    let t = &cfg.bandwidth.time_varying;
    within("bandwidth.time_varying.amplitude_kbps", t.amplitude_kbps, 0.0, 1e9)?;
    within("bandwidth.time_varying.tau_s", t.tau_s, 0.0, MAX_DRIFT_TAU_S)?;
    // At least one step while the feature is on; when it is off the default (1 s) must not
    // reject a config with a longer step T_s.
    let on = t.amplitude_kbps > 0.0 || t.n_spots > 0;
    within("bandwidth.time_varying.period_s", t.period_s, if on { cfg.dt_s } else { f64::MIN_POSITIVE }, MAX_DRIFT_TAU_S)?;
    if t.amplitude_kbps > 0.0 && t.tau_s <= 0.0 {
        return Err(Error::config("bandwidth.time_varying.tau_s", "must be > 0 when the drift is on (amplitude_kbps > 0)"));
    }
    if t.n_spots > MAX_SPOTS {
        return Err(Error::config("bandwidth.time_varying.n_spots", format!("must be at most {MAX_SPOTS}, got {}", t.n_spots)));
    }
    within("bandwidth.time_varying.spot_radius_m", t.spot_radius_m, 0.01, crate::config::MAX_AREA_SIDE_M)?;
    within("bandwidth.time_varying.spot_depth", t.spot_depth, 0.0, 1.0)?;
    within("bandwidth.time_varying.spot_speed_mps", t.spot_speed_mps, 0.0, 1e3)
}

/// A measured map (`bandwidth.field = "raster"`): samples on a regular grid, read nearest or
/// bilinear, the nearest edge outside.
#[derive(Clone, Debug)]
pub struct RasterField {
    origin: [f64; 2],
    inv_cell: f64,
    nx: usize,
    ny: usize,
    bilinear: bool,
    values_kbps: Vec<f64>,
}

impl RasterField {
    pub fn new(r: &crate::config::RasterConfig) -> RasterField {
        RasterField { origin: r.origin_m, inv_cell: 1.0 / r.cell_m, nx: r.nx, ny: r.ny, bilinear: r.interpolation == Interpolation::Bilinear, values_kbps: r.values_kbps.clone() }
    }

    fn at(&self, i: usize, j: usize) -> f64 {
        self.values_kbps[j * self.nx + i]
    }
}

impl BandwidthField for RasterField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, _z_m: f64, _t_s: f64) -> f64 {
        let fx = ((x_m - self.origin[0]) * self.inv_cell).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((y_m - self.origin[1]) * self.inv_cell).clamp(0.0, (self.ny - 1) as f64);
        if !self.bilinear {
            return self.at(fx.round() as usize, fy.round() as usize);
        }
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        (self.at(i, j) * (1.0 - tx) + self.at(i1, j) * tx) * (1.0 - ty) + (self.at(i, j1) * (1.0 - tx) + self.at(i1, j1) * tx) * ty
    }
    fn name(&self) -> &'static str {
        "raster"
    }
}

/// A field that changes in time (`bandwidth.time_varying`), over any base field b₀:
///
/// b(x, y, z, t) = max(0, b₀(x, y, z) + A·g_c(m)) · Π_s (1 − D·exp(−‖(x, y) − p_s(t)‖²/(2σ_s²)))
///
/// with c the `bandwidth.cell_m` cell of (x, y), m = ⌊k/P⌋ the drift period of step k (P steps
/// of `period_s`), g_c a unit AR(1): g_c(0) ~ N(0, 1), g_c(m+1) = a·g_c(m) + √(1 − a²)·ξ_c(m+1),
/// a = exp(−P·T_s/τ) (the exact sampling of an Ornstein–Uhlenbeck process of time constant τ),
/// and the spots p_s(t) moving on straight lines from random starts in random directions at
/// `spot_speed_mps`, reflected at the area's bounding box.
///
/// **Cost and determinism.** ξ_c(m) is the m-th normal of ChaCha8 stream c of a key drawn at
/// reset, read at a fixed word position, so g_c(m) is a pure function of the seed, the cell and
/// m, whichever cells were read when. Cells are advanced lazily, only when read (a cache holds
/// each cell's last period and value), so a step costs a few normals per drone at most and
/// nothing for the cells nobody flies over; a snapshot needs no state (the cache refills).
/// The period and the spots' centres are worked out once per distinct query time, and the
/// streams of recently advanced cells are kept positioned after their last normal, so the
/// next period's normal comes from the generator's buffer instead of a new ChaCha block.
#[derive(Debug)]
pub struct TimeVarying {
    base: Box<dyn BandwidthField>,
    amplitude_kbps: f64,
    a: f64,
    c: f64,
    dt_s: f64,
    period_steps: u64,
    cell_m: f64,
    nx: usize,
    ny: usize,
    key: [u8; 32],
    /// What the queries learn and reuse (behind a lock: queries take `&self`).
    state: Mutex<DriftState>,
    /// Per spot: start (x, y) and velocity (m/s).
    spots: Vec<([f64; 2], [f64; 2])>,
    spot_depth: f64,
    inv_two_sigma2: f64,
    bounds: crate::geometry::Rect,
}

/// Words of the ChaCha8 stream one [`SimRng::normal`] reads (two u64).
const WORDS_PER_NORMAL: u128 = 4;

/// Slots of [`DriftState::streams`] (direct-mapped by cell index).
const STREAM_SLOTS: usize = 16;

/// The caches of a [`TimeVarying`] field. Every entry is a function of the seed and of what it
/// is keyed by, so the values never depend on which queries came before.
#[derive(Debug)]
struct DriftState {
    /// The bits of the last query's time (a NaN's before the first), its drift period and the
    /// spots' centres then.
    t_bits: u64,
    period: u64,
    centres: Vec<[f64; 2]>,
    /// Per drift cell: (period, g) of the last read, or (u64::MAX, _) before the first.
    cells: Vec<(u64, f64)>,
    /// A recently advanced cell and its stream, positioned just after the normal of the
    /// cell's cached period.
    streams: Vec<Option<(usize, SimRng)>>,
}

impl TimeVarying {
    pub fn new(base: Box<dyn BandwidthField>, cfg: &ScenarioConfig, area: &Area, rng: &mut SimRng) -> TimeVarying {
        let t = &cfg.bandwidth.time_varying;
        let mut key = [0u8; 32];
        for chunk in key.chunks_mut(8) {
            chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
        }
        let b = area.bounds();
        let spots = (0..t.n_spots)
            .map(|_| {
                let p = [rng.uniform_in(b.x0, b.x1), rng.uniform_in(b.y0, b.y1)];
                let (s, c) = rng.uniform_in(0.0, std::f64::consts::TAU).sin_cos();
                (p, [t.spot_speed_mps * c, t.spot_speed_mps * s])
            })
            .collect();
        let period_steps = ((t.period_s / cfg.dt_s).round() as u64).max(1);
        let a = if t.tau_s > 0.0 { (-(period_steps as f64) * cfg.dt_s / t.tau_s).exp() } else { 0.0 };
        let (fx, fy) = if t.amplitude_kbps > 0.0 { uniform_grid_dims(b.width(), b.height(), cfg.bandwidth.cell_m) } else { (0.0, 0.0) };
        let (nx, ny) = (fx as usize, fy as usize);
        let state = DriftState {
            t_bits: f64::NAN.to_bits(),
            period: 0,
            centres: vec![[0.0; 2]; t.n_spots],
            cells: vec![(u64::MAX, 0.0); nx * ny],
            streams: vec![None; if nx * ny > 0 { STREAM_SLOTS } else { 0 }],
        };
        TimeVarying {
            base,
            amplitude_kbps: t.amplitude_kbps,
            a,
            c: (1.0 - a * a).sqrt(),
            dt_s: cfg.dt_s,
            period_steps,
            cell_m: cfg.bandwidth.cell_m,
            nx,
            ny,
            key,
            state: Mutex::new(state),
            spots,
            spot_depth: t.spot_depth,
            inv_two_sigma2: 1.0 / (2.0 * t.spot_radius_m * t.spot_radius_m),
            bounds: b,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, DriftState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The drift period of time `t_s`.
    fn period(&self, t_s: f64) -> u64 {
        ((t_s / self.dt_s).round().max(0.0) as u64) / self.period_steps
    }

    /// g_c(m) of drift cell `cell`, advancing the cache from its last read (or from g_c(0)).
    pub fn drift(&self, cell: usize, m: u64) -> f64 {
        self.drift_in(&mut self.lock(), cell, m)
    }

    fn drift_in(&self, st: &mut DriftState, cell: usize, m: u64) -> f64 {
        let (mut k, mut g) = st.cells[cell];
        if k == u64::MAX || k > m {
            g = SimRng::from_parts(self.key, cell as u64, 0).normal();
            k = 0;
        }
        if k < m {
            let at = WORDS_PER_NORMAL * u128::from(k + 1);
            let slot = &mut st.streams[cell % STREAM_SLOTS];
            if !matches!(slot, Some((c, r)) if *c == cell && r.word_pos() == at) {
                *slot = Some((cell, SimRng::from_parts(self.key, cell as u64, at)));
            }
            let (_, r) = slot.as_mut().expect("the slot was just filled");
            for _ in k..m {
                g = self.a * g + self.c * r.normal();
            }
        }
        st.cells[cell] = (m, g);
        g
    }

    /// Spot `s`'s centre at time `t_s`: the straight line folded into the bounding box.
    pub fn spot_centre(&self, s: usize, t_s: f64) -> [f64; 2] {
        let (p, v) = self.spots[s];
        let b = self.bounds;
        [fold(p[0] + v[0] * t_s, b.x0, b.x1), fold(p[1] + v[1] * t_s, b.y0, b.y1)]
    }

    /// Brings the per-time entries of `st` to time `t_s`.
    fn set_time(&self, st: &mut DriftState, t_s: f64) {
        if st.t_bits == t_s.to_bits() {
            return;
        }
        st.t_bits = t_s.to_bits();
        st.period = self.period(t_s);
        for s in 0..self.spots.len() {
            st.centres[s] = self.spot_centre(s, t_s);
        }
    }
}

/// `x` reflected into [lo, hi] (a triangle wave of period 2·(hi − lo)).
fn fold(x: f64, lo: f64, hi: f64) -> f64 {
    let l = hi - lo;
    let u = (x - lo).rem_euclid(2.0 * l);
    lo + if u > l { 2.0 * l - u } else { u }
}

impl BandwidthField for TimeVarying {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, z_m: f64, t_s: f64) -> f64 {
        let mut out = [0.0];
        self.bandwidth_many_kbps(&[[x_m, y_m, z_m]], t_s, &mut out);
        out[0]
    }
    fn bandwidth_many_kbps(&self, states: &[[f64; 3]], t_s: f64, out: &mut [f64]) {
        self.base.bandwidth_many_kbps(states, t_s, out);
        let mut st = self.lock();
        self.set_time(&mut st, t_s);
        for (o, s) in out.iter_mut().zip(states) {
            *o = self.vary(&mut st, s[0], s[1], *o);
        }
    }
    fn name(&self) -> &'static str {
        "time_varying"
    }
}

impl TimeVarying {
    /// The base field's `b` at (x, y) under the drift and the spots at the time of `st`.
    fn vary(&self, st: &mut DriftState, x_m: f64, y_m: f64, mut b: f64) -> f64 {
        if self.amplitude_kbps > 0.0 {
            let i = ((x_m / self.cell_m).floor().max(0.0) as usize).min(self.nx - 1);
            let j = ((y_m / self.cell_m).floor().max(0.0) as usize).min(self.ny - 1);
            let m = st.period;
            b = (b + self.amplitude_kbps * self.drift_in(st, j * self.nx + i, m)).max(0.0);
        }
        for c in &st.centres {
            let d2 = (x_m - c[0]).powi(2) + (y_m - c[1]).powi(2);
            b *= 1.0 - self.spot_depth * (-d2 * self.inv_two_sigma2).exp();
        }
        b
    }
}

/// The bandwidth–altitude mapping H of (17): z̄ = z_min for b < b_min,
/// z̄ = S·(b − b_max) + z_max on [b_min, b_max] with S = (z_max − z_min)/(b_max − b_min),
/// z̄ = z_max for b > b_max.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AltitudeMap {
    pub b_min_kbps: f64,
    pub b_max_kbps: f64,
    pub z_min_m: f64,
    pub z_max_m: f64,
}

impl AltitudeMap {
    pub fn new(b: &BandwidthConfig, d: &DroneConfig) -> Self {
        AltitudeMap { b_min_kbps: b.b_min_kbps, b_max_kbps: b.b_max_kbps, z_min_m: d.z_min_m, z_max_m: d.z_max_m }
    }
    /// Reference altitude H(b) of (17), metres.
    ///
    /// ```
    /// use swarmcover::bandwidth::AltitudeMap;
    /// let h = AltitudeMap { b_min_kbps: 500.0, b_max_kbps: 5000.0, z_min_m: 6.0, z_max_m: 15.0 };
    /// assert_eq!(h.reference_altitude_m(100.0), 6.0);
    /// assert_eq!(h.reference_altitude_m(2750.0), 10.5);
    /// assert_eq!(h.reference_altitude_m(9000.0), 15.0);
    /// ```
    #[inline]
    pub fn reference_altitude_m(&self, b_kbps: f64) -> f64 {
        if b_kbps < self.b_min_kbps {
            self.z_min_m
        } else if b_kbps > self.b_max_kbps {
            self.z_max_m
        } else {
            let s = (self.z_max_m - self.z_min_m) / (self.b_max_kbps - self.b_min_kbps);
            s * (b_kbps - self.b_max_kbps) + self.z_max_m
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ScenarioConfig;
    use proptest::prelude::*;

    fn map() -> AltitudeMap {
        let c = ScenarioConfig::default();
        AltitudeMap::new(&c.bandwidth, &c.drones)
    }

    #[test]
    fn h_endpoints() {
        let h = map();
        assert_eq!(h.reference_altitude_m(500.0), 6.0);
        assert_eq!(h.reference_altitude_m(5000.0), 15.0);
        assert_eq!(h.reference_altitude_m(0.0), 6.0);
        assert_eq!(h.reference_altitude_m(1e9), 15.0);
    }

    proptest! {
        #[test]
        fn h_is_monotone_and_bounded(a in 0.0f64..8000.0, b in 0.0f64..8000.0) {
            let h = map();
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(h.reference_altitude_m(lo) <= h.reference_altitude_m(hi) + 1e-12);
            let z = h.reference_altitude_m(a);
            prop_assert!((6.0..=15.0).contains(&z));
        }
    }

    #[test]
    fn fields_stay_in_range_and_are_seeded() {
        let mut c = ScenarioConfig::default();
        let area = Area::from_config(&c.area);
        for kind in [FieldKind::UniformGrid, FieldKind::Smooth, FieldKind::Towers] {
            c.bandwidth.field = kind;
            let f1 = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(3));
            let f2 = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(3));
            let f3 = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(4));
            let mut differs = false;
            for k in 0..200 {
                let (x, y) = ((k * 37 % 100) as f64 + 0.3, (k * 53 % 100) as f64 + 0.7);
                let b = f1.bandwidth_kbps(x, y, 6.0, 0.0);
                assert!((500.0..=5000.0).contains(&b), "{kind:?} {b}");
                assert_eq!(b.to_bits(), f2.bandwidth_kbps(x, y, 6.0, 0.0).to_bits());
                differs |= b != f3.bandwidth_kbps(x, y, 6.0, 0.0);
            }
            assert!(differs, "{kind:?} ignores the seed");
        }
    }

    #[test]
    fn smooth_field_is_smooth() {
        let mut c = ScenarioConfig::default();
        c.bandwidth.field = FieldKind::Smooth;
        let area = Area::from_config(&c.area);
        let f = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(1));
        // 0.5 m apart (ℓ = 20 m): far smaller steps than the uniform grid's jumps.
        let mut max_jump: f64 = 0.0;
        for k in 0..200 {
            let x = k as f64 * 0.5;
            max_jump = max_jump.max((f.bandwidth_kbps(x, 50.0, 6.0, 0.0) - f.bandwidth_kbps(x + 0.5, 50.0, 6.0, 0.0)).abs());
        }
        assert!(max_jump < 400.0, "{max_jump}");
    }

    /// `bandwidth_many_kbps` gives `bandwidth_kbps`'s values bit for bit, for every field kind,
    /// the cellular one with 3 and 9 stations, with and without the drift and spots around it,
    /// over batches of 1 to 9 positions (the cellular field takes them four at a time), at
    /// several times and altitudes.
    #[test]
    fn many_positions_give_the_single_values() {
        let mut checked = 0;
        for kind in [FieldKind::UniformGrid, FieldKind::Smooth, FieldKind::Cellular] {
            for (stations, drift) in [(3, false), (9, false), (3, true)] {
                let mut c = if drift { drifting(800.0, 2) } else { ScenarioConfig::default() };
                c.bandwidth.field = kind;
                c.bandwidth.cellular.n_base_stations = stations;
                c.validate().unwrap();
                let area = Area::from_config(&c.area);
                let f = make_episode_field(&c, &area, &mut SimRng::seed_from_u64(stations as u64));
                for n in 1..=9 {
                    for step in [0u32, 7, 300] {
                        let t = f64::from(step) * c.dt_s;
                        let states: Vec<[f64; 3]> = (0..n).map(|k| [(k * 37 % 100) as f64 + 0.3, (k * 53 % 100) as f64 + 0.7, 6.0 + k as f64]).collect();
                        let mut out = vec![0.0; n];
                        f.bandwidth_many_kbps(&states, t, &mut out);
                        for (o, s) in out.iter().zip(&states) {
                            assert_eq!(o.to_bits(), f.bandwidth_kbps(s[0], s[1], s[2], t).to_bits(), "{kind:?} {stations} {drift} n {n}");
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 1000);
    }

    fn drifting(amplitude: f64, spots: usize) -> ScenarioConfig {
        let mut c = ScenarioConfig::default();
        let t = &mut c.bandwidth.time_varying;
        (t.amplitude_kbps, t.tau_s, t.period_s, t.n_spots) = (amplitude, 20.0, 1.0, spots);
        c.validate().unwrap();
        c
    }

    #[test]
    fn drift_is_a_pure_function_of_seed_cell_and_period() {
        let c = drifting(800.0, 2);
        let area = Area::from_config(&c.area);
        let f1 = make_episode_field(&c, &area, &mut SimRng::seed_from_u64(9));
        let f2 = make_episode_field(&c, &area, &mut SimRng::seed_from_u64(9));
        // f1 read every step at one point, f2 only at the end and in reverse order: same values.
        let pts = [(15.0, 25.0), (83.0, 41.0), (50.0, 99.0)];
        let mut late = vec![];
        for k in 0..600u32 {
            let t = f64::from(k) * c.dt_s;
            late.push(pts.map(|(x, y)| f1.bandwidth_kbps(x, y, 6.0, t).to_bits()));
        }
        for k in (0..600u32).rev().step_by(37) {
            let t = f64::from(k) * c.dt_s;
            assert_eq!(pts.map(|(x, y)| f2.bandwidth_kbps(x, y, 6.0, t).to_bits()), late[k as usize], "step {k}");
        }
        let f3 = make_episode_field(&c, &area, &mut SimRng::seed_from_u64(10));
        assert_ne!(f3.bandwidth_kbps(15.0, 25.0, 6.0, 30.0), f1.bandwidth_kbps(15.0, 25.0, 6.0, 30.0));
        // It changes in time, and the base field's draws come first: at a spot-free config the
        // field at t = 0 differs from the constant one only by the drift.
        assert_ne!(f1.bandwidth_kbps(15.0, 25.0, 6.0, 0.0), f1.bandwidth_kbps(15.0, 25.0, 6.0, 50.0));
    }

    #[test]
    fn drift_has_the_ar1_statistics() {
        let c = drifting(1.0, 0);
        let area = Area::from_config(&c.area);
        let mut rng = SimRng::seed_from_u64(2);
        let tv = TimeVarying::new(make_field(&c.bandwidth, &area, &mut rng), &c, &area, &mut rng);
        let (mut s2, mut lag, n) = (0.0, 0.0, 20_000u64);
        for cell in 0..100 {
            let mut prev = tv.drift(cell, 0);
            for m in 1..=n / 100 * 10 {
                let g = tv.drift(cell, m);
                s2 += g * g;
                lag += g * prev;
                prev = g;
            }
        }
        // Unit variance and lag-one correlation exp(−1 s / 20 s).
        assert!((s2 / 200_000.0 - 1.0).abs() < 0.03, "{}", s2 / 200_000.0);
        assert!((lag / s2 - (-1.0f64 / 20.0).exp()).abs() < 0.01, "{}", lag / s2);
    }

    /// Reads through the kept streams (cells sharing a slot, periods going back, long jumps)
    /// equal reads of a fresh field, which computes each value from g_c(0).
    #[test]
    fn kept_streams_give_the_values_of_a_fresh_field() {
        let c = drifting(1.0, 0);
        let area = Area::from_config(&c.area);
        let field = |seed| {
            let mut rng = SimRng::seed_from_u64(seed);
            TimeVarying::new(make_field(&c.bandwidth, &area, &mut rng), &c, &area, &mut rng)
        };
        let tv = field(4);
        let mut r = SimRng::seed_from_u64(1);
        let cells = [3, 3 + STREAM_SLOTS, 3 + 2 * STREAM_SLOTS, 40, 99];
        let mut m = [0u64; 5];
        for _ in 0..3000 {
            let k = (r.next_u64() % 5) as usize;
            m[k] = match r.next_u64() % 8 {
                0 => m[k].saturating_sub(3),
                1 => m[k] + 40,
                _ => m[k] + 1,
            };
            assert_eq!(tv.drift(cells[k], m[k]).to_bits(), field(4).drift(cells[k], m[k]).to_bits(), "cell {} period {}", cells[k], m[k]);
        }
    }

    #[test]
    fn spots_move_and_take_bandwidth() {
        let c = drifting(0.0, 1);
        let area = Area::from_config(&c.area);
        let mut rng = SimRng::seed_from_u64(4);
        let tv = TimeVarying::new(make_field(&c.bandwidth, &area, &mut rng), &c, &area, &mut rng);
        let mut rng = SimRng::seed_from_u64(4);
        let base = make_field(&c.bandwidth, &area, &mut rng);
        let (p0, p1) = (tv.spot_centre(0, 0.0), tv.spot_centre(0, 10.0));
        assert!(((p1[0] - p0[0]).hypot(p1[1] - p0[1]) - 10.0).abs() < 1e-9 || p1 != p0);
        for t in [0.0, 40.0, 400.0] {
            let p = tv.spot_centre(0, t);
            assert!((0.0..=100.0).contains(&p[0]) && (0.0..=100.0).contains(&p[1]), "{p:?}");
            let ratio = tv.bandwidth_kbps(p[0], p[1], 6.0, t) / base.bandwidth_kbps(p[0], p[1], 6.0, t);
            assert!((ratio - 0.3).abs() < 1e-9, "{ratio}");
        }
        assert_eq!(fold(105.0, 0.0, 100.0), 95.0);
        assert_eq!(fold(-5.0, 0.0, 100.0), 5.0);
        assert_eq!(fold(205.0, 0.0, 100.0), 5.0);
    }

    #[test]
    fn raster_reads_nearest_and_bilinear() {
        let mut c = ScenarioConfig::default();
        c.bandwidth.field = FieldKind::Raster;
        c.bandwidth.raster = crate::config::RasterConfig { cell_m: 50.0, nx: 3, ny: 2, values_kbps: vec![1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0], ..Default::default() };
        c.validate().unwrap();
        let area = Area::from_config(&c.area);
        let f = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(0));
        assert_eq!(f.bandwidth_kbps(20.0, 10.0, 6.0, 0.0), 1000.0);
        assert_eq!(f.bandwidth_kbps(30.0, 10.0, 6.0, 0.0), 2000.0);
        assert_eq!(f.bandwidth_kbps(99.0, 60.0, 6.0, 0.0), 6000.0);
        c.bandwidth.raster.interpolation = Interpolation::Bilinear;
        let f = make_field(&c.bandwidth, &area, &mut SimRng::seed_from_u64(0));
        assert!((f.bandwidth_kbps(25.0, 25.0, 6.0, 0.0) - 3000.0).abs() < 1e-9);
        assert_eq!(f.bandwidth_kbps(100.0, 50.0, 6.0, 0.0), 6000.0);
        assert_eq!(f.bandwidth_kbps(-10.0, -10.0, 6.0, 0.0), 1000.0);
    }

    #[test]
    fn bad_time_varying_and_raster_fields_are_named() {
        let field = |json: &str| match ScenarioConfig::from_json_str(json) {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{json}: {other:?}"),
        };
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"tau_s": -1}}}"#), "bandwidth.time_varying.tau_s");
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"amplitude_kbps": 100, "tau_s": 0}}}"#), "bandwidth.time_varying.tau_s");
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"amplitude_kbps": 100, "period_s": 0.01}}}"#), "bandwidth.time_varying.period_s");
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"n_spots": 100000}}}"#), "bandwidth.time_varying.n_spots");
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"spot_depth": 1.5}}}"#), "bandwidth.time_varying.spot_depth");
        assert_eq!(field(r#"{"bandwidth": {"time_varying": {"amplitude_kbps": 1, "tau_s": 1}, "cell_m": 0.02}}"#), "bandwidth.cell_m");
        assert_eq!(field(r#"{"bandwidth": {"field": "raster"}}"#), "bandwidth.raster.values_kbps");
        assert_eq!(field(r#"{"bandwidth": {"raster": {"nx": 2, "ny": 1, "values_kbps": [1]}}}"#), "bandwidth.raster.values_kbps");
        assert_eq!(field(r#"{"bandwidth": {"raster": {"nx": 2, "ny": 1, "values_kbps": [1, -3]}}}"#), "bandwidth.raster.values_kbps[1]");
        assert_eq!(field(r#"{"bandwidth": {"raster": {"nx": 4000000000, "ny": 4000000000}}}"#), "bandwidth.raster.nx");
        assert_eq!(field(r#"{"bandwidth": {"raster": {"cell_m": 0}}}"#), "bandwidth.raster.cell_m");
    }

    #[test]
    fn a_drifting_world_continues_bit_for_bit_after_a_snapshot() {
        let mut c = drifting(1500.0, 2);
        c.bandwidth.time_varying.period_s = 0.5;
        let act: Vec<[f64; 3]> = (0..3).map(|k| [0.3 + 0.1 * k as f64, -0.5, 0.4]).collect();
        let mut w = crate::world::World::new(c.clone()).unwrap();
        w.reset(Some(5));
        for _ in 0..30 {
            w.step(&act).unwrap();
        }
        let blob = w.snapshot(b"");
        let mut copy = crate::world::World::new(c).unwrap();
        copy.restore(&blob).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..80 {
            w.step(&act).unwrap();
            copy.step(&act).unwrap();
            assert_eq!(w.bandwidth_kbps(), copy.bandwidth_kbps());
            seen.insert(w.bandwidth_kbps()[0].to_bits());
        }
        assert!(seen.len() > 10, "the field changes in time: {} values", seen.len());
        assert_eq!(w.states(), copy.states());
    }
}


