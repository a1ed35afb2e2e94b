//! Batched stepping of many environments (issue 4).
//!
//! A [`BatchWorld`] owns M independent [`World`]s with the same config (N drones each) and steps
//! them all in one call, writing observations, rewards and done flags into caller-provided
//! slices (the Python binding hands it numpy buffers, so nothing is copied on the way).
//!
//! **Auto-reset.** When environment `e` terminates or truncates, its final observation is written
//! to `terminal_obs[e]`, and it is reset at once with the next seed of *its own* seed stream;
//! `obs[e]` then holds the first observation of the new episode (SB3's convention).
//!
//! **Seeds.** `reset(Some(s))` starts environment `e` with episode seed `s + e`, exactly like
//! `CoverageEnv.reset(seed=s + e)`; its k-th later episode (auto-reset or unseeded reset) has
//! seed [`episode_seed`]`(s + e, k)`, the same rule as the single env's k-th unseeded reset after
//! `reset(seed=s + e)`. A batch is therefore lock-step identical to M single worlds.
//!
//! **Memory.** [`BatchWorld::new`] estimates the batch's bytes before allocating any of it and
//! refuses batches above [`batch_memory_limit`] with an `Argument` error naming `num_envs`.
//!
//! **Threads.** With at least [`PARALLEL_MIN_ENVS`] environments and `threads > 1` the batch is
//! split into contiguous work items that its worker threads pop from a shared queue (so a thread
//! slowed by other load on the machine does not hold the step up). The workers are started on
//! the first such step and kept (a thread pool per batch, restarted in a forked child), so a
//! step spawns no thread (it hands each worker one small job). Environments never share state
//! and every output slot is written by exactly one thread, so results do not depend on the
//! thread count (tested).
//!
//! ```
//! use swarmcover::{batch::{BatchWorld, StepBuffers}, ScenarioConfig};
//! let cfg = ScenarioConfig { coverage: swarmcover::config::CoverageConfig { cell_m: 0.5, map_cell_m: 1.0 }, ..Default::default() };
//! let mut b = BatchWorld::new(cfg, 4, 2).unwrap();
//! let (m, n, d) = (b.num_envs(), b.n_drones(), b.obs_dim());
//! let mut obs = vec![0f32; m * n * d];
//! b.reset(Some(1), &mut obs).unwrap();
//! let actions = vec![0.5f32; m * n * 3];
//! let (mut rew, mut term, mut trunc) = (vec![0f32; m], vec![0u8; m], vec![0u8; m]);
//! let (mut tobs, mut cov, mut agent_rew) = (vec![0f32; m * n * d], vec![0f32; m], vec![0f32; m * n]);
//! b.step(&actions, StepBuffers { obs: &mut obs, reward: &mut rew, agent_reward: &mut agent_rew,
//!     terminated: &mut term, truncated: &mut trunc, terminal_obs: &mut tobs, coverage: &mut cov }).unwrap();
//! assert!(cov.iter().all(|&c| c > 0.0));
//! ```

use crate::config::{RewardMode, ScenarioConfig};
use crate::error::{Error, Result};
use crate::metrics::MetricsReport;
use crate::world::{Phase, World};

/// Below this many environments the batch is stepped on the calling thread only: a step of a
/// smaller batch is too short for a second thread to pay for its wake-up and join (measured
/// with `benches/batch_step.rs`: `docs/decisions.md`).
pub const PARALLEL_MIN_ENVS: usize = 64;

/// The batch is cut into about this many work items per thread (dynamic load balancing).
const WORK_ITEMS_PER_THREAD: usize = 4;

/// Up to this many work items a threaded step keeps them on the stack.
const STACK_ITEMS: usize = 64;

/// One work item of a threaded step: contiguous envs, their slots, actions and output rows.
type WorkItem<'a> = (&'a mut [World], &'a mut [Slot], &'a [f32], StepBuffers<'a>);

pub use crate::rng::{episode_seed, stream_seed};

/// Fixed cap on a batch's estimated memory, bytes (16 GiB); see [`batch_memory_limit`].
pub const MAX_BATCH_BYTES: f64 = 16.0 * (1u64 << 30) as f64;

/// The memory a batch may take: [`MAX_BATCH_BYTES`], or half the machine's physical memory
/// where that is smaller and known (Linux `/proc/meminfo`), so an oversized batch is an error
/// instead of an allocation failure that aborts the process.
pub fn batch_memory_limit() -> f64 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        let line = t.lines().find(|l| l.starts_with("MemTotal:"))?;
        let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024.0)
    });
    match total {
        Some(b) if b > 0.0 => MAX_BATCH_BYTES.min(0.5 * b),
        _ => MAX_BATCH_BYTES,
    }
}

/// Estimated bytes of `num_envs` environments of `cfg` with observation size `obs_dim`: each
/// world's own allocations ([`ScenarioConfig::estimated_world_bytes`]) plus its two
/// observation rows (`obs`, `terminal_obs`) and bookkeeping.
pub fn estimated_batch_bytes(cfg: &ScenarioConfig, num_envs: usize, obs_dim: usize) -> f64 {
    let per_env = cfg.estimated_world_bytes() + (2 * cfg.n_drones * obs_dim * 4) as f64 + 4096.0;
    num_envs as f64 * per_env
}

fn check_batch_memory(cfg: &ScenarioConfig, num_envs: usize, obs_dim: usize) -> Result<()> {
    let (need, limit) = (estimated_batch_bytes(cfg, num_envs, obs_dim), batch_memory_limit());
    if need > limit {
        let gib = |b: f64| b / (1u64 << 30) as f64;
        return Err(Error::argument(
            "num_envs",
            format!("{num_envs} environments need about {:.2} GiB, above the limit of {:.2} GiB (min of 16 GiB and half the physical memory); use fewer environments or a coarser coverage.cell_m", gib(need), gib(limit)),
        ));
    }
    Ok(())
}

/// Output slices of one [`BatchWorld::step`]; M environments, N drones, D = obs_dim.
pub struct StepBuffers<'a> {
    /// M·N·D: observations after the step (after the auto-reset for finished environments).
    pub obs: &'a mut [f32],
    /// M: the shared team reward of each environment.
    pub reward: &'a mut [f32],
    /// M·N: each drone's reward under `reward.mode` (the team reward in the shared mode).
    pub agent_reward: &'a mut [f32],
    /// M: 1 where the episode terminated (coverage target reached).
    pub terminated: &'a mut [u8],
    /// M: 1 where the episode was truncated (max_cycles).
    pub truncated: &'a mut [u8],
    /// M·N·D: the final observation of finished environments (other rows are left untouched).
    pub terminal_obs: &'a mut [f32],
    /// M: covered fraction after the step (of the finished episode for finished environments).
    pub coverage: &'a mut [f32],
}

/// Owned outputs of [`BatchWorld::step`], sized for one batch: for Rust callers (the binding
/// steps into numpy arrays through [`StepBuffers`] instead).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutputs {
    pub obs: Vec<f32>,
    pub reward: Vec<f32>,
    pub agent_reward: Vec<f32>,
    pub terminated: Vec<u8>,
    pub truncated: Vec<u8>,
    pub terminal_obs: Vec<f32>,
    pub coverage: Vec<f32>,
}

impl StepOutputs {
    /// Zeroed outputs of `b`'s shape.
    pub fn new(b: &BatchWorld) -> StepOutputs {
        let (m, n, d) = (b.num_envs(), b.n_drones(), b.obs_dim());
        StepOutputs { obs: vec![0.0; m * n * d], reward: vec![0.0; m], agent_reward: vec![0.0; m * n], terminated: vec![0; m], truncated: vec![0; m], terminal_obs: vec![0.0; m * n * d], coverage: vec![0.0; m] }
    }

    /// The slices [`BatchWorld::step`] writes.
    pub fn buffers(&mut self) -> StepBuffers<'_> {
        StepBuffers { obs: &mut self.obs, reward: &mut self.reward, agent_reward: &mut self.agent_reward, terminated: &mut self.terminated, truncated: &mut self.truncated, terminal_obs: &mut self.terminal_obs, coverage: &mut self.coverage }
    }
}

/// Per-environment bookkeeping besides the world.
#[derive(Clone, Debug)]
pub(crate) struct Slot {
    /// Seed of the last seeded reset (the stream's base) and the episode index within it.
    pub(crate) base: u64,
    pub(crate) index: u64,
    pub(crate) episode_seed: u64,
    pub(crate) episodes: u64,
    /// Metrics of the last finished episode of this environment.
    pub(crate) last_metrics: Option<MetricsReport>,
}

/// M worlds stepped together. See the module docs.
#[derive(Debug)]
pub struct BatchWorld {
    pub(crate) worlds: Vec<World>,
    pub(crate) slots: Vec<Slot>,
    n: usize,
    obs_dim: usize,
    threads: usize,
    keep_metrics: bool,
    action_repeat: usize,
    /// Whether the batch is too large for its cells to stay cached between steps
    /// ([`PREFETCH_FROM_AGENTS`]): its steps prefetch, its rasters are told so.
    cold: bool,
    /// The worker threads of a threaded step (`None` until the first one).
    workers: Option<Workers>,
}

/// A batch's worker threads, kept between steps: a thread pool of one thread fewer than a step
/// uses (the stepping thread is the other), started on the first threaded step and restarted
/// when that number changes or when the process is not the one that started them (a fork copies
/// the pool but not its threads).
#[derive(Debug)]
struct Workers {
    pool: rayon::ThreadPool,
    /// Threads of a step, the stepping one included.
    threads: usize,
    pid: u32,
}

impl Workers {
    /// Whether these workers can run a step on `threads` threads in this process.
    fn serve(&self, threads: usize) -> bool {
        self.threads == threads && self.pid == std::process::id()
    }

    fn start(threads: usize) -> Result<Workers> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads - 1)
            .thread_name(|i| format!("swarmcover-batch-{i}"))
            .build()
            .map_err(|e| Error::State(format!("could not start the batch's {} worker threads: {e}", threads - 1)))?;
        Ok(Workers { pool, threads, pid: std::process::id() })
    }
}

impl BatchWorld {
    /// `num_envs` worlds of `cfg` (validated once); `threads` ≥ 1 caps the worker threads.
    pub fn new(cfg: ScenarioConfig, num_envs: usize, threads: usize) -> Result<BatchWorld> {
        if num_envs == 0 {
            return Err(Error::argument("num_envs", "must be at least 1"));
        }
        if threads == 0 {
            return Err(Error::argument("threads", "must be at least 1"));
        }
        // The first world validates the config and gives obs_dim; the rest is allocated only
        // once the whole batch is known to fit, and shares the first world's config.
        let first = World::new(cfg)?;
        let shared = first.sim.cfg.clone();
        check_batch_memory(&shared, num_envs, first.obs_dim())?;
        let mut worlds = Vec::with_capacity(num_envs);
        worlds.push(first);
        for _ in 1..num_envs {
            worlds.push(World::shared(shared.clone()));
        }
        let n = worlds[0].n_drones();
        let obs_dim = worlds[0].obs_dim();
        let cold = num_envs * n >= PREFETCH_FROM_AGENTS;
        worlds.iter_mut().for_each(|w| w.sim.raster.set_cold(cold));
        let slots = (0..num_envs).map(|e| Slot { base: e as u64, index: 0, episode_seed: e as u64, episodes: 0, last_metrics: None }).collect();
        Ok(BatchWorld { worlds, slots, n, obs_dim, threads, keep_metrics: false, action_repeat: 1, cold, workers: None })
    }

    pub fn num_envs(&self) -> usize {
        self.worlds.len()
    }
    pub fn n_drones(&self) -> usize {
        self.n
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn threads(&self) -> usize {
        self.threads
    }
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        if threads == 0 {
            return Err(Error::argument("threads", "must be at least 1"));
        }
        self.threads = threads;
        Ok(())
    }
    /// Keep the SPEC §4 metrics of every finished episode (costs one report per episode end).
    /// Holds every action for `repeat` ≥ 1 engine steps (frame skip) in each [`BatchWorld::step`]:
    /// the reward is the sum over those steps, observations are those after the last one, and an
    /// episode that ends part-way stops there (its remaining repeats are not taken). With
    /// `repeat = k` a step equals k steps of a single [`World`] with the same action.
    pub fn set_action_repeat(&mut self, repeat: usize) -> Result<()> {
        if repeat == 0 || repeat > 10_000 {
            return Err(Error::argument("action_repeat", format!("must lie in [1, 10000], got {repeat}")));
        }
        self.action_repeat = repeat;
        Ok(())
    }
    pub fn action_repeat(&self) -> usize {
        self.action_repeat
    }
    pub fn set_keep_metrics(&mut self, keep: bool) {
        self.keep_metrics = keep;
    }
    pub fn keep_metrics(&self) -> bool {
        self.keep_metrics
    }
    pub fn world(&self, e: usize) -> Result<&World> {
        self.worlds.get(e).ok_or_else(|| Error::argument("env_index", format!("{e} out of range 0..{}", self.worlds.len())))
    }
    /// The seed the current episode of environment `e` was reset with.
    pub fn episode_seed(&self, e: usize) -> Result<u64> {
        self.world(e)?;
        Ok(self.slots[e].episode_seed)
    }
    /// Episodes of environment `e` finished since the last seeded reset.
    pub fn episodes_done(&self, e: usize) -> Result<u64> {
        self.world(e)?;
        Ok(self.slots[e].episodes)
    }
    /// Metrics of the last finished episode of `e` (only with [`BatchWorld::set_keep_metrics`]).
    pub fn last_episode_metrics(&self, e: usize) -> Result<Option<&MetricsReport>> {
        self.world(e)?;
        Ok(self.slots[e].last_metrics.as_ref())
    }
    /// Truncation step of every environment, from the next reset on (running episodes too).
    pub fn set_max_cycles(&mut self, max_cycles: u64) -> Result<()> {
        for w in &mut self.worlds {
            w.set_max_cycles(max_cycles)?;
        }
        Ok(())
    }

    fn check_len(name: &str, got: usize, want: usize) -> Result<()> {
        if got != want {
            return Err(Error::argument(name, format!("expected {want} values, got {got}")));
        }
        Ok(())
    }

    /// Resets every environment. With `Some(s)`, environment `e` gets episode seed `s + e` and
    /// a fresh stream; with `None` each environment takes the next seed of its own stream.
    /// Writes the first observations (M·N·D) into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<()> {
        let (n, d) = (self.n, self.obs_dim);
        Self::check_len("obs", obs.len(), self.worlds.len() * n * d)?;
        for (e, (w, slot)) in self.worlds.iter_mut().zip(&mut self.slots).enumerate() {
            match seed {
                Some(s) => {
                    (slot.base, slot.index) = (s.wrapping_add(e as u64), 0);
                    slot.episodes = 0;
                    slot.last_metrics = None;
                }
                None => slot.index += 1,
            }
            slot.episode_seed = episode_seed(slot.base, slot.index);
            w.reset(Some(slot.episode_seed));
            w.observe_all(&mut obs[e * n * d..(e + 1) * n * d]);
        }
        Ok(())
    }

    /// Validates a whole action batch (M·N·3, finite) before anything moves; the error names
    /// the environment, the drone and the flat sub-env index `e·N + k`.
    pub fn check_actions(&self, actions: &[f32]) -> Result<()> {
        let n = self.n;
        Self::check_len("actions", actions.len(), self.worlds.len() * n * 3)?;
        if let Some(i) = actions.iter().position(|v| !v.is_finite()) {
            let (flat, c) = (i / 3, i % 3);
            return Err(Error::Action {
                agent: flat,
                message: format!("env {} drone {} (sub-env {flat}): component {c} is {} (actions must be finite)", flat / n, flat % n, actions[i]),
            });
        }
        for (e, w) in self.worlds.iter().enumerate() {
            if w.phase() != Phase::Running {
                return Err(Error::State(format!("env {e}: step() called before reset()")));
            }
        }
        Ok(())
    }

    /// Starts the workers of a step on `threads` threads unless the batch has them.
    fn ensure_workers(&mut self, threads: usize) -> Result<()> {
        if !self.workers.as_ref().is_some_and(|w| w.serve(threads)) {
            // Threads that exist nowhere (a forked child's copy of the pool) are not told to stop.
            if let Some(stale) = self.workers.take().filter(|w| w.pid != std::process::id()) {
                std::mem::forget(stale);
            }
            self.workers = Some(Workers::start(threads)?);
        }
        Ok(())
    }

    /// Steps all M environments with normalised actions (M·N·3, env-major then drone), with
    /// auto-reset. On error nothing has moved.
    pub fn step(&mut self, actions: &[f32], out: StepBuffers<'_>) -> Result<()> {
        let m = self.worlds.len();
        let (n, d) = (self.n, self.obs_dim);
        self.check_actions(actions)?;
        Self::check_len("obs", out.obs.len(), m * n * d)?;
        Self::check_len("terminal_obs", out.terminal_obs.len(), m * n * d)?;
        Self::check_len("reward", out.reward.len(), m)?;
        Self::check_len("agent_reward", out.agent_reward.len(), m * n)?;
        Self::check_len("terminated", out.terminated.len(), m)?;
        Self::check_len("truncated", out.truncated.len(), m)?;
        Self::check_len("coverage", out.coverage.len(), m)?;
        let chunks = if m >= PARALLEL_MIN_ENVS { self.threads.min(m) } else { 1 };
        let settings = StepSettings { metrics: self.keep_metrics, repeat: self.action_repeat, prefetch: self.cold };
        if chunks <= 1 {
            return step_range(&mut self.worlds, &mut self.slots, actions, out, n, d, settings);
        }
        self.ensure_workers(chunks)?;
        // Contiguous work items of `per` environments, each owning disjoint output slices, in a
        // shared queue, so a thread descheduled by other load does not hold the step up. Which
        // thread steps an env never changes its result.
        let per = m.div_ceil(chunks * WORK_ITEMS_PER_THREAD).max(1);
        let StepBuffers { obs, reward, agent_reward, terminated, truncated, terminal_obs, coverage } = out;
        // The items on the stack for up to STACK_ITEMS of them (16 threads); more threads than
        // that take a vector.
        let n_items = m.div_ceil(per);
        let mut stack: [Option<WorkItem<'_>>; STACK_ITEMS] = std::array::from_fn(|_| None);
        let mut heap = Vec::new();
        let items: &mut [Option<WorkItem<'_>>] = if n_items <= STACK_ITEMS {
            &mut stack[..n_items]
        } else {
            heap.resize_with(n_items, || None);
            &mut heap
        };
        let mut next = items.iter_mut();
        let mut rest = (&mut self.worlds[..], &mut self.slots[..], actions, obs, reward, terminated, truncated, terminal_obs, coverage, agent_reward);
        while !rest.0.is_empty() {
            let k = per.min(rest.0.len());
            let (w, w2) = std::mem::take(&mut rest.0).split_at_mut(k);
            let (s, s2) = std::mem::take(&mut rest.1).split_at_mut(k);
            let (a, a2) = rest.2.split_at(k * n * 3);
            let (o, o2) = std::mem::take(&mut rest.3).split_at_mut(k * n * d);
            let (r, r2) = std::mem::take(&mut rest.4).split_at_mut(k);
            let (te, te2) = std::mem::take(&mut rest.5).split_at_mut(k);
            let (tr, tr2) = std::mem::take(&mut rest.6).split_at_mut(k);
            let (to, to2) = std::mem::take(&mut rest.7).split_at_mut(k * n * d);
            let (c, c2) = std::mem::take(&mut rest.8).split_at_mut(k);
            let (ar, ar2) = std::mem::take(&mut rest.9).split_at_mut(k * n);
            rest = (w2, s2, a2, o2, r2, te2, tr2, to2, c2, ar2);
            *next.next().expect("one slot per item") = Some((w, s, a, StepBuffers { obs: o, reward: r, agent_reward: ar, terminated: te, truncated: tr, terminal_obs: to, coverage: c }));
        }
        // Taken from the front: lowest envs first.
        let queue = std::sync::Mutex::new(items.iter_mut());
        // Every thread (this one and `chunks - 1` workers, all woken at once) pops items until
        // none is left; the first error of any is the step's. A panic in a worker reaches this
        // thread when the scope ends (a poisoned queue only stops the others).
        let first_error = std::sync::Mutex::new(None);
        let work = || loop {
            let item = queue.lock().ok().and_then(|mut q| q.next().and_then(Option::take));
            let Some((w, s, a, buf)) = item else { return };
            if let Err(e) = step_range(w, s, a, buf, n, d, settings) {
                if let Ok(mut first) = first_error.lock() {
                    first.get_or_insert(e);
                }
            }
        };
        let pool = &self.workers.as_ref().expect("started above").pool;
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.in_place_scope(|scope| {
                (1..chunks).for_each(|_| scope.spawn(|_| work()));
                work();
            })
        }))
        .is_err();
        match first_error.into_inner() {
            Ok(None) if !panicked => Ok(()),
            Ok(Some(e)) if !panicked => Err(e),
            _ => Err(Error::State("a batch worker thread panicked".into())),
        }
    }
}

/// How many envs ahead of the one stepping a batch step asks for an env's fields (its cells,
/// one env ahead, are found from them).
const FIELDS_AHEAD: usize = 3;

/// From this many drones in the batch (M · N) a step prefetches the next env's cells, and each
/// raster its raises' rows ([`crate::coverage::CoverageRaster::set_cold`]). Below it the cells
/// a step reads stay in the cache between steps and the prefetch only costs its instructions;
/// the crossover measured near M = 320 at N = 3 (`docs/decisions.md`).
const PREFETCH_FROM_AGENTS: usize = 960;

/// Per-step settings handed to the workers.
#[derive(Clone, Copy)]
struct StepSettings {
    metrics: bool,
    repeat: usize,
    /// Prefetch the next env while stepping one (see [`PREFETCH_FROM_AGENTS`]).
    prefetch: bool,
}

/// Steps a contiguous range of environments; the slices start at the range's first env.
fn step_range(worlds: &mut [World], slots: &mut [Slot], actions: &[f32], out: StepBuffers<'_>, n: usize, d: usize, settings: StepSettings) -> Result<()> {
    for e in 0..worlds.len() {
        // The next environment's cells are cold (each is visited once per step): ask for them
        // now, so their misses overlap this environment's work.
        if settings.prefetch {
            if e == 0 && !crate::phases::skipped(crate::phases::Skip::FIELD_PREFETCH) {
                // The fields of the envs no earlier env of this range asked for (see below).
                worlds.iter().skip(1).take(FIELDS_AHEAD - 1).for_each(World::prefetch_fields);
            }
            if let Some(next) = worlds.get(e + 1).filter(|_| !crate::phases::skipped(crate::phases::Skip::STEP_PREFETCH)) {
                next.prefetch_step(&actions[(e + 1) * n * 3..(e + 2) * n * 3]);
            }
        }
        let (w, slot) = (&mut worlds[e], &mut slots[e]);
        let a = &actions[e * n * 3..(e + 1) * n * 3];
        let mut rew = 0.0;
        let (mut term, mut trunc, mut cov) = (false, false, 0.0);
        let agent_rew = &mut out.agent_reward[e * n..(e + 1) * n];
        agent_rew.fill(0.0);
        let shared = w.sim.cfg.reward.mode == RewardMode::Shared;
        for _ in 0..settings.repeat {
            let info = w.step_flat(a)?;
            rew += info.reward;
            (term, trunc, cov) = (info.terminated, info.truncated, info.coverage_fraction);
            if !shared {
                for (o, r) in agent_rew.iter_mut().zip(w.agent_rewards()) {
                    *o += *r as f32;
                }
            }
            if term || trunc {
                break;
            }
        }
        out.reward[e] = rew as f32;
        if shared {
            agent_rew.fill(rew as f32);
        }
        out.terminated[e] = term as u8;
        out.truncated[e] = trunc as u8;
        out.coverage[e] = cov as f32;
        let rows = e * n * d..(e + 1) * n * d;
        if term || trunc {
            w.observe_all(&mut out.terminal_obs[rows.clone()]);
            slot.episodes += 1;
            if settings.metrics {
                slot.last_metrics = Some(w.metrics());
            }
            slot.index += 1;
            slot.episode_seed = episode_seed(slot.base, slot.index);
            w.reset(Some(slot.episode_seed));
        }
        if !crate::phases::skipped(crate::phases::Skip::OBSERVATION) {
            w.observe_all(&mut out.obs[rows]);
        }
        if settings.prefetch {
            // The fields (positions, footprints, the raster's header) of the env whose cells
            // are asked for two envs from now, from those fields: asked for after this env's
            // work rather than with the next env's cells, so the two runs of prefetches do not
            // queue for the same miss buffers.
            if let Some(later) = worlds.get(e + FIELDS_AHEAD).filter(|_| !crate::phases::skipped(crate::phases::Skip::FIELD_PREFETCH)) {
                later.prefetch_fields();
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CoverageConfig;
    use crate::rng::SimRng;

    /// The pre-issue-13 stream rule, kept as the oracle: `episode_seed` must reproduce it.
    fn next_episode_seed(stream: &mut SimRng) -> u64 {
        stream.next_u64() >> 1
    }

    fn cfg(max_cycles: u64) -> ScenarioConfig {
        ScenarioConfig { max_cycles, coverage: CoverageConfig { cell_m: 0.5, map_cell_m: 1.0 }, ..Default::default() }
    }

    fn actions(rng: &mut SimRng, len: usize) -> Vec<f32> {
        (0..len).map(|_| rng.uniform_in(-1.2, 1.2) as f32).collect()
    }

    /// A batch equals M single worlds driven with the same episode seeds, step by step,
    /// including the auto-reset into the next seed of each env's stream; small (no prefetch)
    /// and from [`PREFETCH_FROM_AGENTS`] drones on (each env prefetched from its actions).
    #[test]
    fn lock_step_with_single_worlds_across_auto_reset() {
        lock_step(5, 3);
        lock_step(24, PREFETCH_FROM_AGENTS.div_ceil(24));
    }

    fn lock_step(m: usize, n_drones: usize) {
        let steps = 37;
        let cfg = |max_cycles| ScenarioConfig { n_drones, ..cfg(max_cycles) };
        let mut b = BatchWorld::new(cfg(15), m, 2).unwrap();
        let (n, d) = (b.n_drones(), b.obs_dim());
        let mut out = StepOutputs::new(&b);
        b.reset(Some(100), &mut out.obs).unwrap();
        let mut singles: Vec<World> = (0..m).map(|_| World::new(cfg(15)).unwrap()).collect();
        let mut streams: Vec<SimRng> = (0..m).map(|e| SimRng::seed_from_u64(stream_seed(100 + e as u64))).collect();
        for (e, w) in singles.iter_mut().enumerate() {
            w.reset(Some(100 + e as u64));
        }
        let mut rng = SimRng::seed_from_u64(3);
        let mut o = vec![0f32; n * d];
        let mut resets = 0;
        for _ in 0..steps {
            let a = actions(&mut rng, m * n * 3);
            b.step(&a, out.buffers()).unwrap();
            for (e, w) in singles.iter_mut().enumerate() {
                let i = w.step_flat(&a[e * n * 3..(e + 1) * n * 3]).unwrap().clone();
                assert_eq!(out.reward[e], i.reward as f32);
                assert_eq!(out.truncated[e] == 1, i.truncated);
                assert_eq!(out.terminated[e] == 1, i.terminated);
                if i.truncated || i.terminated {
                    w.observe_all(&mut o);
                    assert_eq!(&out.terminal_obs[e * n * d..(e + 1) * n * d], &o[..]);
                    let s = next_episode_seed(&mut streams[e]);
                    assert_eq!(b.episode_seed(e).unwrap(), s);
                    w.reset(Some(s));
                    resets += 1;
                }
                w.observe_all(&mut o);
                assert_eq!(&out.obs[e * n * d..(e + 1) * n * d], &o[..], "env {e}");
            }
        }
        assert_eq!(resets, m * 2);
        assert_eq!(b.episodes_done(0).unwrap(), 2);
    }

    /// With `action_repeat = k` a batch step is k single-world steps with the same action
    /// (reward summed), and an episode ending part-way stops there.
    #[test]
    fn action_repeat_equals_held_actions_on_single_worlds() {
        let (m, k) = (3, 4);
        let mut b = BatchWorld::new(cfg(15), m, 1).unwrap();
        assert!(b.set_action_repeat(0).is_err());
        b.set_action_repeat(k).unwrap();
        let (n, d) = (b.n_drones(), b.obs_dim());
        let mut out = StepOutputs::new(&b);
        b.reset(Some(7), &mut out.obs).unwrap();
        let mut singles: Vec<World> = (0..m).map(|_| World::new(cfg(15)).unwrap()).collect();
        let mut streams: Vec<SimRng> = (0..m).map(|e| SimRng::seed_from_u64(stream_seed(7 + e as u64))).collect();
        for (e, w) in singles.iter_mut().enumerate() {
            w.reset(Some(7 + e as u64));
        }
        let mut rng = SimRng::seed_from_u64(5);
        let mut o = vec![0f32; n * d];
        let mut resets = 0;
        for _ in 0..10 {
            let a = actions(&mut rng, m * n * 3);
            b.step(&a, out.buffers()).unwrap();
            for (e, w) in singles.iter_mut().enumerate() {
                let (mut r, mut done) = (0.0, false);
                for _ in 0..k {
                    let i = w.step_flat(&a[e * n * 3..(e + 1) * n * 3]).unwrap();
                    r += i.reward;
                    done = i.truncated || i.terminated;
                    if done {
                        break;
                    }
                }
                assert_eq!(out.reward[e], r as f32);
                assert_eq!(out.truncated[e] == 1 || out.terminated[e] == 1, done);
                if done {
                    assert_eq!(w.step_count(), 15);
                    w.reset(Some(next_episode_seed(&mut streams[e])));
                    resets += 1;
                }
                w.observe_all(&mut o);
                assert_eq!(&out.obs[e * n * d..(e + 1) * n * d], &o[..], "env {e}");
            }
        }
        assert!(resets >= m);
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let run = |threads: usize| {
            let m = PARALLEL_MIN_ENVS + 3;
            let mut b = BatchWorld::new(cfg(20), m, threads).unwrap();
            let mut out = StepOutputs::new(&b);
            b.reset(Some(9), &mut out.obs).unwrap();
            let mut rng = SimRng::seed_from_u64(4);
            let mut acc = (Vec::new(), Vec::new());
            for _ in 0..45 {
                let a = actions(&mut rng, m * 3 * 3);
                b.step(&a, out.buffers()).unwrap();
                acc.0.extend_from_slice(&out.reward);
                acc.1.extend_from_slice(&out.obs);
            }
            acc
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        assert_eq!(one, run(64));
    }

    #[test]
    fn unseeded_reset_continues_each_stream_and_seeds_differ_per_env() {
        let mut b = BatchWorld::new(cfg(10), 3, 1).unwrap();
        let mut obs = vec![0f32; 3 * b.n_drones() * b.obs_dim()];
        b.reset(Some(7), &mut obs).unwrap();
        assert_eq!((0..3).map(|e| b.episode_seed(e).unwrap()).collect::<Vec<_>>(), vec![7, 8, 9]);
        b.reset(None, &mut obs).unwrap();
        let s: Vec<u64> = (0..3).map(|e| b.episode_seed(e).unwrap()).collect();
        assert_eq!(s[0], SimRng::seed_from_u64(stream_seed(7)).next_u64() >> 1);
        assert!(s[0] != s[1] && s[1] != s[2]);
    }

    #[test]
    fn bad_input_is_an_error_naming_env_and_drone_and_moves_nothing() {
        let mut b = BatchWorld::new(cfg(10), 4, 2).unwrap();
        let mut out = StepOutputs::new(&b);
        let good = vec![0.1f32; 4 * 3 * 3];
        assert!(matches!(b.step(&good, out.buffers()), Err(Error::State(_))));
        b.reset(Some(1), &mut out.obs).unwrap();
        let before = out.obs.clone();
        let mut bad = good.clone();
        bad[(2 * 3 + 1) * 3 + 2] = f32::NAN;
        match b.step(&bad, out.buffers()) {
            Err(Error::Action { agent, message }) => {
                assert_eq!(agent, 7);
                assert!(message.contains("env 2 drone 1"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(out.obs, before);
        assert_eq!(b.world(2).unwrap().step_count(), 0);
        assert!(matches!(b.step(&good[1..], out.buffers()), Err(Error::Argument { .. })));
        let mut short = vec![0f32; 3];
        assert!(matches!(b.reset(Some(0), &mut short), Err(Error::Argument { .. })));
        assert!(BatchWorld::new(cfg(10), 0, 1).is_err());
        assert!(BatchWorld::new(cfg(10), 1, 0).is_err());
        assert!(b.world(4).is_err());
        b.step(&good, out.buffers()).unwrap();
    }

    /// Oversized batches are refused before anything is allocated (issue 13: 2000 default
    /// worlds took 12 GB and aborted the interpreter).
    #[test]
    fn oversized_batch_is_an_argument_error() {
        // The compact raster (issue 14) estimates ~2 MB per default world: 30 000 are ~60 GB.
        for m in [30_000, 10_000_000, usize::MAX] {
            match BatchWorld::new(ScenarioConfig::default(), m, 1) {
                Err(Error::Argument { name, message }) => assert!(name == "num_envs" && message.contains("GiB"), "{message}"),
                other => panic!("{m}: {other:?}"),
            }
        }
        let need = estimated_batch_bytes(&ScenarioConfig::default(), 1, 163);
        assert!(need > 1.5e6 && need < 2.5e6, "{need}");
    }

    #[test]
    fn keeps_metrics_of_finished_episodes() {
        let mut b = BatchWorld::new(cfg(6), 2, 1).unwrap();
        b.set_keep_metrics(true);
        let mut out = StepOutputs::new(&b);
        b.reset(Some(0), &mut out.obs).unwrap();
        let a = vec![1.0f32; 2 * 3 * 3];
        for _ in 0..6 {
            b.step(&a, out.buffers()).unwrap();
        }
        assert_eq!(out.truncated, vec![1, 1]);
        let m = b.last_episode_metrics(1).unwrap().unwrap();
        assert_eq!(m.steps, 6);
        assert!(m.coverage > 0.0 && (m.coverage as f32 - out.coverage[1]).abs() < 1e-6);
        assert_eq!(b.world(1).unwrap().step_count(), 0, "auto-reset");
    }
}
