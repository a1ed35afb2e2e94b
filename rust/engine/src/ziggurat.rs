//! Standard normal draws by the ziggurat method (G. Marsaglia and W. W. Tsang, "The Ziggurat
//! Method for Generating Random Variables", J. Stat. Softw. 5(8), 2000), 128 layers.
//!
//! The density f(x) = exp(−x²/2) (unnormalised) of |x| is covered by 128 horizontal layers of
//! equal area V: layer i ≥ 1 is the box [0, x_i] × [f(x_i), f(x_{i+1})], with x_1 = R the start
//! of the tail and x_128 = 0; layer 0 is the box [0, R] × [0, f(R)] plus the tail beyond R,
//! drawn as a box of width x_0 = V / f(R). A draw picks a layer and x = u·x_i from one 64-bit
//! word; x < x_{i+1} lies under the curve (98.8 % of draws: one word, no libm call). Otherwise
//! it lies in the layer's wedge, accepted when a uniform height falls under f(x), or in the
//! tail, drawn by Marsaglia's (1964) exponential rejection. The sign comes from the same word.
//! Exact in law; about a tenth of the cost of a Box–Muller draw (a log, a square root and a
//! sine-cosine pair per two draws).

use crate::rng::SimRng;
use std::sync::OnceLock;

/// Layers.
const LAYERS: usize = 128;
/// Start of the tail, R, and the area of each layer, V, for 128 layers (Marsaglia and Tsang's
/// `dn` and `vn`).
const R: f64 = 3.442619855899;
const V: f64 = 9.91256303526217e-3;

/// Layer edges x_0 … x_128 and f at them.
struct Tables {
    x: [f64; LAYERS + 1],
    f: [f64; LAYERS + 1],
}

fn density(x: f64) -> f64 {
    (-0.5 * x * x).exp()
}

/// The edges from the recursion f(x_{i+1}) = f(x_i) + V / x_i (every layer has area V).
fn build() -> Tables {
    let mut x = [0.0; LAYERS + 1];
    x[0] = V / density(R);
    x[1] = R;
    for i in 2..LAYERS {
        x[i] = (-2.0 * (density(x[i - 1]) + V / x[i - 1]).ln()).sqrt();
    }
    x[LAYERS] = 0.0;
    let mut f = [0.0; LAYERS + 1];
    for i in 0..=LAYERS {
        f[i] = density(x[i]);
    }
    Tables { x, f }
}

fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(build)
}

/// One standard normal draw from `rng` (a varying number of words: one in 98.8 % of draws).
pub fn normal(rng: &mut SimRng) -> f64 {
    let t = tables();
    loop {
        let bits = rng.next_u64();
        let i = (bits & 0x7F) as usize;
        let sign = if bits & 0x80 != 0 { -1.0 } else { 1.0 };
        let u = (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let x = u * t.x[i];
        if x < t.x[i + 1] {
            return sign * x;
        }
        if i == 0 {
            return sign * tail(rng);
        }
        if t.f[i] + rng.uniform() * (t.f[i + 1] - t.f[i]) < density(x) {
            return sign * x;
        }
    }
}

/// |x| conditioned on |x| > R: R + a with a ~ Exp(R), accepted with probability exp(−a²/2).
fn tail(rng: &mut SimRng) -> f64 {
    loop {
        let a = -(1.0 - rng.uniform()).ln() / R;
        let b = -(1.0 - rng.uniform()).ln();
        if 2.0 * b > a * a {
            return R + a;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recursion closes: the top layer reaches f = 1 at x = 0 with area V (to 1e-9 of f).
    #[test]
    fn layers_close_at_the_mode() {
        let t = tables();
        let top = t.f[LAYERS - 1] + V / t.x[LAYERS - 1];
        assert!((top - 1.0).abs() < 1e-9, "{top}");
        assert!(t.x.windows(2).all(|w| w[0] > w[1]), "edges decrease");
        // Every layer has area V.
        for i in 1..LAYERS {
            let area = t.x[i] * (t.f[i + 1] - t.f[i]);
            assert!((area / V - 1.0).abs() < 1e-6, "layer {i}: {area}");
        }
    }

    /// Standard normal Φ for the tests (Abramowitz–Stegun 26.2.17 precision is enough here).
    fn phi(x: f64) -> f64 {
        crate::bandwidth::normal_cdf(x)
    }

    /// Moments and the Kolmogorov distance to Φ over 10⁶ draws, the tail included.
    #[test]
    fn draws_are_standard_normal() {
        let mut rng = SimRng::seed_from_u64(9);
        let n = 1_000_000;
        let mut v: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 0.005, "{mean}");
        assert!((var - 1.0).abs() < 0.005, "{var}");
        assert!((kurt - 3.0).abs() < 0.03, "{kurt}");
        let beyond = v.iter().filter(|x| x.abs() > R).count() as f64 / n as f64;
        let expected = 2.0 * (1.0 - phi(R));
        assert!((beyond / expected - 1.0).abs() < 0.15, "{beyond} vs {expected}");
        v.sort_by(f64::total_cmp);
        let ks = v.iter().enumerate().map(|(k, &x)| (phi(x) - (k as f64 + 0.5) / n as f64).abs()).fold(0.0, f64::max);
        // 1.63/√n is the 1 % critical value; Φ's approximation adds < 1e-6.
        assert!(ks < 1.63 / (n as f64).sqrt(), "{ks}");
    }

    #[test]
    fn same_stream_same_draws() {
        let (mut a, mut b) = (SimRng::seed_from_u64(3), SimRng::seed_from_u64(3));
        for _ in 0..10_000 {
            assert_eq!(normal(&mut a).to_bits(), normal(&mut b).to_bits());
        }
    }
}
