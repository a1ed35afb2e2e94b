//! Wind and GPS error (`[wind]`), on when the section is not all zeros.
//!
//! **Wind.** The air's velocity w_i(k) is added to drone i's commanded velocity in (3):
//! s_i(k+1) = s_i(k) + T_s·(u_i(k) + w_i(k)), then the altitude limits (4) and the geofence as
//! usual (the input bounds (6) hold for u, not for the drone's ground speed). w_i = (w̄_x, w̄_y, 0)
//! plus a gust g_i, one Ornstein–Uhlenbeck process per drone and axis with stationary standard
//! deviation σ and correlation time τ, sampled exactly at the step:
//!
//! g(k+1) = a·g(k) + σ·√(1 − a²)·ξ(k),  a = exp(−T_s/τ),  ξ ~ N(0, 1),
//!
//! started from its stationary law N(0, σ²) at reset (Uhlenbeck & Ornstein 1930; the exact
//! discretisation e.g. Gillespie, Phys. Rev. E 54, 2084 (1996), eq. 1.3). Gusts are independent
//! between drones: at the swarm's spacing (≥ 4 m) and τ of a few seconds, turbulence seen by
//! two drones decorrelates fast.
//!
//! **GPS error.** Observations (every position-derived block) and the reference controller see
//! measured positions ŝ_i = s_i + e_i, with e_i a first-order Gauss–Markov process of the same
//! form (σ_gps, τ_gps; τ_gps = 0 draws it afresh every step). Coverage, the footprint overlap
//! and every metric use the true positions.
//!
//! **Randomness.** At reset the rule draws a 32-byte key from the episode's RNG and runs its own
//! ChaCha8 stream of that key (the initial values from another stream), turned into normals by
//! the ziggurat method ([`crate::ziggurat`]: one word per draw but for 1.2 % of them), so the
//! whole process is fixed by the episode seed and a snapshot needs only the current gusts and
//! errors and the stream's word position ([`Rules::episode_state_len`]).

use crate::config::{finite, non_negative, ScenarioConfig, WindConfig};
use crate::error::{Error, Result};
use crate::rng::SimRng;
use crate::scenario::Rules;
use crate::sim::Sim;
use crate::ziggurat;

/// Largest mean wind and gust standard deviation, m/s (a hurricane is 33 m/s).
pub const MAX_WIND_MPS: f64 = 50.0;
/// Largest GPS standard deviation, metres.
pub const MAX_GPS_SIGMA_M: f64 = 100.0;
/// Largest correlation time, seconds (one day).
pub const MAX_TAU_S: f64 = 86_400.0;

/// Checks the `[wind]` section; errors name the field.
pub fn validate(w: &WindConfig) -> Result<()> {
    for (i, v) in w.mean_mps.iter().enumerate() {
        finite(&format!("wind.mean_mps[{i}]"), *v)?;
        if v.abs() > MAX_WIND_MPS {
            return Err(Error::config(format!("wind.mean_mps[{i}]"), format!("must lie in [-{MAX_WIND_MPS}, {MAX_WIND_MPS}] m/s, got {v}")));
        }
    }
    for (f, v, hi) in [
        ("wind.gust_sigma_mps", w.gust_sigma_mps, MAX_WIND_MPS),
        ("wind.gust_sigma_z_mps", w.gust_sigma_z_mps, MAX_WIND_MPS),
        ("wind.gps_sigma_m", w.gps_sigma_m, MAX_GPS_SIGMA_M),
        ("wind.gps_sigma_z_m", w.gps_sigma_z_m, MAX_GPS_SIGMA_M),
        ("wind.gps_tau_s", w.gps_tau_s, MAX_TAU_S),
        ("wind.gust_tau_s", w.gust_tau_s, MAX_TAU_S),
    ] {
        non_negative(f, v)?;
        if v > hi {
            return Err(Error::config(f, format!("must be at most {hi}, got {v}")));
        }
    }
    if (w.gust_sigma_mps > 0.0 || w.gust_sigma_z_mps > 0.0) && w.gust_tau_s <= 0.0 {
        return Err(Error::config("wind.gust_tau_s", "must be > 0 when gusts are on (gust_sigma_mps or gust_sigma_z_mps > 0)"));
    }
    Ok(())
}

/// Whether a config gets the wind rule.
pub fn enabled(cfg: &ScenarioConfig) -> bool {
    !cfg.wind.is_off()
}

/// One exactly sampled Ornstein–Uhlenbeck (Gauss–Markov) process per drone and axis.
#[derive(Clone, Debug)]
struct Ou {
    /// a = exp(−T_s/τ) (0 for white noise).
    a: f64,
    /// Stationary standard deviation per axis.
    sigma: [f64; 3],
    /// σ·√(1 − a²) per axis.
    b: [f64; 3],
    value: Vec<[f64; 3]>,
}

impl Ou {
    fn new(sigma: [f64; 3], tau_s: f64, dt_s: f64, n: usize) -> Ou {
        let a = if tau_s > 0.0 { (-dt_s / tau_s).exp() } else { 0.0 };
        let c = (1.0 - a * a).sqrt();
        Ou { a, sigma, b: [sigma[0] * c, sigma[1] * c, sigma[2] * c], value: vec![[0.0; 3]; n] }
    }

    fn on(&self) -> bool {
        self.sigma != [0.0; 3]
    }

    /// Draws every value from the stationary law N(0, σ²).
    fn start(&mut self, rng: &mut SimRng) {
        for v in &mut self.value {
            for (x, s) in v.iter_mut().zip(self.sigma) {
                *x = s * ziggurat::normal(rng);
            }
        }
    }

    /// One step of the exact recursion (ziggurat normals, drone by drone and axis by axis).
    fn advance(&mut self, rng: &mut SimRng) {
        for v in &mut self.value {
            for (x, b) in v.iter_mut().zip(self.b) {
                *x = self.a * *x + b * ziggurat::normal(rng);
            }
        }
    }
}

/// The wind rule.
#[derive(Debug)]
pub struct WindRules {
    mean_mps: [f64; 3],
    key: [u8; 32],
    /// The episode's draws (stream 0 of `key`).
    rng: SimRng,
    gust: Ou,
    gps: Ou,
}

impl WindRules {
    pub fn new(cfg: &ScenarioConfig) -> WindRules {
        let (w, n, dt) = (&cfg.wind, cfg.n_drones, cfg.dt_s);
        WindRules {
            mean_mps: [w.mean_mps[0], w.mean_mps[1], 0.0],
            key: [0; 32],
            rng: SimRng::seed_from_u64(0),
            gust: Ou::new([w.gust_sigma_mps, w.gust_sigma_mps, w.gust_sigma_z_mps], w.gust_tau_s, dt, n),
            gps: Ou::new([w.gps_sigma_m, w.gps_sigma_m, w.gps_sigma_z_m], w.gps_tau_s, dt, n),
        }
    }

    /// The generator of stream `stream` of this episode's key.
    fn stream(&self, stream: u64) -> SimRng {
        SimRng::from_parts(self.key, stream, 0)
    }
}

impl Rules for WindRules {
    fn name(&self) -> &'static str {
        "wind"
    }

    fn on_reset(&mut self, sim: &mut Sim) {
        for chunk in self.key.chunks_mut(8) {
            chunk.copy_from_slice(&sim.rng.next_u64().to_le_bytes());
        }
        let mut r = self.stream(u64::MAX);
        self.gust.start(&mut r);
        self.gps.start(&mut r);
        self.rng = self.stream(0);
    }

    fn air_velocity(&mut self, _sim: &Sim, out: &mut [[f64; 3]]) -> bool {
        if self.mean_mps == [0.0; 3] && !self.gust.on() {
            return false;
        }
        for (o, g) in out.iter_mut().zip(&self.gust.value) {
            for a in 0..3 {
                o[a] += self.mean_mps[a] + g[a];
            }
        }
        if self.gust.on() {
            self.gust.advance(&mut self.rng);
        }
        true
    }

    fn on_step(&mut self, _sim: &Sim, _step: &crate::sim::Advance) {
        if self.gps.on() {
            self.gps.advance(&mut self.rng);
        }
    }

    fn measure(&self, measured: &mut [[f64; 3]]) {
        if !self.gps.on() {
            return;
        }
        for (m, e) in measured.iter_mut().zip(&self.gps.value) {
            for a in 0..3 {
                m[a] += e[a];
            }
        }
    }

    fn episode_state_len(&self) -> usize {
        3 * (self.gust.value.len() + self.gps.value.len()) + 1
    }

    /// The gusts, the GPS errors, then the stream's word position (exact in an f64 below 2^53
    /// words: far beyond any episode).
    fn save_episode_state(&self, out: &mut Vec<f64>) {
        out.extend(self.gust.value.iter().chain(&self.gps.value).flatten());
        out.push(self.rng.parts().2 as f64);
    }

    fn load_episode_state(&mut self, v: &[f64]) {
        let (values, pos) = v.split_at(v.len() - 1);
        self.rng = SimRng::from_parts(self.key, 0, pos[0] as u128);
        let n = self.gust.value.len();
        for (k, x) in values.chunks_exact(3).enumerate() {
            let dst = if k < n { &mut self.gust.value[k] } else { &mut self.gps.value[k - n] };
            dst.copy_from_slice(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;

    fn windy(mean: [f64; 2], gust: f64, gps: f64) -> ScenarioConfig {
        let mut c = ScenarioConfig::default();
        c.wind = WindConfig { mean_mps: mean, gust_sigma_mps: gust, gust_sigma_z_mps: 0.5 * gust, gust_tau_s: 2.0, gps_sigma_m: gps, gps_sigma_z_m: 0.5 * gps, gps_tau_s: 5.0 };
        c
    }

    #[test]
    fn mean_wind_is_added_to_the_commanded_velocity() {
        let mut w = World::new(windy([0.5, -0.2], 0.0, 0.0)).unwrap();
        w.reset(Some(1));
        let s0 = w.states()[1];
        w.step(&[[0.5, 0.0, 0.0]; 3]).unwrap();
        let s1 = w.states()[1];
        // u_x = 0.5 · 1.0 m/s (follower), plus 0.5 m/s of wind, for 0.1 s.
        assert!((s1[0] - s0[0] - 0.1).abs() < 1e-12, "{s0:?} {s1:?}");
        assert!((s1[1] - s0[1] + 0.02).abs() < 1e-12);
        assert_eq!(s1[2], s0[2]);
    }

    #[test]
    fn gusts_have_the_configured_statistics() {
        let c = windy([0.0, 0.0], 1.5, 0.0);
        let mut ou = Ou::new([1.5, 1.5, 0.75], 2.0, 0.1, 1);
        let mut r = SimRng::seed_from_u64(5);
        ou.start(&mut r);
        let (mut s2, mut lag, mut prev, n) = (0.0, 0.0, ou.value[0][0], 400_000);
        for _ in 0..n {
            ou.advance(&mut r);
            let x = ou.value[0][0];
            s2 += x * x;
            lag += x * prev;
            prev = x;
        }
        let var = s2 / n as f64;
        // Stationary variance σ² and lag-one correlation exp(−T_s/τ).
        assert!((var.sqrt() - 1.5).abs() < 0.05, "{}", var.sqrt());
        assert!((lag / s2 - (-0.1f64 / 2.0).exp()).abs() < 0.01, "{}", lag / s2);
        validate(&c.wind).unwrap();
    }

    #[test]
    fn gps_error_moves_observations_not_the_truth() {
        let calm = ScenarioConfig::default();
        let mut a = World::new(calm).unwrap();
        let mut b = World::new(windy([0.0, 0.0], 0.0, 2.0)).unwrap();
        a.reset(Some(3));
        b.reset(Some(3));
        for _ in 0..20 {
            a.step(&[[0.3, -0.2, 0.5]; 3]).unwrap();
            b.step(&[[0.3, -0.2, 0.5]; 3]).unwrap();
        }
        assert_eq!(a.states(), b.states(), "GPS error does not move the drones");
        assert_eq!(a.raster().covered_fraction(), b.raster().covered_fraction());
        assert_eq!(a.measured_states(), a.states());
        let err: f64 = b.measured_states().iter().zip(b.states()).map(|(m, s)| (m[0] - s[0]).abs()).sum();
        assert!(err > 0.1, "{err}");
        let (mut oa, mut ob) = (vec![0f32; 3 * a.obs_dim()], vec![0f32; 3 * b.obs_dim()]);
        a.observe_all(&mut oa);
        b.observe_all(&mut ob);
        assert_ne!(oa, ob);
    }

    #[test]
    fn same_seed_same_wind_other_seed_differs() {
        let run = |seed| {
            let mut w = World::new(windy([2.0, 1.0], 1.0, 1.0)).unwrap();
            w.reset(Some(seed));
            for _ in 0..100 {
                w.step(&[[0.0; 3]; 3]).unwrap();
            }
            (w.states().to_vec(), w.measured_states().to_vec())
        };
        assert_eq!(run(4), run(4));
        assert_ne!(run(4).0, run(5).0);
    }

    #[test]
    fn a_snapshot_continues_the_gusts_and_errors_bit_for_bit() {
        let cfg = windy([1.0, -2.0], 1.0, 0.5);
        let a: Vec<[f64; 3]> = (0..3).map(|k| [0.2 * k as f64, -0.4, 0.3]).collect();
        let mut w = World::new(cfg.clone()).unwrap();
        w.reset(Some(8));
        for _ in 0..40 {
            w.step(&a).unwrap();
        }
        let blob = w.snapshot(b"");
        let mut copy = World::new(cfg).unwrap();
        copy.restore(&blob).unwrap();
        assert_eq!(copy.measured_states(), w.measured_states());
        for _ in 0..60 {
            w.step(&a).unwrap();
            copy.step(&a).unwrap();
        }
        assert_eq!(copy.states(), w.states());
        assert_eq!(copy.measured_states(), w.measured_states());
    }

    #[test]
    fn bad_fields_are_named() {
        let field = |json: &str| match ScenarioConfig::from_json_str(json) {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{json}: {other:?}"),
        };
        assert_eq!(field(r#"{"wind": {"mean_mps": [60, 0]}}"#), "wind.mean_mps[0]");
        assert_eq!(field(r#"{"wind": {"gust_sigma_mps": -1}}"#), "wind.gust_sigma_mps");
        assert_eq!(field(r#"{"wind": {"gust_sigma_mps": 1}}"#), "wind.gust_tau_s");
        assert_eq!(field(r#"{"wind": {"gps_sigma_m": 1e9}}"#), "wind.gps_sigma_m");
        let e = ScenarioConfig::from_json_str(r#"{"wind": {"speed": 3}}"#).unwrap_err().to_string();
        assert!(e.contains("wind") && e.contains("speed"), "{e}");
    }
}
