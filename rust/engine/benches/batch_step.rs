//! `cargo bench -p swarmcover --bench batch_step`: one `BatchWorld::step` of M environments with
//! N = 3 drones (random actions, auto-reset), on 1 and 2 threads, at a 0.5 m raster cell and, for
//! M = 64, at the default 0.1 m (`cell0.1`; 6 MB of raster per environment, so this one measures
//! memory traffic). Throughput is reported in agent-steps (M·N per call).
//!
//! After the criterion groups, the default config (0.1 m raster, N = 3, one thread) at M = 64 and
//! M = 1024 prints ns per agent-step (best of five rounds of 60 steps) and the memory per
//! environment: the resident-set growth of a fresh process from building, resetting and stepping
//! the batch (pages the raster never touches are not resident) and the engine's own estimate.
//!
//! `cargo bench -p swarmcover --features phase-switches --bench batch_step -- --phases` prints
//! instead where a step's time goes: each phase left out in turn, timed against the full step
//! (see `phase_table`).
//!
//! `cargo bench -p swarmcover --bench batch_step -- --thread-scaling` prints whether the batch's
//! pool or the cores limit a step on two threads (see `thread_scaling`).

/// The binding's allocator, so the figures are those a Python user gets.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use swarmcover::batch::{BatchWorld, StepOutputs};
use swarmcover::config::{CoverageConfig, ScenarioConfig};
use swarmcover::rng::SimRng;

/// A reset batch with its outputs and a pool of random actions.
struct Run {
    b: BatchWorld,
    out: StepOutputs,
    actions: Vec<Vec<f32>>,
    i: usize,
}

impl Run {
    fn new(cfg: ScenarioConfig, m: usize, threads: usize) -> Run {
        let mut b = BatchWorld::new(cfg, m, threads).unwrap();
        let mut out = StepOutputs::new(&b);
        b.reset(Some(0), &mut out.obs).unwrap();
        let mut rng = SimRng::seed_from_u64(1);
        let actions = (0..16).map(|_| (0..m * b.n_drones() * 3).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect()).collect();
        Run { b, out, actions, i: 0 }
    }

    /// Back to the state `new` left: the same seed, the first action.
    #[cfg_attr(not(feature = "phase-switches"), allow(dead_code))]
    fn reset(&mut self) {
        self.b.reset(Some(0), &mut self.out.obs).unwrap();
        self.i = 0;
    }

    fn step(&mut self) {
        self.i = (self.i + 1) % self.actions.len();
        self.b.step(&self.actions[self.i], self.out.buffers()).unwrap();
    }

    /// Seconds `steps` steps take.
    fn timed(&mut self, steps: usize) -> f64 {
        let t0 = std::time::Instant::now();
        (0..steps).for_each(|_| self.step());
        t0.elapsed().as_secs_f64()
    }

    /// Agent-steps in `steps` steps of this batch.
    fn agent_steps(&self, steps: usize) -> f64 {
        (steps * self.b.num_envs() * self.b.n_drones()) as f64
    }
}

/// `K` ways of stepping, each given its turn of `block` steps in order (`turn(k, block)`
/// returns the seconds way `k` took), until every way has run `seconds`: so the host's drift
/// hits all of them alike. Returns each way's seconds and the steps each ran.
fn in_turns<const K: usize>(seconds: f64, block: usize, mut turn: impl FnMut(usize, usize) -> f64) -> ([f64; K], usize) {
    let (mut t, mut steps) = ([0f64; K], 0);
    while t.iter().copied().fold(f64::INFINITY, f64::min) < seconds {
        for (k, tk) in t.iter_mut().enumerate() {
            *tk += turn(k, block);
        }
        steps += block;
    }
    (t, steps)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch_step");
    for &(m, cell_m) in &[(64usize, 0.5), (256, 0.5), (64, 0.1)] {
        for &threads in &[1usize, 2] {
            let cfg = ScenarioConfig { n_drones: 3, max_cycles: 2000, coverage: CoverageConfig { cell_m, map_cell_m: 1.0 }, ..Default::default() };
            let mut run = Run::new(cfg, m, threads);
            g.throughput(Throughput::Elements((m * 3) as u64));
            g.bench_function(BenchmarkId::new(format!("M{m}_N3_cell{cell_m}"), format!("threads{threads}")), |bch| bch.iter(|| run.step()));
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
/// Resident set of this process, bytes (Linux `/proc/self/statm`; 0 elsewhere).
fn rss_bytes() -> f64 {
    let pages = std::fs::read_to_string("/proc/self/statm").ok().and_then(|t| t.split_whitespace().nth(1)?.parse::<f64>().ok());
    pages.unwrap_or(0.0) * 4096.0
}

/// ns per agent-step and memory per env of the default config at M envs, one thread.
fn default_config_figures(m: usize) {
    let cfg = ScenarioConfig { n_drones: 3, ..Default::default() };
    let before = rss_bytes();
    let mut run = Run::new(cfg.clone(), m, 1);
    let d = run.b.obs_dim();
    let mut best = f64::INFINITY;
    for round in 0..6 {
        let ns = run.timed(60) * 1e9 / run.agent_steps(60);
        if round > 0 {
            best = best.min(ns); // round 0 warms up
        }
    }
    let rss = (rss_bytes() - before) / m as f64;
    let est = swarmcover::batch::estimated_batch_bytes(&cfg, m, d) / m as f64;
    println!("default config M={m:<5} N=3 threads=1: {best:>7.0} ns per agent-step; memory per env {:.2} MB resident, {:.2} MB estimated", rss / 1e6, est / 1e6);
}

/// `-- --phases` (`--phases-quick`: two short rows, as the test command runs it): each variant
/// leaves phases out of every step ([`swarmcover::phases`]) and is timed interleaved with the
/// full step of a second batch with the same seed and actions, so the host's drift hits both.
/// Default config, N = 3, random actions, both batches warmed up for 10 steps after a reset.
#[cfg(feature = "phase-switches")]
fn phase_table(quick: bool) {
    use swarmcover::phases::{set, Skip};
    let stripped = Skip::OBSERVATION | Skip::FOOTPRINT_UPDATE;
    let variants = [
        ("nothing (the harness's noise)", Skip::NONE),
        ("no observation", Skip::OBSERVATION),
        ("no observation, no footprint update", stripped),
        ("  the same without the step prefetch", stripped | Skip::STEP_PREFETCH),
        ("  the same without the field prefetch", stripped | Skip::FIELD_PREFETCH),
        ("no prefetch at all", Skip::STEP_PREFETCH | Skip::FIELD_PREFETCH),
    ];
    let rows: &[(usize, usize)] = if quick { &[(64, 1), (1024, 1)] } else { &[(64, 1), (1024, 1), (1024, 2), (4096, 2)] };
    let seconds = if quick { 0.1 } else { 2.0 };
    println!("# phases: ns per agent-step, the variant interleaved with the full step (default config, N = 3)");
    println!("{:>5} {:>7}  {:<40} {:>9} {:>10} {:>8}", "M", "threads", "left out", "full", "variant", "ratio");
    for &(m, threads) in rows {
        let cfg = ScenarioConfig { n_drones: 3, ..Default::default() };
        let (mut full, mut part) = (Run::new(cfg.clone(), m, threads), Run::new(cfg, m, threads));
        for (name, skip) in variants {
            let (t_full, t_part) = interleaved(&mut full, &mut part, skip, seconds);
            if skip == Skip::NONE {
                assert!(full.out.obs == part.out.obs && full.out.reward == part.out.reward && full.out.coverage == part.out.coverage, "the two batches of M = {m} drifted apart with nothing left out");
            }
            println!("{m:>5} {threads:>7}  {name:<40} {t_full:>9.0} {t_part:>10.0} {:>7.2}x", t_part / t_full);
        }
    }
    set(Skip::NONE);
}

/// ns per agent-step of `full` (nothing left out) and `part` (`skip` left out), both reset and
/// warmed up, then stepped in turns of ~50 ms until each has run `seconds`.
#[cfg(feature = "phase-switches")]
fn interleaved(full: &mut Run, part: &mut Run, skip: swarmcover::phases::Skip, seconds: f64) -> (f64, f64) {
    use swarmcover::phases::{set, Skip};
    let timed = |run: &mut Run, phases: Skip, steps: usize| {
        set(phases);
        run.timed(steps)
    };
    for (run, phases) in [(&mut *full, Skip::NONE), (&mut *part, skip)] {
        run.reset();
        timed(run, phases, 10);
    }
    // One step of each sizes the turns (both stay at the same step, for the equality check).
    let block = ((0.05 / timed(full, Skip::NONE, 1)) as usize).max(1);
    timed(part, skip, 1);
    let ([t_full, t_part], steps) = in_turns(seconds, block, |k, steps| if k == 0 { timed(full, Skip::NONE, steps) } else { timed(part, skip, steps) });
    set(Skip::NONE);
    let agent_steps = full.agent_steps(steps);
    (t_full * 1e9 / agent_steps, t_part * 1e9 / agent_steps)
}

/// `-- --thread-scaling` (`--thread-scaling-quick`: M = 64 and 256, short turns): M envs of the
/// default config (N = 3, random actions) stepped three ways, in turns until each has run
/// `seconds`: one batch on one thread; the same batch on two (the pool and its shared queue); and
/// two batches of M/2 at the same time, one on this thread and one on a thread of its own, which
/// share nothing but the cores. Two threads against two halves is what the pool costs; two
/// halves against one thread is what the second core gives.
fn thread_scaling(quick: bool) {
    let rows: &[usize] = if quick { &[64, 256] } else { &[64, 1024, 4096] };
    let seconds = if quick { 0.1 } else { 2.0 };
    println!("# thread scaling: agent-steps/s of M envs (default config, N = 3), stepped in turns");
    println!("{:>5} {:>12} {:>12} {:>12} {:>10} {:>10} {:>11}", "M", "1 thread", "2 threads", "two halves", "2thr/1thr", "halves/1", "2thr/halves");
    for &m in rows {
        let cfg = ScenarioConfig { n_drones: 3, ..Default::default() };
        let mut one = Run::new(cfg.clone(), m, 1);
        let mut halves = [Run::new(cfg.clone(), m / 2, 1), Run::new(cfg, m - m / 2, 1)];
        let on_threads = |run: &mut Run, threads: usize, steps: usize| {
            run.b.set_threads(threads).unwrap();
            run.timed(steps)
        };
        let both_halves = |h: &mut [Run; 2], steps: usize| {
            let t0 = std::time::Instant::now();
            let [a, b] = h;
            std::thread::scope(|s| {
                s.spawn(|| a.timed(steps));
                b.timed(steps);
            });
            t0.elapsed().as_secs_f64()
        };
        // Warm-up; one step on one thread sizes the turns (~50 ms there).
        on_threads(&mut one, 2, 5);
        both_halves(&mut halves, 5);
        let block = ((0.05 / on_threads(&mut one, 1, 1)) as usize).max(1);
        let (t, steps) = in_turns::<3>(seconds, block, |k, steps| match k {
            0 => on_threads(&mut one, 1, steps),
            1 => on_threads(&mut one, 2, steps),
            _ => both_halves(&mut halves, steps),
        });
        let rate = t.map(|ti| one.agent_steps(steps) / ti);
        println!("{m:>5} {:>12.0} {:>12.0} {:>12.0} {:>9.2}x {:>9.2}x {:>10.2}x", rate[0], rate[1], rate[2], rate[1] / rate[0], rate[2] / rate[0], rate[1] / rate[2]);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(m) = args.iter().position(|a| a == "--default-figures").and_then(|i| args.get(i + 1)?.parse().ok()) {
        return default_config_figures(m);
    }
    if let Some(a) = args.iter().find(|a| a.starts_with("--thread-scaling")) {
        return thread_scaling(a == "--thread-scaling-quick");
    }
    if let Some(a) = args.iter().find(|a| a.starts_with("--phases")) {
        #[cfg(feature = "phase-switches")]
        return phase_table(a == "--phases-quick");
        #[cfg(not(feature = "phase-switches"))]
        {
            eprintln!("{a} needs the engine's phase switches: cargo bench -p swarmcover --features phase-switches --bench batch_step -- {a}");
            std::process::exit(2);
        }
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
    // Each in a fresh process of this binary: in this one the criterion groups' freed batches
    // stay resident, and a new batch reuses their pages instead of growing the resident set.
    let me = std::env::current_exe().expect("the bench's own path");
    for m in [64, 1024] {
        let ok = std::process::Command::new(&me).arg("--default-figures").arg(m.to_string()).status().is_ok_and(|s| s.success());
        assert!(ok, "the default-config figures at M = {m} failed");
    }
}
