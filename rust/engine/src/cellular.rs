//! A cellular uplink bandwidth field b(x, y, z) (`bandwidth.field = "cellular"`): each drone
//! streams to the base station (BS) that receives it best; its throughput follows from the
//! uplink SNR by the truncated Shannon bound.
//!
//! **Path loss** (d₂D, d₃D in m, f_c in GHz, h_BS, h_UT the BS and drone heights in m):
//!
//! - 3GPP TR 38.901 V17 Table 7.4.1-1, UMa, for h_UT ≤ 22.5 m: d'_BP = 4·h'_BS·h'_UT·f_c/c with
//!   h' = h − 1 m; PL_LOS = 28 + 22·log10 d₃D + 20·log10 f_c up to d'_BP, beyond it
//!   28 + 40·log10 d₃D + 20·log10 f_c − 9·log10(d'_BP² + (h_BS − h_UT)²), σ_SF = 4 dB;
//!   PL_NLOS = max(PL_LOS, 13.54 + 39.08·log10 d₃D + 20·log10 f_c − 0.6·(h_UT − 1.5)), σ_SF = 6 dB.
//! - The same table, UMi-Street Canyon: PL_LOS = 32.4 + 21·log10 d₃D + 20·log10 f_c, beyond d'_BP
//!   32.4 + 40·log10 d₃D + 20·log10 f_c − 9.5·log10(d'_BP² + (h_BS − h_UT)²), σ_SF = 4 dB;
//!   PL_NLOS = max(PL_LOS, 35.3·log10 d₃D + 22.4 + 21.3·log10 f_c − 0.3·(h_UT − 1.5)), σ_SF = 7.82 dB.
//! - 3GPP TR 36.777 V15 Table B-2 (UMa-AV), for 22.5 m < h_UT ≤ 300 m:
//!   PL_LOS = 28 + 22·log10 d₃D + 20·log10 f_c, σ_SF = 4.64·exp(−0.0066·h_UT) dB;
//!   PL_NLOS = −17.5 + (46 − 7·log10 h_UT)·log10 d₃D + 20·log10(40π·f_c/3), σ_SF = 6 dB.
//!   (UMi is refused above 22.5 m by the config's validation.)
//!
//! d₂D is taken at least 10 m (the tables' lower validity bound).
//!
//! **LOS probability**, TR 38.901 Table 7.4.2-1: 1 for d₂D ≤ 18 m, else
//! UMi: 18/d₂D + exp(−d₂D/36)·(1 − 18/d₂D); UMa: [18/d₂D + exp(−d₂D/63)·(1 − 18/d₂D)]·
//! (1 + C'(h_UT)·5/4·(d₂D/100)³·exp(−d₂D/150)), C' = 0 for h_UT ≤ 13 m, ((h_UT − 13)/10)^1.5 above.
//! TR 36.777 Table B-1 (UMa-AV, 22.5 m < h_UT ≤ 100 m): d₁ = max(460·log10 h_UT − 700, 18),
//! p₁ = 4300·log10 h_UT − 3800, P = 1 for d₂D ≤ d₁, else d₁/d₂D + exp(−d₂D/p₁)·(1 − d₁/d₂D);
//! 1 above 100 m. A drone is in LOS of a BS where a spatially correlated uniform u(x, y) < P_LOS
//! (spatially consistent LOS in the manner of TR 38.901 §7.6.3.3), u = Φ(g) of a unit Gaussian
//! field g (below). Most links are far from the decision's boundary: per station, bounds of
//! P_LOS over the area give thresholds of g that decide without Φ, and bounds of P_LOS at the
//! distance decide without its exponentials ([`LosShortcut`], [`model::los_at`]); the decision
//! is always the one of the formulas.
//!
//! **Shadowing**: log-normal, σ_SF·g(x, y) dB with g a unit Gaussian field of exponential
//! correlation exp(−Δ/d_corr) (TR 38.901 Table 7.5-6: 37–50 m for UMa, 10–13 m for UMi),
//! one per BS, drawn from the seed as random Fourier features of that kernel (a bivariate
//! Cauchy spectrum) and tabulated on a `grid_m` grid at reset (bilinear lookup).
//!
//! **Throughput**: SNR = P_tx − PL − SF − (−174 dBm/Hz + 10·log10 B + NF + interference margin);
//! TR 36.942 V17 Annex A.2 uplink: SE = 0 for SNR < −10 dB, else min(α·log2(1 + SNR), 2.0 b/s/Hz)
//! with α = 0.4; b = B·SE.
//!
//! Per query, log10 is taken as ln·log10(e), 10^x as exp(x·ln 10) and d₂D as √(dx² + dy²)
//! ([`model::log10`], [`model::exp10`], [`model::distance_m`]): within a few ulp of libm's
//! log10, pow and hypot, and faster.

use crate::config::{within, BandwidthConfig, CellScenario, CellularConfig, FieldKind, ScenarioConfig};
use crate::error::{Error, Result};
use crate::geometry::Area;
use crate::rng::SimRng;
use model::distance_m;

/// Farthest a base station may be from the area's bounding box, metres (TR 38.901's
/// path-loss tables hold to 5 km).
pub const MAX_STATION_DISTANCE_M: f64 = 5_000.0;
/// Most base stations a field may have.
pub const MAX_STATIONS: usize = 64;

/// Checks `bandwidth.cellular` (always: a config keeps its sections valid whichever field is on).
pub fn validate(cfg: &ScenarioConfig) -> Result<()> {
    let c = &cfg.bandwidth.cellular;
    within("bandwidth.cellular.carrier_ghz", c.carrier_ghz, 0.5, 100.0)?;
    within("bandwidth.cellular.bandwidth_mhz", c.bandwidth_mhz, 0.01, 400.0)?;
    within("bandwidth.cellular.tx_power_dbm", c.tx_power_dbm, -40.0, 46.0)?;
    within("bandwidth.cellular.noise_figure_db", c.noise_figure_db, 0.0, 30.0)?;
    within("bandwidth.cellular.interference_margin_db", c.interference_margin_db, 0.0, 60.0)?;
    within("bandwidth.cellular.shadowing_corr_m", c.shadowing_corr_m, 1.0, 1e4)?;
    within("bandwidth.cellular.los_corr_m", c.los_corr_m, 1.0, 1e4)?;
    within("bandwidth.cellular.grid_m", c.grid_m, 0.1, 1e4)?;
    within("bandwidth.cellular.bs_height_m", c.bs_height_m, 1.0, 300.0)?;
    within("bandwidth.cellular.placement_radius_m", c.placement_radius_m, 0.0, MAX_STATION_DISTANCE_M)?;
    if c.n_base_stations < 1 || c.n_base_stations > MAX_STATIONS {
        return Err(Error::config("bandwidth.cellular.n_base_stations", "must lie in [1, 64]"));
    }
    if c.base_stations.len() > MAX_STATIONS {
        return Err(Error::config("bandwidth.cellular.base_stations", "at most 64 stations"));
    }
    let [w, h] = crate::map::validate::bounds(&cfg.area);
    let d = MAX_STATION_DISTANCE_M;
    for (i, p) in c.base_stations.iter().enumerate() {
        let f = format!("bandwidth.cellular.base_stations[{i}]");
        within(&f, p[0], -d, w + d)?;
        within(&f, p[1], -d, h + d)?;
        within(&format!("{f}[2]"), p[2], 1.0, 300.0)?;
    }
    if cfg.bandwidth.field == FieldKind::Cellular {
        if c.scenario == CellScenario::Umi && cfg.drones.z_max_m > AERIAL_ABOVE_M {
            return Err(Error::config("bandwidth.cellular.scenario", "umi has no aerial model: drones.z_max_m must be at most 22.5 m (or use uma)"));
        }
        if cfg.drones.z_max_m > 300.0 {
            return Err(Error::config("drones.z_max_m", "the cellular field's models hold up to 300 m"));
        }
    }
    Ok(())
}

/// Speed of light, m/s.
const C_MPS: f64 = 299_792_458.0;
/// Above this drone height the aerial models of TR 36.777 apply, metres.
pub const AERIAL_ABOVE_M: f64 = 22.5;
/// TR 36.942 Annex A uplink: attenuation α, maximum spectral efficiency, SNR floor.
pub const SHANNON_ALPHA: f64 = 0.4;
pub const SE_MAX_BPS_PER_HZ: f64 = 2.0;
pub const SNR_MIN_DB: f64 = -10.0;
/// An SNR at which the truncated Shannon bound is certainly at its cap (it reaches it at 14.9 dB).
const SNR_CAPPED_DB: f64 = 15.0;
/// Random Fourier features per tabulated field.
const FEATURES: usize = 48;

/// Path loss in dB and LOS probability of one link (pure functions of the standard).
pub mod model {
    use super::*;

    /// The terms of the path loss and LOS formulas below that depend only on the drone's
    /// altitude and the carrier: computed once per position and shared by every station.
    #[derive(Clone, Copy, Debug)]
    pub struct UtTerms {
        scn: CellScenario,
        h_ut_m: f64,
        fc_ghz: f64,
        /// log10(f_c / GHz).
        lf: f64,
        /// Aerial UMa (h_UT > 22.5 m): log10(h_UT), σ_SF of LOS and 20·log10(40π f_c / 3).
        aerial: Option<(f64, f64, f64)>,
        /// Ground UMa: C'(h_UT) = ((h_UT − 13) / 10)^1.5 above 13 m, else 0.
        uma_c: f64,
        /// An upper bound of the ground UMa factor 1 + C'·5/4·(d/100)³·exp(−d/150) over all d.
        uma_factor_max: f64,
        /// The altitude class of [`super::LosShortcut`] (ground models only).
        pub(super) class: Option<usize>,
    }

    /// The terms that depend only on the carrier: computed once per field.
    #[derive(Clone, Copy, Debug)]
    pub struct CarrierTerms {
        fc_ghz: f64,
        /// log10(f_c / GHz).
        lf: f64,
        /// 20·log10(40π f_c / 3), the aerial NLOS carrier term.
        aerial_nlos_fc_db: f64,
    }

    impl CarrierTerms {
        pub fn new(fc_ghz: f64) -> CarrierTerms {
            CarrierTerms { fc_ghz, lf: fc_ghz.log10(), aerial_nlos_fc_db: 20.0 * (40.0 * std::f64::consts::PI * fc_ghz / 3.0).log10() }
        }
    }

    impl UtTerms {
        pub fn new(scn: CellScenario, h_ut_m: f64, fc_ghz: f64) -> UtTerms {
            UtTerms::at_carrier(scn, h_ut_m, &CarrierTerms::new(fc_ghz))
        }

        /// [`UtTerms::new`] with the carrier's terms computed once.
        pub fn at_carrier(scn: CellScenario, h_ut_m: f64, c: &CarrierTerms) -> UtTerms {
            let aerial = (scn == CellScenario::Uma && h_ut_m > AERIAL_ABOVE_M).then(|| (h_ut_m.log10(), 4.64 * (-0.0066 * h_ut_m).exp(), c.aerial_nlos_fc_db));
            let uma_c = uma_c_prime(h_ut_m);
            let uma_factor_max = uma_factor_bound_of(scn, uma_c);
            let class = if aerial.is_some() { None } else { CLASS_TOP_M.iter().position(|&top| h_ut_m <= top) };
            UtTerms { scn, h_ut_m, fc_ghz: c.fc_ghz, lf: c.lf, aerial, uma_c, uma_factor_max, class }
        }
    }

    /// TR 38.901 Table 7.4.1-1 and TR 36.777 Table B-2: (path loss dB, σ_SF dB).
    pub fn path_loss_db(scn: CellScenario, los: bool, d2d_m: f64, h_bs_m: f64, h_ut_m: f64, fc_ghz: f64) -> (f64, f64) {
        path_loss_db_at(los, d2d_m, h_bs_m, &UtTerms::new(scn, h_ut_m, fc_ghz))
    }

    /// [`path_loss_db`] with the altitude's terms computed once.
    pub fn path_loss_db_at(los: bool, d2d_m: f64, h_bs_m: f64, t: &UtTerms) -> (f64, f64) {
        let (scn, h_ut_m, fc_ghz, lf) = (t.scn, t.h_ut_m, t.fc_ghz, t.lf);
        let d2 = d2d_m.max(10.0);
        let d3 = (d2 * d2 + (h_bs_m - h_ut_m).powi(2)).sqrt();
        let lg = log10(d3);
        if let Some((lh, sigma_los, nlos_fc_db)) = t.aerial {
            let pl_los = 28.0 + 22.0 * lg + 20.0 * lf;
            if los {
                return (pl_los, sigma_los);
            }
            let nlos = -17.5 + (46.0 - 7.0 * lh) * lg + nlos_fc_db;
            return (nlos.max(pl_los), 6.0);
        }
        let d_bp = 4.0 * (h_bs_m - 1.0) * (h_ut_m - 1.0).max(0.0) * fc_ghz * 1e9 / C_MPS;
        // log10(d'_BP² + (h_BS − h_UT)²), needed beyond the breakpoint only.
        let breakpoint = || (d_bp * d_bp + (h_bs_m - h_ut_m).powi(2)).log10();
        let pl_los = match (scn, d2 > d_bp) {
            (CellScenario::Uma, false) => 28.0 + 22.0 * lg + 20.0 * lf,
            (CellScenario::Uma, true) => 28.0 + 40.0 * lg + 20.0 * lf - 9.0 * breakpoint(),
            (CellScenario::Umi, false) => 32.4 + 21.0 * lg + 20.0 * lf,
            (CellScenario::Umi, true) => 32.4 + 40.0 * lg + 20.0 * lf - 9.5 * breakpoint(),
        };
        if los {
            return (pl_los, 4.0);
        }
        match scn {
            CellScenario::Uma => ((13.54 + 39.08 * lg + 20.0 * lf - 0.6 * (h_ut_m - 1.5)).max(pl_los), 6.0),
            CellScenario::Umi => ((35.3 * lg + 22.4 + 21.3 * lf - 0.3 * (h_ut_m - 1.5)).max(pl_los), 7.82),
        }
    }

    /// TR 38.901 Table 7.4.2-1 and TR 36.777 Table B-1: P_LOS.
    pub fn los_probability(scn: CellScenario, d2d_m: f64, h_ut_m: f64) -> f64 {
        los_probability_at(d2d_m, &UtTerms::new(scn, h_ut_m, 1.0))
    }

    /// [`los_probability`] with the altitude's terms computed once.
    pub fn los_probability_at(d2d_m: f64, t: &UtTerms) -> f64 {
        let d = d2d_m;
        if let Some((lh, _, _)) = t.aerial {
            if t.h_ut_m > 100.0 {
                return 1.0;
            }
            let d1 = (460.0 * lh - 700.0).max(18.0);
            let p1 = 4300.0 * lh - 3800.0;
            return if d <= d1 { 1.0 } else { d1 / d + (-d / p1).exp() * (1.0 - d1 / d) };
        }
        if d <= 18.0 {
            return 1.0;
        }
        match t.scn {
            CellScenario::Umi => 18.0 / d + (-d / 36.0).exp() * (1.0 - 18.0 / d),
            CellScenario::Uma => {
                let ground = 18.0 / d + (-d / 63.0).exp() * (1.0 - 18.0 / d);
                // With C' = 0 the factor is exactly 1: skip its exp.
                if t.uma_c == 0.0 { ground } else { ground * (1.0 + t.uma_c * 1.25 * (d / 100.0).powi(3) * (-d / 150.0).exp()) }
            }
        }
    }

    /// C'(h_UT) of the ground UMa LOS probability: ((h_UT − 13) / 10)^1.5 above 13 m, else 0.
    pub fn uma_c_prime(h_ut_m: f64) -> f64 {
        if h_ut_m <= 13.0 { 0.0 } else { ((h_ut_m - 13.0) / 10.0).powf(1.5) }
    }

    /// The upper bound of the ground UMa factor at altitude `h_ut_m` (1 for UMi and up to 13 m).
    pub fn uma_factor_bound(scn: CellScenario, h_ut_m: f64) -> f64 {
        uma_factor_bound_of(scn, uma_c_prime(h_ut_m))
    }

    /// [`uma_factor_bound`] from C': (d/100)³·exp(−d/150) ≤ (d/100)³·(3·150/(e·d))³ = (4.5/e)³,
    /// as x³·e^−x ≤ (3/e)³.
    fn uma_factor_bound_of(scn: CellScenario, uma_c: f64) -> f64 {
        if scn == CellScenario::Umi {
            return 1.0;
        }
        1.0 + uma_c * 1.25 * (4.5 / std::f64::consts::E).powi(3)
    }

    /// An upper bound of the ground models' P_LOS at d₂D = d > 18 m: 18/d + exp(−d/L)·(1 − 18/d)
    /// with exp(−x) ≤ (2/(e·x))² (x²·e^−x ≤ (2/e)²), times the factor's bound, widened by 1e-9
    /// relative against rounding. Decreasing in d from 27 m on.
    pub fn los_probability_bound(scn: CellScenario, d: f64, factor: f64) -> f64 {
        let inv_d = 1.0 / d;
        let a = 18.0 * inv_d;
        let l = if scn == CellScenario::Umi { 36.0 } else { 63.0 };
        let e_max = (2.0 * l / std::f64::consts::E * inv_d).powi(2);
        ((a + e_max * (1.0 - a)) * factor * (1.0 + 1e-9)).min(1.0)
    }

    /// Whether a link is in LOS: `u < P_LOS(d₂D)`, the same decision as with
    /// [`los_probability_at`], whose exponentials are evaluated only when u lies between the
    /// bounds 18/d ≤ P_LOS ≤ [`los_probability_bound`] of the ground models (the exponential
    /// term and the UMa factor only add to 18/d).
    pub fn los_at(u: f64, d2d_m: f64, t: &UtTerms) -> bool {
        let d = d2d_m;
        if t.aerial.is_some() || d <= 18.0 {
            return u < los_probability_at(d, t);
        }
        // The bounds need not be rounded as P_LOS is: 18/d is taken as 18·(1/d), shrunk by 1e-12.
        if u < 18.0 * (1.0 / d) * (1.0 - 1e-12) {
            return true;
        }
        if u >= los_probability_bound(t.scn, d, t.uma_factor_max) {
            return false;
        }
        u < los_probability_at(d, t)
    }

    /// TR 36.942 Annex A.2, uplink: throughput in kbit/s over `bandwidth_hz` at `snr_db`.
    pub fn throughput_kbps(snr_db: f64, bandwidth_hz: f64) -> f64 {
        if snr_db < SNR_MIN_DB {
            return 0.0;
        }
        // From 15 dB on 0.4·log2(1 + 10^1.5) = 2.011 > SE_MAX: the cap, without pow and log2.
        if snr_db >= SNR_CAPPED_DB {
            return SE_MAX_BPS_PER_HZ * bandwidth_hz / 1000.0;
        }
        let se = (SHANNON_ALPHA * (1.0 + exp10(snr_db / 10.0)).log2()).min(SE_MAX_BPS_PER_HZ);
        se * bandwidth_hz / 1000.0
    }

    /// log10 x as ln(x)·log10(e): libm's ln is faster than its log10 (within 2 ulp of it).
    #[inline]
    pub fn log10(x: f64) -> f64 {
        x.ln() * std::f64::consts::LOG10_E
    }

    /// 10^x as exp(x·ln 10) (faster than pow; within a few ulp of it).
    #[inline]
    pub fn exp10(x: f64) -> f64 {
        (x * std::f64::consts::LN_10).exp()
    }

    /// The planar distance √(dx² + dy²), metres (sqrt is correctly rounded everywhere and
    /// faster than hypot; the offsets here are far from overflow).
    #[inline]
    pub fn distance_m(dx: f64, dy: f64) -> f64 {
        (dx * dx + dy * dy).sqrt()
    }

    /// Thermal noise plus receiver noise figure and interference margin over `bandwidth_hz`, dBm.
    pub fn noise_dbm(bandwidth_hz: f64, noise_figure_db: f64, margin_db: f64) -> f64 {
        -174.0 + 10.0 * bandwidth_hz.log10() + noise_figure_db + margin_db
    }
}

/// A unit Gaussian field tabulated on a grid (row-major, `ny` rows of `nx`).
#[derive(Clone, Debug)]
struct Grid {
    nx: usize,
    ny: usize,
    cell_m: f64,
    values: Vec<f32>,
}

impl Grid {
    /// Random Fourier features of exp(−Δ/ℓ): ω = n/(ℓ·|m|), n ~ N(0, I₂), m ~ N(0, 1).
    fn draw(nx: usize, ny: usize, cell_m: f64, corr_m: f64, rng: &mut SimRng) -> Grid {
        let feats: Vec<([f64; 2], f64)> = (0..FEATURES)
            .map(|_| {
                let (a, b, m) = (rng.normal(), rng.normal(), rng.normal().abs().max(1e-12));
                ([a / (corr_m * m), b / (corr_m * m)], rng.uniform_in(0.0, std::f64::consts::TAU))
            })
            .collect();
        let norm = (2.0 / FEATURES as f64).sqrt();
        // cos(ω_x·x + ω_y·y + φ) = cos(ω_x·x)·cos(ω_y·y + φ) − sin(ω_x·x)·sin(ω_y·y + φ): the
        // sines and cosines per column and per row, so a grid costs FEATURES·(nx + ny) of them
        // instead of FEATURES·nx·ny (a reset of the default field took ~50 ms that way).
        let (mut col_cos, mut col_sin) = (vec![0.0; FEATURES * nx], vec![0.0; FEATURES * nx]);
        for (f, (w, _)) in feats.iter().enumerate() {
            for i in 0..nx {
                (col_sin[f * nx + i], col_cos[f * nx + i]) = (w[0] * (i as f64 * cell_m)).sin_cos();
            }
        }
        let mut values = Vec::with_capacity(nx * ny);
        let mut row = vec![0.0f64; nx];
        for j in 0..ny {
            row.fill(0.0);
            for (f, (w, p)) in feats.iter().enumerate() {
                let (rs, rc) = (w[1] * (j as f64 * cell_m) + p).sin_cos();
                let (cc, cs) = (&col_cos[f * nx..(f + 1) * nx], &col_sin[f * nx..(f + 1) * nx]);
                for ((g, &c), &s) in row.iter_mut().zip(cc).zip(cs) {
                    *g += c * rc - s * rs;
                }
            }
            values.extend(row.iter().map(|&g| (norm * g) as f32));
        }
        Grid { nx, ny, cell_m, values }
    }

    /// Where (x, y) falls in this grid's cells (clamped to the grid): every grid of a field has
    /// the same shape, so one lookup serves all of its stations' fields.
    fn locate(&self, x: f64, y: f64) -> GridPoint {
        let fx = (x / self.cell_m).clamp(0.0, (self.nx - 1) as f64);
        let fy = (y / self.cell_m).clamp(0.0, (self.ny - 1) as f64);
        let (i, j) = ((fx as usize).min(self.nx.saturating_sub(2)), (fy as usize).min(self.ny.saturating_sub(2)));
        let (i1, j1) = ((i + 1).min(self.nx - 1), (j + 1).min(self.ny - 1));
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let (row, row1) = (j * self.nx, j1 * self.nx);
        GridPoint { corners: [row + i, row + i1, row1 + i, row1 + i1], tx, ty, sx: 1.0 - tx, sy: 1.0 - ty }
    }

    /// Bilinear value at a located point.
    fn at(&self, p: &GridPoint) -> f64 {
        let [v00, v10, v01, v11] = p.corners.map(|k| f64::from(self.values[k]));
        (v00 * p.sx + v10 * p.tx) * p.sy + (v01 * p.sx + v11 * p.tx) * p.ty
    }
}

/// A point located in a [`Grid`]: the indices of its cell's corners (i, j), (i + 1, j),
/// (i, j + 1), (i + 1, j + 1) and the fractions t across the cell and s = 1 − t.
#[derive(Clone, Copy, Debug)]
struct GridPoint {
    corners: [usize; 4],
    tx: f64,
    ty: f64,
    sx: f64,
    sy: f64,
}

/// Tops of the altitude classes of [`LosShortcut`], metres (the UMa factor grows with altitude
/// from 13 m on; above 22.5 m the aerial models hold and no shortcut is taken).
const CLASS_TOP_M: [f64; 7] = [13.0, 14.0, 15.0, 16.5, 18.0, 20.0, AERIAL_ABOVE_M];

/// Thresholds of one station's LOS field g that decide u = Φ(g) < P_LOS without Φ. Over the
/// distances [d_near, d_far] a drone in the area can have to the station, P_LOS ≥ 18/d_far, so
/// g < g_lo (where Φ < 18/d_far) is LOS; from d_near ≥ 27 m on, P_LOS at altitudes up to a
/// class's top is at most [`model::los_probability_bound`] at d_near, so g ≥ g_hi[class] is NLOS.
#[derive(Clone, Debug)]
struct LosShortcut {
    d_near: f64,
    d_far: f64,
    g_lo: f64,
    g_hi: [f64; CLASS_TOP_M.len()],
}

/// Margin in u between a threshold's Φ and its bound, far above Φ's rounding.
const U_MARGIN: f64 = 1e-9;

impl LosShortcut {
    fn new(scn: CellScenario, pos: [f64; 3], area: &crate::geometry::Rect) -> LosShortcut {
        let dx = (area.x0 - pos[0]).max(pos[0] - area.x1).max(0.0);
        let dy = (area.y0 - pos[1]).max(pos[1] - area.y1).max(0.0);
        let d_near = dx.hypot(dy);
        let d_far = (pos[0] - area.x0).abs().max((pos[0] - area.x1).abs()).hypot((pos[1] - area.y0).abs().max((pos[1] - area.y1).abs()));
        let g_lo = if d_far > 18.0 { phi_crossing(18.0 / d_far * (1.0 - 1e-12) - U_MARGIN).0 } else { f64::NEG_INFINITY };
        let g_hi = CLASS_TOP_M.map(|top| {
            let hi = model::los_probability_bound(scn, d_near, model::uma_factor_bound(scn, top));
            if d_near >= 27.0 && hi + U_MARGIN < 1.0 { phi_crossing(hi + U_MARGIN).1 } else { f64::INFINITY }
        });
        LosShortcut { d_near, d_far, g_lo, g_hi }
    }

    /// u = Φ(g) < P_LOS(d) for a link at d₂D = d with the altitude's terms `t`.
    fn is_los(&self, g: f64, d: f64, t: &model::UtTerms) -> bool {
        if g < self.g_lo && d <= self.d_far {
            return true;
        }
        if let Some(c) = t.class {
            if g >= self.g_hi[c] && d >= self.d_near {
                return false;
            }
        }
        model::los_at(crate::bandwidth::normal_cdf(g), d, t)
    }
}

/// (lo, hi), hi − lo at bisection precision, with Φ(g) < `u` for every g ≤ lo and Φ(g) ≥ `u`
/// for every g ≥ hi (bisection on the engine's Φ, which is non-decreasing).
fn phi_crossing(u: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (-40.0, 40.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if crate::bandwidth::normal_cdf(mid) < u { lo = mid } else { hi = mid }
    }
    (lo, hi)
}

/// One base station with its shadowing field, its LOS field g (u = Φ(g)) and the LOS
/// decision's thresholds.
#[derive(Clone, Debug)]
struct Station {
    pos: [f64; 3],
    shadow: Grid,
    los_g: Grid,
    los: LosShortcut,
}

/// The cellular field of one episode.
#[derive(Clone, Debug)]
pub struct CellularField {
    scn: CellScenario,
    carrier: model::CarrierTerms,
    bandwidth_hz: f64,
    tx_power_dbm: f64,
    noise_dbm: f64,
    stations: Vec<Station>,
}

/// Grid points per axis of the tabulated fields over a `w` × `h` area (for the memory bound).
pub fn grid_dims(w_m: f64, h_m: f64, grid_m: f64) -> (f64, f64) {
    ((w_m / grid_m).ceil() + 1.0, (h_m / grid_m).ceil() + 1.0)
}

/// The base stations: the configured ones, or `n_base_stations` on a ring of
/// `placement_radius_m` around the area's centre, equally spaced from a random angle.
pub fn station_positions(c: &CellularConfig, area: &Area, rng: &mut SimRng) -> Vec<[f64; 3]> {
    if !c.base_stations.is_empty() {
        return c.base_stations.clone();
    }
    let b = area.bounds();
    let (cx, cy) = (0.5 * (b.x0 + b.x1), 0.5 * (b.y0 + b.y1));
    let phase = rng.uniform_in(0.0, std::f64::consts::TAU);
    let n = c.n_base_stations;
    (0..n)
        .map(|k| {
            let a = phase + std::f64::consts::TAU * k as f64 / n as f64;
            [cx + c.placement_radius_m * a.cos(), cy + c.placement_radius_m * a.sin(), c.bs_height_m]
        })
        .collect()
}

impl CellularField {
    pub fn new(cfg: &BandwidthConfig, area: &Area, rng: &mut SimRng) -> CellularField {
        let c = &cfg.cellular;
        let b = area.bounds();
        let (fx, fy) = grid_dims(b.width(), b.height(), c.grid_m);
        let (nx, ny) = (fx as usize, fy as usize);
        let stations = station_positions(c, area, rng)
            .into_iter()
            .map(|pos| Station {
                pos,
                los: LosShortcut::new(c.scenario, pos, &b),
                shadow: Grid::draw(nx, ny, c.grid_m, c.shadowing_corr_m, rng),
                los_g: Grid::draw(nx, ny, c.grid_m, c.los_corr_m, rng),
            })
            .collect();
        let bandwidth_hz = c.bandwidth_mhz * 1e6;
        CellularField {
            scn: c.scenario,
            carrier: model::CarrierTerms::new(c.carrier_ghz),
            bandwidth_hz,
            tx_power_dbm: c.tx_power_dbm,
            noise_dbm: model::noise_dbm(bandwidth_hz, c.noise_figure_db, c.interference_margin_db),
            stations,
        }
    }

    /// The base stations (x, y, height), metres.
    pub fn stations(&self) -> Vec<[f64; 3]> {
        self.stations.iter().map(|s| s.pos).collect()
    }

    /// The best uplink SNR over the stations at (x, y, z), dB.
    pub fn snr_db(&self, x_m: f64, y_m: f64, z_m: f64) -> f64 {
        let mut out = [0.0];
        self.snr_many_db(&[[x_m, y_m, z_m]], &mut out);
        out[0]
    }

    /// [`CellularField::snr_db`] at each of up to [`POSITIONS_AT_ONCE`] positions (x, y, z),
    /// station by station over all positions: their chains of dependent operations (two
    /// square roots, a logarithm) interleave. The same values: each position's maximum is taken
    /// over the stations in order.
    fn snr_many_db(&self, states: &[[f64; 3]], out: &mut [f64]) {
        debug_assert!(states.len() <= POSITIONS_AT_ONCE && out.len() == states.len());
        let n = states.len().min(POSITIONS_AT_ONCE).min(out.len());
        out[..n].fill(f64::NEG_INFINITY);
        let Some(first) = self.stations.first() else { return };
        let mut at = [None; POSITIONS_AT_ONCE];
        for (a, s) in at.iter_mut().zip(&states[..n]) {
            *a = Some((first.shadow.locate(s[0], s[1]), model::UtTerms::at_carrier(self.scn, s[2], &self.carrier)));
        }
        for st in &self.stations {
            for ((best, s), a) in out.iter_mut().zip(&states[..n]).zip(&at) {
                let Some((p, terms)) = a else { continue };
                let d2d = distance_m(st.pos[0] - s[0], st.pos[1] - s[1]);
                let los = st.los.is_los(st.los_g.at(p), d2d, terms);
                let (pl, sigma) = model::path_loss_db_at(los, d2d, st.pos[2], terms);
                let snr = self.tx_power_dbm - pl - sigma * st.shadow.at(p) - self.noise_dbm;
                *best = best.max(snr);
            }
        }
    }
}

/// Positions [`CellularField::snr_many_db`] evaluates together.
const POSITIONS_AT_ONCE: usize = 4;

impl crate::bandwidth::BandwidthField for CellularField {
    fn bandwidth_kbps(&self, x_m: f64, y_m: f64, z_m: f64, _t_s: f64) -> f64 {
        model::throughput_kbps(self.snr_db(x_m, y_m, z_m), self.bandwidth_hz)
    }
    fn bandwidth_many_kbps(&self, states: &[[f64; 3]], _t_s: f64, out: &mut [f64]) {
        for (states, out) in states.chunks(POSITIONS_AT_ONCE).zip(out.chunks_mut(POSITIONS_AT_ONCE)) {
            self.snr_many_db(states, out);
            for o in out.iter_mut() {
                *o = model::throughput_kbps(*o, self.bandwidth_hz);
            }
        }
    }
    fn name(&self) -> &'static str {
        "cellular"
    }
}

#[cfg(test)]
mod tests {
    use super::model::*;
    use super::*;

    /// Values computed by hand from the standards' formulas (f_c = 2 GHz, log10 2 = 0.30103).
    #[test]
    fn path_loss_matches_hand_computed_values() {
        // UMa LOS, d2D = 100 m, h_BS = 25 m, h_UT = 10 m: d3D = √(100² + 15²) = 101.119 m,
        // d'_BP = 4·24·9·2e9/c = 5764 m > d2D, so PL = 28 + 22·2.004833 + 20·0.30103 = 78.1269 dB.
        let (pl, s) = path_loss_db(CellScenario::Uma, true, 100.0, 25.0, 10.0, 2.0);
        assert!((pl - 78.1269).abs() < 1e-3 && s == 4.0, "{pl}");
        // UMa NLOS, same link: 13.54 + 39.08·2.004833 + 6.0206 − 0.6·8.5 = 92.8095 dB.
        let (pl, s) = path_loss_db(CellScenario::Uma, false, 100.0, 25.0, 10.0, 2.0);
        assert!((pl - 92.8095).abs() < 1e-3 && s == 6.0, "{pl}");
        // UMi LOS, d2D = 50 m, h_BS = 10 m, h_UT = 6 m: d3D = √(2500 + 16) = 50.1597 m,
        // PL = 32.4 + 21·1.700354 + 6.0206 = 74.1280 dB.
        let (pl, _) = path_loss_db(CellScenario::Umi, true, 50.0, 10.0, 6.0, 2.0);
        assert!((pl - 74.1280).abs() < 1e-3, "{pl}");
        // UMa-AV NLOS (36.777), d2D = 200 m, h_BS = 25 m, h_UT = 50 m: d3D = √(40000 + 625) =
        // 201.556 m; −17.5 + (46 − 7·1.69897)·2.304418 + 20·log10(83.7758) = 99.5589 dB.
        let (pl, s) = path_loss_db(CellScenario::Uma, false, 200.0, 25.0, 50.0, 2.0);
        assert!((pl - 99.5589).abs() < 1e-3 && s == 6.0, "{pl}");
        // UMa-AV LOS σ_SF = 4.64·exp(−0.33) = 3.3358 dB.
        let (_, s) = path_loss_db(CellScenario::Uma, true, 200.0, 25.0, 50.0, 2.0);
        assert!((s - 3.3358).abs() < 1e-3, "{s}");
    }

    #[test]
    fn los_probability_matches_hand_computed_values() {
        // UMi, d = 100 m: 0.18 + e^(−2.7778)·0.82 = 0.230985.
        assert!((los_probability(CellScenario::Umi, 100.0, 10.0) - 0.230985).abs() < 1e-5);
        // UMa, d = 100 m, h = 10 m: 0.18 + e^(−1.5873)·0.82 = 0.347671 (C' = 0).
        assert!((los_probability(CellScenario::Uma, 100.0, 10.0) - 0.347671).abs() < 1e-5);
        // UMa, d = 100 m, h = 18 m: C' = 0.5^1.5 = 0.353553; × (1 + 0.353553·1.25·e^(−2/3)) = 1.226900.
        assert!((los_probability(CellScenario::Uma, 100.0, 18.0) - 0.347671 * 1.226900).abs() < 1e-5);
        // UMa-AV, h = 50 m: d1 = max(781.5 − 700, 18) = 81.526 m, p1 = 3505.57 m; d = 200 m:
        // 0.407631 + e^(−0.057052)·0.592369 = 0.967150.
        assert!((los_probability(CellScenario::Uma, 200.0, 50.0) - 0.967150).abs() < 1e-5);
        assert_eq!(los_probability(CellScenario::Uma, 10.0, 8.0), 1.0);
    }

    /// The bounded decision is the exact one, for every model, altitude and distance, with u
    /// on and around the boundary.
    #[test]
    fn los_decision_with_bounds_is_the_exact_one() {
        let mut checked = 0;
        for scn in [CellScenario::Uma, CellScenario::Umi] {
            for h in [1.5, 6.0, 12.9, 13.0, 13.5, 15.0, 18.0, 22.5, 23.0, 50.0, 120.0] {
                let t = UtTerms::new(scn, h, 2.0);
                for k in 0..4000 {
                    let d = 1.0 + k as f64 * 1.25;
                    let p = los_probability_at(d, &t);
                    for u in [0.0, 0.5 * p, p * (1.0 - 1e-12), p, p * (1.0 + 1e-12), (p + 1.0) * 0.5, 0.999999, 18.0 / d, 18.0 / d * (1.0 + 1e-15)] {
                        assert_eq!(los_at(u, d, &t), u < p, "{scn:?} h {h} d {d} u {u} p {p}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 700_000);
    }

    /// The engine's Φ is non-decreasing (the thresholds of `LosShortcut` rely on it).
    #[test]
    fn normal_cdf_is_increasing() {
        let mut prev = 0.0;
        for k in 0..=1_600_000 {
            let g = -8.0 + k as f64 * 1e-5;
            let u = crate::bandwidth::normal_cdf(g);
            assert!(u >= prev, "{g}: {u} < {prev}");
            prev = u;
        }
    }

    /// Bilinear interpolation of a grid at (x, y), written out.
    fn bilinear(g: &Grid, x: f64, y: f64) -> f64 {
        let fx = (x / g.cell_m).clamp(0.0, (g.nx - 1) as f64);
        let fy = (y / g.cell_m).clamp(0.0, (g.ny - 1) as f64);
        let (i, j) = ((fx as usize).min(g.nx - 2), (fy as usize).min(g.ny - 2));
        let v = |a: usize, b: usize| f64::from(g.values[b * g.nx + a]);
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        (v(i, j) * (1.0 - tx) + v(i + 1, j) * tx) * (1.0 - ty) + (v(i, j + 1) * (1.0 - tx) + v(i + 1, j + 1) * tx) * ty
    }

    /// The straightforward evaluation: Φ, P_LOS and the path loss of every station.
    fn snr_by_the_formulas(f: &CellularField, fc_ghz: f64, x: f64, y: f64, z: f64) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for s in &f.stations {
            let d2d = distance_m(s.pos[0] - x, s.pos[1] - y);
            let u = crate::bandwidth::normal_cdf(bilinear(&s.los_g, x, y));
            let los = u < los_probability(f.scn, d2d, z);
            let (pl, sigma) = path_loss_db(f.scn, los, d2d, s.pos[2], z, fc_ghz);
            best = best.max(f.tx_power_dbm - pl - sigma * bilinear(&s.shadow, x, y) - f.noise_dbm);
        }
        best
    }

    /// The shortcuts change no value: the field's SNR equals the formulas' bit for bit, over
    /// both scenarios, near and far stations (one inside the area), every altitude class and
    /// the aerial models, positions inside the area and outside it.
    #[test]
    fn field_with_shortcuts_equals_the_formulas() {
        use crate::config::BandwidthConfig;
        let area = Area::Rectangle { width_m: 100.0, height_m: 80.0 };
        let mut checked = 0;
        for (k, (scn, stations, radius)) in [
            (CellScenario::Uma, vec![], 500.0),
            (CellScenario::Uma, vec![], 60.0),
            (CellScenario::Umi, vec![], 150.0),
            (CellScenario::Uma, vec![[50.0, 40.0, 25.0], [130.0, -20.0, 30.0], [-400.0, 300.0, 25.0]], 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            let mut cfg = BandwidthConfig::default();
            cfg.cellular.scenario = scn;
            cfg.cellular.base_stations = stations;
            cfg.cellular.placement_radius_m = radius;
            cfg.cellular.los_corr_m = 10.0;
            let mut rng = SimRng::seed_from_u64(k as u64);
            let f = CellularField::new(&cfg, &area, &mut rng);
            let zs: &[f64] = if scn == CellScenario::Umi { &[1.5, 6.0, 13.0, 14.5, 20.0, 22.5] } else { &[1.5, 6.0, 12.99, 13.01, 14.0, 15.0, 16.0, 19.0, 22.5, 22.6, 40.0, 150.0] };
            for _ in 0..20_000 {
                let (x, y) = (rng.uniform_in(-20.0, 120.0), rng.uniform_in(-20.0, 100.0));
                for &z in zs {
                    let (a, b) = (f.snr_db(x, y, z), snr_by_the_formulas(&f, cfg.cellular.carrier_ghz, x, y, z));
                    assert_eq!(a.to_bits(), b.to_bits(), "{scn:?} station set {k}: ({x}, {y}, {z}): {a} vs {b}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 800_000);
    }

    #[test]
    fn truncated_shannon_matches_36_942() {
        // SNR 0 dB: 0.4·log2 2 = 0.4 b/s/Hz over 2.5 MHz = 1000 kbit/s.
        assert!((throughput_kbps(0.0, 2.5e6) - 1000.0).abs() < 1e-9);
        // SNR 20 dB: 0.4·log2 101 = 2.6633 → capped at 2.0: 5000 kbit/s.
        assert_eq!(throughput_kbps(20.0, 2.5e6), 5000.0);
        assert_eq!(throughput_kbps(-10.5, 2.5e6), 0.0);
        // The cap without pow and log2 from 15 dB is the formula's value there and above.
        for k in 0..200 {
            let snr = 14.0 + 0.01 * k as f64;
            let se = (SHANNON_ALPHA * (1.0 + exp10(snr / 10.0)).log2()).min(SE_MAX_BPS_PER_HZ);
            assert_eq!(throughput_kbps(snr, 2.5e6), se * 2.5e6 / 1000.0, "{snr}");
        }
        // Noise over 2.5 MHz, NF 5 dB: −174 + 63.979 + 5 = −105.021 dBm.
        assert!((noise_dbm(2.5e6, 5.0, 0.0) + 105.0206).abs() < 1e-3);
    }
}
