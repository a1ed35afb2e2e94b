//! One engine step (dynamics, coverage raster, geometry, reward, metrics, plus all observations)
//! for N = 3 and N = 10 at default settings (0.1 m raster), early in a mission (the first 200
//! steps after a reset, which is not timed) and late (after 12 000 steps of a
//! lawnmower sweep, the area almost fully covered, and on from there): the cost of a step must
//! not grow with the explored area. "early" reports 200 steps per iteration (its throughput line
//! is steps/s), "late" one.
//!
//! Run: `cargo bench -p swarmcover --bench engine_step`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use swarmcover::{config::ScenarioConfig, World};

/// A scripted lawnmower: sweep east/west, drop south at the borders, climb to z_max.
fn sweep_action(world: &World, k: usize) -> [f64; 3] {
    let s = world.states()[0];
    let w = world.area().bounds().width();
    let lane = (k / 1500) % 2;
    let ax = if lane == 0 { 1.0 } else { -1.0 };
    let ay = if (s[0] < 8.0 && lane == 1) || (s[0] > w - 8.0 && lane == 0) { -1.0 } else { 0.0 };
    [ax, ay, 1.0]
}

fn world(n: usize, warm_steps: usize) -> World {
    let cfg = ScenarioConfig { n_drones: n, max_cycles: u64::MAX / 2, coverage_target: 1.0, ..Default::default() };
    let mut w = World::new(cfg).unwrap();
    w.reset(Some(1));
    for k in 0..warm_steps {
        let a = sweep_action(&w, k);
        let acts = vec![a; n];
        w.step(&acts).unwrap();
    }
    w
}

/// Steps the early benchmark times per fresh world.
const EARLY_STEPS: u64 = 200;

fn step_and_observe(w: &mut World, k: usize, n: usize, obs: &mut [f32]) -> (f64, f32) {
    let a = sweep_action(w, k);
    let acts = [a; 16];
    let r = w.step(&acts[..n]).unwrap().reward;
    w.observe_all(obs);
    (r, obs[0])
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine_step");
    for &n in &[3usize, 10] {
        // Early: one world, reset (not timed) before every batch of EARLY_STEPS steps, as an
        // environment is between episodes.
        let mut w0 = world(n, 0);
        let mut obs = vec![0f32; n * w0.obs_dim()];
        g.throughput(Throughput::Elements(EARLY_STEPS));
        g.bench_function(BenchmarkId::new(format!("N{n}"), "early"), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    w0.reset(Some(1));
                    let t = std::time::Instant::now();
                    for k in 0..EARLY_STEPS as usize {
                        black_box(step_and_observe(&mut w0, k, n, &mut obs));
                    }
                    total += t.elapsed();
                }
                total
            })
        });
        // Late: one world, warmed by 12 000 sweep steps, stepped on.
        let mut w = world(n, 12_000);
        eprintln!("N={n} late: coverage {:.3}", w.raster().covered_fraction());
        let mut k = 12_000;
        g.throughput(Throughput::Elements(1));
        g.bench_function(BenchmarkId::new(format!("N{n}"), "late"), |b| {
            b.iter(|| {
                k += 1;
                black_box(step_and_observe(&mut w, k, n, &mut obs))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
