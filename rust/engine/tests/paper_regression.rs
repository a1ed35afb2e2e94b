//! The paper scenario stays bit-identical: the same config, seed and actions give the same
//! rewards, coverage, bandwidth, path length and observations as the engine recorded here
//! (values recorded before the scenario layer was introduced). Update a record only with a
//! change that is meant to alter the paper scenario, and say so in the commit.

use swarmcover::config::ScenarioConfig;
use swarmcover::rng::SimRng;
use swarmcover::world::World;

/// FNV-1a over 64-bit words.
fn fnv(h: &mut u64, v: u64) {
    for b in v.to_le_bytes() {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

/// (hash of per-step rewards, coverage, bandwidth; final coverage bits; path length bits;
/// hash of the last observations)
fn record(n: usize, seed: u64, steps: usize) -> (u64, u64, u64, u64) {
    let mut w = World::new(ScenarioConfig { n_drones: n, ..Default::default() }).unwrap();
    w.reset(Some(seed));
    let mut rng = SimRng::seed_from_u64(seed ^ 0x5eed);
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for t in 0..steps {
        // Mostly sweeping actions with noise, so drones hit the border and revisit cells.
        let a: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let phase = ((t / 400 + k) % 4) as f64;
                let (sx, sy) = [(1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (0.0, 1.0)][phase as usize];
                [sx + rng.uniform_in(-0.6, 0.6), sy + rng.uniform_in(-0.6, 0.6), rng.uniform_in(-1.0, 1.0)]
            })
            .collect();
        let info = w.step(&a).unwrap().clone();
        fnv(&mut h, info.reward.to_bits());
        fnv(&mut h, info.coverage_fraction.to_bits());
        fnv(&mut h, info.mean_quality.to_bits());
        for b in w.bandwidth_kbps() {
            fnv(&mut h, b.to_bits());
        }
        if info.terminated || info.truncated {
            break;
        }
    }
    let m = w.metrics();
    let mut obs = vec![0f32; n * w.obs_dim()];
    w.observe_all(&mut obs);
    let mut ho = 0xcbf2_9ce4_8422_2325u64;
    for v in &obs {
        fnv(&mut ho, v.to_bits() as u64);
    }
    (h, m.coverage.to_bits(), m.path_length_m.to_bits(), ho)
}

#[test]
fn paper_scenario_is_bit_identical_to_the_record() {
    let cases = [(3usize, 7u64, 3000usize), (10, 11, 2000)];
    let got: Vec<_> = cases.iter().map(|&(n, s, t)| record(n, s, t)).collect();
    for (c, g) in cases.iter().zip(&got) {
        println!("{c:?} => {g:#x?}");
    }
    let want: [(u64, u64, u64, u64); 2] = RECORD;
    assert_eq!(got, want);
}

/// Updated for issue 14 (best quality kept per 0.5 m quality cell): the per-step reward and
/// mean-quality hash moved; final coverage, path length and observations are unchanged (the
/// differences are measured by `benchmarks/quality_storage_error.py`, see docs/decisions.md).
const RECORD: [(u64, u64, u64, u64); 2] = [
    (0xb42b_048d_a223_38b8, 0x3fc2_f56e_ac86_0568, 0x4085_7f09_d94b_b32e, 0x2a69_1071_4cd4_0169),
    (0x99cb_31a8_5a6c_4d7a, 0x3fd0_5532_617c_1bda, 0x4099_6c60_bc31_b8fb, 0xede8_ef6d_013b_7b13),
];
