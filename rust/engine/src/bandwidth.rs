//! Bandwidth fields b(x, y, z, t) in kbit/s and the bandwidth-to-altitude mapping H (17).
//!
//! Every field implements [`BandwidthField`]; the time argument is there for time-varying
//! fields (the paper's field is constant in time and altitude).

use crate::config::{BandwidthConfig, DroneConfig, FieldKind};
use crate::geometry::Area;
use crate::rng::SimRng;

/// A spatial (and possibly time-varying) available-bandwidth field.
pub trait BandwidthField: Send + Sync + std::fmt::Debug {
    /// Available bandwidth at `(x_m, y_m)` and altitude `z_m` at time `t_s`, kbit/s.
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, z_m: f64, t_s: f64) -> f64;
    /// A short name for reports.
    fn name(&self) -> &'static str;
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
}

impl BandwidthField for UniformGridField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, _z_m: f64, _t_s: f64) -> f64 {
        let i = ((x_m / self.cell_m).floor().max(0.0) as usize).min(self.nx - 1);
        let j = ((y_m / self.cell_m).floor().max(0.0) as usize).min(self.ny - 1);
        self.values_kbps[j * self.nx + i]
    }
    fn name(&self) -> &'static str {
        "uniform_grid"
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

/// Draws the configured field from the environment's RNG.
pub fn make_field(cfg: &BandwidthConfig, area: &Area, rng: &mut SimRng) -> Box<dyn BandwidthField> {
    match cfg.field {
        FieldKind::UniformGrid => Box::new(UniformGridField::new(cfg, area, rng)),
        FieldKind::Smooth => Box::new(SmoothField::new(cfg, rng)),
        FieldKind::Towers => Box::new(TowersField::new(cfg, area, rng)),
        FieldKind::Cellular => Box::new(crate::cellular::CellularField::new(cfg, area, rng)),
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
}
