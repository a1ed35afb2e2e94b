//! One engine step (dynamics, coverage raster, geometry, reward, metrics, plus all observations)
//! for N = 3 and N = 10 at default settings (0.1 m raster), early in a mission (just after
//! reset) and late (after 12 000 steps of a lawnmower sweep, the area almost fully covered): the cost of a
//! step must not grow with the explored area.
//!
//! Run: `cargo bench -p swarmcover --bench engine_step`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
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

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine_step");
    for &n in &[3usize, 10] {
        for &(label, warm) in &[("early", 0usize), ("late", 12_000)] {
            let mut w = world(n, warm);
            eprintln!("N={n} {label}: coverage {:.3}", w.raster().covered_fraction());
            let mut obs = vec![0f32; n * w.obs_dim()];
            let mut k = warm;
            g.bench_with_input(BenchmarkId::new(format!("N{n}"), label), &n, |b, &n| {
                b.iter(|| {
                    let a = sweep_action(&w, k);
                    let acts = [a; 16];
                    let info = w.step(&acts[..n]).unwrap().reward;
                    w.observe_all(&mut obs);
                    k += 1;
                    black_box((info, obs[0]))
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
