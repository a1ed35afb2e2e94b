//! One engine step (dynamics, coverage raster, geometry, reward, metrics, plus all observations)
//! for N = 3 and N = 10 at default settings (0.1 m raster), early in a mission (the first 200
//! steps after a reset, which is not timed) and late (after 12 000 steps of a
//! lawnmower sweep, the area almost fully covered, and on from there): the cost of a step must
//! not grow with the explored area. "early" reports 200 steps per iteration (its throughput line
//! is steps/s), "late" one.
//!
//! `map8/N3/early` is the same on a 100 × 100 m map with 8 keep-out zones (4 no-fly, 4
//! buildings): geofence, coverable mask and the keep-out observation blocks. After the
//! criterion groups, an interleaved comparison in this process prints the map's cost as a
//! ratio of the paper scenario's (goal: ≤ 1.3×), and the same for the paper's area under
//! `[wind]` with gusts and GPS error, and with the `cellular` field too (issue 10's goal: ≤ 1.5×),
//! and for `bandwidth.time_varying` (drift and 3 spots), a bilinear `raster` map, `comm_range_m`,
//! those three together, and every feature at once (goal: ≤ 1.5×); last, the cellular field at
//! three drones' positions at once against one at a time.
//!
//! Run: `cargo bench -p swarmcover --bench engine_step`

/// The binding's allocator, so the figures are those a Python user gets.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use swarmcover::config::{FieldKind, Interpolation, NoFlyConfig, RasterConfig, ScenarioConfig, TimeVaryingConfig, WindConfig};
use swarmcover::World;

/// A scripted lawnmower: sweep east/west, drop south at the borders, climb to z_max.
fn sweep_action(world: &World, k: usize) -> [f64; 3] {
    let s = world.states()[0];
    let w = world.area().bounds().width();
    let lane = (k / 1500) % 2;
    let ax = if lane == 0 { 1.0 } else { -1.0 };
    let ay = if (s[0] < 8.0 && lane == 1) || (s[0] > w - 8.0 && lane == 0) { -1.0 } else { 0.0 };
    [ax, ay, 1.0]
}

/// The paper scenario, or with `zones` the 8-zone map.
fn config(n: usize, zones: bool) -> ScenarioConfig {
    let mut cfg = ScenarioConfig { n_drones: n, max_cycles: u64::MAX / 2, coverage_target: 1.0, ..Default::default() };
    if zones {
        let sq = |x: f64, y: f64, s: f64| vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s]];
        cfg.no_fly = [(30.0, 60.0, f64::INFINITY), (60.0, 70.0, f64::INFINITY), (15.0, 20.0, f64::INFINITY), (75.0, 15.0, f64::INFINITY), (45.0, 35.0, 8.0), (80.0, 45.0, 11.0), (20.0, 45.0, 14.0), (50.0, 5.0, 9.0)]
            .iter()
            .map(|&(x, y, h)| NoFlyConfig { polygon: sq(x, y, 10.0), height_m: h })
            .collect();
        cfg.reward.w_geofence = 0.01;
    }
    cfg
}

fn world(n: usize, warm_steps: usize) -> World {
    world_of(config(n, false), warm_steps)
}

fn world_of(cfg: ScenarioConfig, warm_steps: usize) -> World {
    let n = cfg.n_drones;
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
    let mut wm = world_of(config(3, true), 0);
    let mut obs = vec![0f32; 3 * wm.obs_dim()];
    g.throughput(Throughput::Elements(EARLY_STEPS));
    g.bench_function(BenchmarkId::new("map8/N3", "early"), |b| {
        b.iter_custom(|iters| {
            let mut total = std::time::Duration::ZERO;
            for _ in 0..iters {
                wm.reset(Some(1));
                let t = std::time::Instant::now();
                for k in 0..EARLY_STEPS as usize {
                    black_box(step_and_observe(&mut wm, k, 3, &mut obs));
                }
                total += t.elapsed();
            }
            total
        })
    });
    g.finish();
    compare_map_to_paper();
}

/// Seconds for 2000 steps (the first 200 of the episodes of seeds 1–10) of `w`, with or without
/// the observations. Ten seeds, not one ten times: a feature that draws from the episode seed
/// (gusts) moves the drones differently in each, and one draw of them can cover 10 % more or
/// less ground in 200 steps than another, which is not the feature's cost.
fn time_early(w: &mut World, obs: &mut [f32], observe: bool) -> f64 {
    let mut total = 0.0;
    for seed in 1..=10 {
        w.reset(Some(seed));
        let t = std::time::Instant::now();
        for k in 0..EARLY_STEPS as usize {
            if observe {
                black_box(step_and_observe(w, k, 3, obs));
            } else {
                let a = sweep_action(w, k);
                black_box(w.step(&[a; 3]).unwrap().reward);
            }
        }
        total += t.elapsed().as_secs_f64();
    }
    total
}

/// Interleaved rounds in this process: the map's, then the windy area's, step (+ observe)
/// cost over the paper's.
fn compare_map_to_paper() {
    compare_to_paper("map8", config(3, true), 1.3);
    let mut windy = config(3, false);
    windy.wind = WindConfig { mean_mps: [0.3, 0.1], gust_sigma_mps: 0.2, gust_sigma_z_mps: 0.02, gust_tau_s: 3.0, gps_sigma_m: 0.3, gps_sigma_z_m: 0.1, gps_tau_s: 10.0 };
    compare_to_paper("wind+gps", windy.clone(), 1.5);
    windy.bandwidth.field = FieldKind::Cellular;
    let windy_cellular = windy.clone();
    compare_to_paper("wind+gps+cellular", windy, 1.5);
    // `[failures]` with a drone out from the first step: the pair geometry of the active drones
    // (a compacted copy) and the fleet block (the N = 3 swarm flies on with two).
    let mut failing = config(3, false);
    failing.failures.schedule = vec![swarmcover::config::FailureEvent { agent: 1, time_s: 0.0 }];
    compare_to_paper("failures", failing, 1.5);
    // Issue 10 items 4 and 5: the drift and spots, a measured map, the communication range,
    // and all three on the paper's area.
    let mut drift = config(3, false);
    drift.bandwidth.time_varying = TimeVaryingConfig { amplitude_kbps: 800.0, tau_s: 30.0, period_s: 1.0, n_spots: 3, ..Default::default() };
    compare_to_paper("time_varying", drift.clone(), 1.5);
    let mut raster = config(3, false);
    raster.bandwidth.field = FieldKind::Raster;
    raster.bandwidth.raster = RasterConfig { cell_m: 5.0, nx: 21, ny: 21, interpolation: Interpolation::Bilinear, values_kbps: (0..441).map(|k| 500.0 + 10.0 * k as f64).collect(), ..Default::default() };
    compare_to_paper("raster(bilinear)", raster.clone(), 1.5);
    let mut ranged = config(3, false);
    ranged.comm_range_m = Some(30.0);
    compare_to_paper("comm_range", ranged, 1.5);
    raster.bandwidth.time_varying = drift.bandwidth.time_varying.clone();
    raster.comm_range_m = Some(30.0);
    compare_to_paper("time_varying+raster+comm_range", raster, 1.5);
    // Every feature at once: wind and GPS error, the cellular field drifting in time, a drone
    // failing 10 s in, batteries and the communication range.
    let mut all = windy_cellular;
    all.bandwidth.time_varying = drift.bandwidth.time_varying.clone();
    all.failures.schedule = vec![swarmcover::config::FailureEvent { agent: 2, time_s: 10.0 }];
    all.battery.capacity_wh = 50.0;
    all.comm_range_m = Some(30.0);
    compare_to_paper("all features", all, 1.5);
    compare_field_batches();
}

/// The cellular field at the positions of three drones one at a time (`bandwidth_kbps`) against
/// all three at once (`bandwidth_many_kbps`, which the step uses), in interleaved rounds.
fn compare_field_batches() {
    let mut cfg = config(3, false);
    cfg.bandwidth.field = FieldKind::Cellular;
    let w = world_of(cfg, 0);
    let f = w.field();
    let at = |k: usize, d: usize| [5.0 + ((k * 7 + 31 * d) % 900) as f64 * 0.1, 5.0 + ((k * 3 + 17 * d) % 900) as f64 * 0.1, 6.0 + ((k + 3 * d) % 90) as f64 * 0.1];
    let rounds = 15;
    let mut ratios = Vec::with_capacity(rounds);
    let mut out = [0.0; 3];
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        for k in 0..20_000 {
            for d in 0..3 {
                let p = at(k, d);
                black_box(f.bandwidth_kbps(p[0], p[1], p[2], 0.0));
            }
        }
        let single = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        for k in 0..20_000 {
            f.bandwidth_many_kbps(&[at(k, 0), at(k, 1), at(k, 2)], 0.0, &mut out);
            black_box(out);
        }
        ratios.push(t.elapsed().as_secs_f64() / single);
    }
    ratios.sort_by(f64::total_cmp);
    eprintln!("cellular field, 3 positions at once / one at a time: median ratio {:.3} ({rounds} interleaved rounds)", ratios[rounds / 2]);
}

fn compare_to_paper(name: &str, cfg: ScenarioConfig, goal: f64) {
    let (mut paper, mut other) = (world_of(config(3, false), 0), world_of(cfg, 0));
    let (mut op, mut oo) = (vec![0f32; 3 * paper.obs_dim()], vec![0f32; 3 * other.obs_dim()]);
    for (observe, what) in [(false, "step"), (true, "step + observe")] {
        let mut ratios: Vec<f64> = (0..15).map(|_| time_early(&mut other, &mut oo, observe) / time_early(&mut paper, &mut op, observe)).collect();
        ratios.sort_by(f64::total_cmp);
        eprintln!("{name} / paper, N = 3, early {what}: median ratio {:.3} (15 interleaved rounds; goal for the step <= {goal})", ratios[7]);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
