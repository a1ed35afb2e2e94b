//! `cargo bench -p swarmcover --bench batch_step`: one `BatchWorld::step` of M environments with
//! N = 3 drones (random actions, auto-reset), on 1 and 2 threads, at a 0.5 m raster cell and, for
//! M = 64, at the default 0.1 m (`cell0.1`; 6 MB of raster per environment, so this one measures
//! memory traffic). Throughput is reported in agent-steps (M·N per call).
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use swarmcover::batch::{BatchWorld, StepBuffers};
use swarmcover::config::{CoverageConfig, ScenarioConfig};
use swarmcover::rng::SimRng;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch_step");
    for &(m, cell_m) in &[(64usize, 0.5), (256, 0.5), (64, 0.1)] {
        for &threads in &[1usize, 2] {
            let cfg = ScenarioConfig { n_drones: 3, max_cycles: 2000, coverage: CoverageConfig { cell_m, map_cell_m: 1.0 }, ..Default::default() };
            let mut b = BatchWorld::new(cfg, m, threads).unwrap();
            let (n, d) = (b.n_drones(), b.obs_dim());
            let mut obs = vec![0f32; m * n * d];
            let mut tobs = vec![0f32; m * n * d];
            let (mut rew, mut term, mut trunc, mut cov) = (vec![0f32; m], vec![0u8; m], vec![0u8; m], vec![0f32; m]);
            let mut agent_rew = vec![0f32; m * n];
            b.reset(Some(0), &mut obs).unwrap();
            let mut rng = SimRng::seed_from_u64(1);
            let actions: Vec<Vec<f32>> = (0..64).map(|_| (0..m * n * 3).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect()).collect();
            let mut i = 0;
            g.throughput(Throughput::Elements((m * n) as u64));
            g.bench_function(BenchmarkId::new(format!("M{m}_N3_cell{cell_m}"), format!("threads{threads}")), |bch| {
                bch.iter(|| {
                    i = (i + 1) % actions.len();
                    b.step(&actions[i], StepBuffers { obs: &mut obs, reward: &mut rew, agent_reward: &mut agent_rew, terminated: &mut term, truncated: &mut trunc, terminal_obs: &mut tobs, coverage: &mut cov }).unwrap();
                })
            });
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
