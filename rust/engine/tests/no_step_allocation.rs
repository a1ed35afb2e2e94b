//! A step of the default world and of the single-threaded batch allocates nothing once warmed
//! up but the coverage curve's amortised growth (issue 14: "no per-step allocation"); a threaded
//! batch step adds exactly one small job per worker thread (rayon's spawn) and a block of the
//! pool's job queue per 63 steps, and spawns no thread: counted by a global allocator that
//! tallies every allocation.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use swarmcover::batch::{BatchWorld, StepOutputs};
use swarmcover::config::ScenarioConfig;
use swarmcover::rng::SimRng;
use swarmcover::World;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn actions(rng: &mut SimRng, len: usize) -> Vec<f32> {
    (0..len).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect()
}

/// Allocations during `steps` calls of `step` after `warm` untimed ones.
fn allocations_in(warm: usize, steps: usize, mut step: impl FnMut(usize)) -> usize {
    (0..warm).for_each(&mut step);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    (warm..warm + steps).for_each(&mut step);
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

/// What `steps` steps of one world may allocate: the episode's coverage curve (one f32 per
/// step, kept for the metrics) doubles its capacity, so at most ⌈log2 steps⌉ + 1 growths.
fn curve_growths(steps: usize) -> usize {
    steps.ilog2() as usize + 2
}

/// The counts are process-wide: the tests take turns.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn a_warm_world_step_and_observation_allocate_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    for n in [3, 10, 40] {
        let mut w = World::new(ScenarioConfig { n_drones: n, ..Default::default() }).unwrap();
        w.reset(Some(0));
        let mut rng = SimRng::seed_from_u64(1);
        let pool: Vec<Vec<f32>> = (0..16).map(|_| actions(&mut rng, 3 * n)).collect();
        let mut obs = vec![0f32; n * w.obs_dim()];
        let count = allocations_in(300, 1500, |k| {
            w.step_flat(&pool[k % 16]).unwrap();
            w.observe_all(&mut obs);
        });
        assert!(count <= curve_growths(1800), "N = {n}: {count} allocations in 1500 steps");
    }
}

#[test]
fn a_warm_batch_step_allocates_nothing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let count = batch_allocations(8, 1, 1500);
    assert!(count <= 8 * curve_growths(1800), "{count} allocations in 1500 batch steps of 8 envs");
}

#[test]
fn a_warm_threaded_batch_step_allocates_one_job_per_worker() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let m = swarmcover::batch::PARALLEL_MIN_ENVS;
    let (threads, steps) = (2, 1500);
    let count = batch_allocations(m, threads, steps);
    // One boxed job per worker per step; the pool's injector queue (crossbeam's) takes a block
    // per 63 jobs.
    let jobs = (threads - 1) * steps;
    let queue_blocks = jobs.div_ceil(63) + 1;
    assert!(count >= jobs, "{count} allocations: fewer than one job per worker and step, is the step threaded?");
    assert!(count <= m * curve_growths(1800) + jobs + queue_blocks, "{count} allocations in {steps} batch steps of {m} envs on {threads} threads");
}

/// Allocations in `steps` warm steps of a batch of `m` default envs on `threads` threads.
fn batch_allocations(m: usize, threads: usize, steps: usize) -> usize {
    let n = 3;
    let mut b = BatchWorld::new(ScenarioConfig { n_drones: n, ..Default::default() }, m, threads).unwrap();
    let mut out = StepOutputs::new(&b);
    b.reset(Some(0), &mut out.obs).unwrap();
    let mut rng = SimRng::seed_from_u64(2);
    let pool: Vec<Vec<f32>> = (0..16).map(|_| actions(&mut rng, m * n * 3)).collect();
    allocations_in(300, steps, |k| {
        b.step(&pool[k % 16], out.buffers()).unwrap();
    })
}
