//! The one random number generator of an environment. Every random draw of the engine goes
//! through a [`SimRng`] owned by the world and passed down by reference; nothing random lives
//! outside it, so a seed fixes the whole trajectory (bit for bit, across processes).

use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ChaCha8 with helpers for the distributions the engine needs.
#[derive(Clone, Debug)]
pub struct SimRng(ChaCha8Rng);

impl SimRng {
    pub fn seed_from_u64(seed: u64) -> SimRng {
        SimRng(ChaCha8Rng::seed_from_u64(seed))
    }
    /// The generator's whole state: key, stream and word position (for snapshots).
    pub(crate) fn parts(&self) -> ([u8; 32], u64, u128) {
        (self.0.get_seed(), self.0.get_stream(), self.0.get_word_pos())
    }
    /// How many 32-bit words of its stream the generator has read.
    pub(crate) fn word_pos(&self) -> u128 {
        self.0.get_word_pos()
    }
    /// The generator at a state from [`SimRng::parts`]: it continues the same stream.
    pub(crate) fn from_parts(seed: [u8; 32], stream: u64, word_pos: u128) -> SimRng {
        let mut r = ChaCha8Rng::from_seed(seed);
        r.set_stream(stream);
        r.set_word_pos(word_pos);
        SimRng(r)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform on [lo, hi).
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal (Box–Muller; one draw per call, deterministic).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The key of the episode-seed stream that starts at a reset with seed `base` (SplitMix64
/// finaliser, so the streams of neighbouring bases are unrelated).
pub fn stream_seed(base: u64) -> u64 {
    let mut z = base.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The one rule for episode seeds, shared by the single env and the batch (issue 13): episode
/// `index` of the stream started by a reset with seed `base`. Episode 0 is `base` itself (the
/// seeded reset); episode k ≥ 1 (the k-th unseeded reset or auto-reset after it) is the k-th
/// 64-bit draw of a ChaCha8 stream keyed by [`stream_seed`]`(base)`, shifted below 2^63 so it
/// round-trips through signed 64-bit integers. Pure and O(1) (the stream is seeked, not run).
///
/// ```
/// use swarmcover::rng::episode_seed;
/// assert_eq!(episode_seed(7, 0), 7);
/// assert!(episode_seed(7, 1) < 1 << 63 && episode_seed(7, 1) != episode_seed(7, 2));
/// ```
pub fn episode_seed(base: u64, index: u64) -> u64 {
    if index == 0 {
        return base;
    }
    let mut r = ChaCha8Rng::seed_from_u64(stream_seed(base));
    // One u64 draw is two 32-bit words of the stream.
    r.set_word_pos(2 * (u128::from(index) - 1));
    r.next_u64() >> 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeking equals running the stream: the k-th sequential draw is episode k.
    #[test]
    fn episode_seed_equals_the_sequential_stream() {
        for base in [0u64, 1, 7, u64::MAX] {
            let mut s = SimRng::seed_from_u64(stream_seed(base));
            assert_eq!(episode_seed(base, 0), base);
            for k in 1..300 {
                assert_eq!(episode_seed(base, k), s.next_u64() >> 1, "base {base} episode {k}");
            }
        }
        assert!(episode_seed(3, u64::MAX) < 1 << 63);
    }
}
