//! `_engine.BatchWorld`: M environments stepped in one call (see `swarmcover::batch`).
//!
//! The output buffers are numpy arrays allocated once, owned by this object and exposed as
//! attributes (`obs`, `reward`, `agent_reward`, `terminated`, `truncated`, `terminal_obs`, `coverage`, `active`): every
//! `step` / `reset` writes into them in place, so Python reads the results without a copy. The
//! GIL is released while the engine steps.
//!
//! `step_sub_envs` (the SB3 VecEnv's step) hands its observations out instead: it writes them
//! into a spare buffer that nothing else refers to, which becomes `obs`, and no call writes into
//! a handed-out buffer again (a later in-place write first moves `obs` to a copy). So the
//! wrapper returns observations that stay valid without copying them.

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use swarmcover::batch::{BatchWorld, StepBuffers};
use swarmcover::config::ScenarioConfig;

use crate::errors::{to_py_err, IntoPyResult};

/// M swarmcover environments of one config, N drones each, stepped together with auto-reset.
#[pyclass(name = "BatchWorld", module = "swarmcover._engine")]
pub struct PyBatchWorld {
    inner: BatchWorld,
    config_json: String,
    /// (M, N, D) float32
    #[pyo3(get)]
    obs: Py<PyArray3<f32>>,
    /// (M, N, D) float32; rows of finished environments hold their final observation.
    #[pyo3(get)]
    terminal_obs: Py<PyArray3<f32>>,
    /// (M,) float32
    #[pyo3(get)]
    reward: Py<PyArray1<f32>>,
    /// (M, N) float32: each drone's reward under `reward.mode` (= `reward` in the shared mode).
    #[pyo3(get)]
    agent_reward: Py<PyArray2<f32>>,
    /// (M,) bool
    #[pyo3(get)]
    terminated: Py<PyArray1<bool>>,
    /// (M,) bool
    #[pyo3(get)]
    truncated: Py<PyArray1<bool>>,
    /// (M,) float32: covered fraction after the step (before the auto-reset).
    #[pyo3(get)]
    coverage: Py<PyArray1<f32>>,
    /// (M, N) bool: whether each drone of the rows of `obs` is in the mission (all true unless
    /// `[failures]` took drones out; rows of auto-reset environments are the new episode's).
    #[pyo3(get)]
    active: Py<PyArray2<bool>>,
    /// Contiguous copy of the actions when the caller's array is not C-contiguous float32.
    scratch: Vec<f32>,
    /// Observation buffers `step_sub_envs` may write into: one is free when this list holds its
    /// only reference (the wrapper has dropped the observations it handed out).
    obs_pool: Vec<Py<PyArray3<f32>>>,
    /// Whether `obs` was handed out by `step_sub_envs` (then nothing writes into it again).
    obs_lent: bool,
}

/// Per sub-env: (M·N,) dones, M·N new empty info dicts, the finished envs' indices.
type SubEnvDones<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyList>, Vec<usize>);

/// `step_sub_envs`'s observations (M, N, D) and rewards (M·N,), then [`SubEnvDones`].
type SubEnvStep<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyList>, Vec<usize>);

/// Most spare observation buffers kept: the SB3 wrapper's caller holds the last two
/// observations (PPO's `_last_obs` and the new one), so three buffers take turns.
const OBS_POOL_MAX: usize = 4;

fn bool_as_u8(s: &mut [bool]) -> &mut [u8] {
    // SAFETY: bool has size and alignment 1; the engine writes only 0 or 1 into these bytes.
    unsafe { std::slice::from_raw_parts_mut(s.as_mut_ptr() as *mut u8, s.len()) }
}

#[pymethods]
impl PyBatchWorld {
    /// `BatchWorld(config_json, num_envs, threads=1)`; raises `ConfigError` / `ArgumentError`.
    #[new]
    #[pyo3(signature = (config_json, num_envs, threads = 1))]
    fn new(py: Python<'_>, config_json: &str, num_envs: usize, threads: usize) -> PyResult<Self> {
        let cfg = ScenarioConfig::from_json_str(config_json).py()?;
        let config_json = cfg.to_json_string();
        let inner = py.detach(|| BatchWorld::new(cfg, num_envs, threads)).py()?;
        let (m, n, d) = (inner.num_envs(), inner.n_drones(), inner.obs_dim());
        Ok(PyBatchWorld {
            obs: PyArray3::zeros(py, [m, n, d], false).unbind(),
            terminal_obs: PyArray3::zeros(py, [m, n, d], false).unbind(),
            reward: PyArray1::zeros(py, m, false).unbind(),
            agent_reward: PyArray2::zeros(py, [m, n], false).unbind(),
            terminated: PyArray1::from_vec(py, vec![false; m]).unbind(),
            truncated: PyArray1::from_vec(py, vec![false; m]).unbind(),
            coverage: PyArray1::zeros(py, m, false).unbind(),
            active: PyArray2::from_vec2(py, &vec![vec![true; n]; m]).expect("rectangular").unbind(),
            scratch: Vec::new(),
            obs_pool: Vec::new(),
            obs_lent: false,
            inner,
            config_json,
        })
    }

    /// Resets all environments (env e gets episode seed `seed + e`; `None` continues each env's
    /// own seed stream) and writes the first observations into `obs`.
    #[pyo3(signature = (seed = None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        self.own_obs(py);
        let mut obs = self.obs.bind(py).readwrite();
        let o = obs.as_slice_mut().expect("own buffer is contiguous");
        let inner = &mut self.inner;
        py.detach(|| inner.reset(seed, o)).py()?;
        self.fill_active(py, 0..self.inner.num_envs())
    }

    /// One step of every environment. `actions`: float32, shape (M, N, 3) or (M·N, 3), values
    /// in [−1, 1] (finite values outside are clipped). Results land in the buffers; an invalid
    /// batch raises `ActionError` (`agent_index` = flat sub-env index e·N + k) and moves nothing.
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, f32>) -> PyResult<()> {
        self.own_obs(py);
        let obs = self.obs.clone_ref(py);
        self.step_writing(py, actions, obs.bind(py))
    }

    /// One step handed out per sub-env (one per drone, env-major), as a vector env returns it:
    /// `(obs, rewards, dones, infos, done_envs)` with `obs` (M, N, D) a buffer no later call
    /// writes into (it is also the new `obs`), `rewards` a new (M·N,) float32 copy of
    /// `agent_reward` and the rest as `sub_env_dones()`. Errors as `step`; on one, `obs` and
    /// every other buffer are unchanged.
    fn step_sub_envs<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArrayDyn<'_, f32>) -> PyResult<SubEnvStep<'py>> {
        let buf = self.spare_obs(py);
        if let Err(e) = self.step_writing(py, actions, buf.bind(py)) {
            self.retire_obs(buf);
            return Err(e);
        }
        let handed = std::mem::replace(&mut self.obs, buf);
        self.retire_obs(handed);
        self.obs_lent = true;
        let rewards = PyArray1::from_slice(py, self.agent_reward.bind(py).readonly().as_slice()?);
        let (dones, infos, done_envs) = self.sub_env_dones(py)?;
        Ok((self.obs.bind(py).clone(), rewards, dones, infos, done_envs))
    }

    /// Observation of env `env_index` as a new (N, D) array (for checks; `obs` is the fast path).
    fn observe<'py>(&self, py: Python<'py>, env_index: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let w = self.inner.world(env_index).py()?;
        let (n, d) = (w.n_drones(), w.obs_dim());
        let mut buf = vec![0f32; n * d];
        w.observe_all(&mut buf);
        Ok(PyArray1::from_vec(py, buf).reshape([n, d]).expect("shape matches"))
    }

    /// Global state of env `env_index`, (state_dim,) float32.
    fn state<'py>(&self, py: Python<'py>, env_index: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(crate::world::state_array(py, self.inner.world(env_index).py()?))
    }

    /// SPEC §4 metrics of the running episode of env `env_index`, as JSON.
    fn metrics_json(&self, env_index: usize) -> PyResult<String> {
        Ok(crate::world::metrics_json(self.inner.world(env_index).py()?))
    }

    /// SPEC §4 metrics of the last finished episode of env `env_index` as JSON, or None
    /// (needs `keep_metrics = True`).
    fn last_episode_metrics_json(&self, env_index: usize) -> PyResult<Option<String>> {
        Ok(self.inner.last_episode_metrics(env_index).py()?.map(|m| serde_json::to_string(m).expect("metrics serialise")))
    }

    /// Seed the running episode of env `env_index` was reset with.
    fn episode_seed(&self, env_index: usize) -> PyResult<u64> {
        self.inner.episode_seed(env_index).py()
    }

    /// The last step per sub-env (one per drone, env-major), as a vector env hands it out:
    /// `(dones, infos, done_envs)` with `dones` (M·N,) bool (the drone's env finished), `infos`
    /// M·N new empty dicts and `done_envs` the finished envs' indices. One call instead of the
    /// four numpy operations and the loop of dicts it replaces (SB3's `step_wait`).
    fn sub_env_dones<'py>(&self, py: Python<'py>) -> PyResult<SubEnvDones<'py>> {
        let n = self.inner.n_drones();
        let term = self.terminated.bind(py).readonly();
        let trunc = self.truncated.bind(py).readonly();
        let done: Vec<bool> = term.as_slice()?.iter().zip(trunc.as_slice()?).map(|(&a, &b)| a | b).collect();
        let dones = PyArray1::from_iter(py, done.iter().flat_map(|&d| std::iter::repeat_n(d, n)));
        let infos = PyList::new(py, (0..done.len() * n).map(|_| PyDict::new(py)))?;
        let done_envs = done.iter().enumerate().filter(|(_, &d)| d).map(|(e, _)| e).collect();
        Ok((dones, infos, done_envs))
    }

    /// Episode seeds of all envs, (M,) uint64.
    fn episode_seeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let v: Vec<u64> = (0..self.inner.num_envs()).map(|e| self.inner.episode_seed(e).expect("in range")).collect();
        PyArray1::from_vec(py, v)
    }

    /// Episodes finished by each env since the last seeded reset, (M,) uint64.
    fn episodes_done<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let v: Vec<u64> = (0..self.inner.num_envs()).map(|e| self.inner.episodes_done(e).expect("in range")).collect();
        PyArray1::from_vec(py, v)
    }

    /// Step count of each env's running episode, (M,) uint64.
    fn step_counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let v: Vec<u64> = (0..self.inner.num_envs()).map(|e| self.inner.world(e).expect("in range").step_count()).collect();
        PyArray1::from_vec(py, v)
    }

    /// Positions of env `env_index`'s drones, (N, 3) metres.
    fn states<'py>(&self, py: Python<'py>, env_index: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(crate::world::states_array(py, self.inner.world(env_index).py()?))
    }

    /// A (height_px, width_px) uint8 image of env `env_index`'s best-quality raster (row 0 north).
    fn quality_image<'py>(&self, py: Python<'py>, env_index: usize, width_px: usize, height_px: usize) -> PyResult<Bound<'py, PyArray2<u8>>> {
        crate::world::quality_image_array(py, self.inner.world(env_index).py()?, width_px, height_px)
    }

    /// Sets max_cycles of every env (running episodes included).
    fn set_max_cycles(&mut self, max_cycles: u64) -> PyResult<()> {
        self.inner.set_max_cycles(max_cycles).py()
    }

    fn config_json(&self) -> String {
        self.config_json.clone()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    #[getter]
    fn n_drones(&self) -> usize {
        self.inner.n_drones()
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.world(0).expect("at least one env").state_dim()
    }
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }
    #[setter]
    fn set_threads(&mut self, threads: usize) -> PyResult<()> {
        self.inner.set_threads(threads).py()
    }
    #[getter]
    fn max_cycles(&self) -> u64 {
        self.inner.world(0).expect("at least one env").max_cycles()
    }
    #[getter]
    fn action_repeat(&self) -> usize {
        self.inner.action_repeat()
    }

    #[setter]
    fn set_action_repeat(&mut self, repeat: usize) -> PyResult<()> {
        self.inner.set_action_repeat(repeat).map_err(to_py_err)
    }

    #[getter]
    fn keep_metrics(&self) -> bool {
        self.inner.keep_metrics()
    }
    #[setter]
    fn set_keep_metrics(&mut self, keep: bool) {
        self.inner.set_keep_metrics(keep);
    }
    #[getter]
    fn raster_cell_m(&self) -> f64 {
        self.inner.world(0).expect("at least one env").raster().cell_m()
    }

    /// A checked, versioned blob of every environment (`env_index=None`) or of one; `shell` is
    /// an opaque section kept for the caller.
    #[pyo3(signature = (env_index = None, shell = None))]
    fn snapshot<'py>(&self, py: Python<'py>, env_index: Option<usize>, shell: Option<&[u8]>) -> PyResult<Bound<'py, PyBytes>> {
        let shell = shell.unwrap_or(&[]);
        let blob = match env_index {
            None => self.inner.snapshot(shell),
            Some(e) => self.inner.snapshot_env(e, shell).py()?,
        };
        Ok(PyBytes::new(py, &blob))
    }

    /// Restores a blob of `snapshot()` (all environments, `env_index=None`) or of
    /// `snapshot(e)` into environment `env_index`; rewrites `obs` rows of the restored
    /// environments and returns the shell. A bad blob raises `ArgumentError` and changes nothing.
    #[pyo3(signature = (blob, env_index = None))]
    fn restore<'py>(&mut self, py: Python<'py>, blob: &[u8], env_index: Option<usize>) -> PyResult<Bound<'py, PyBytes>> {
        let shell = match env_index {
            None => self.inner.restore(blob).py()?,
            Some(e) => self.inner.restore_env(e, blob).py()?,
        };
        let (m, n, d) = (self.inner.num_envs(), self.inner.n_drones(), self.inner.obs_dim());
        self.own_obs(py);
        let mut obs = self.obs.bind(py).readwrite();
        let o = obs.as_slice_mut().expect("own buffer is contiguous");
        for e in env_index.map_or(0..m, |e| e..e + 1) {
            let w = self.inner.world(e).py()?;
            if w.phase() != swarmcover::world::Phase::NeedsReset {
                w.observe_all(&mut o[e * n * d..(e + 1) * n * d]);
            }
        }
        self.fill_active(py, env_index.map_or(0..m, |e| e..e + 1))?;
        Ok(PyBytes::new(py, &shell))
    }
}

impl PyBatchWorld {
    /// `step` writing the observations into `obs` (an (M, N, D) buffer of this batch).
    fn step_writing(&mut self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, f32>, obs: &Bound<'_, PyArray3<f32>>) -> PyResult<()> {
        let (m, n) = (self.inner.num_envs(), self.inner.n_drones());
        let shape = actions.shape().to_vec();
        if shape != [m, n, 3] && shape != [m * n, 3] {
            return Err(to_py_err(swarmcover::Error::argument("actions", format!("expected shape ({m}, {n}, 3) or ({}, 3), got {shape:?}", m * n))));
        }
        // `as_slice` also accepts Fortran-ordered arrays (memory not in the engine's row-major
        // order: issue 13 found an F-ordered batch read transposed), so only C order is
        // borrowed; anything else is copied in logical order.
        let a: &[f32] = match actions.as_slice() {
            Ok(s) if actions.is_c_contiguous() => s,
            _ => {
                self.scratch.clear();
                self.scratch.extend(actions.as_array().iter().copied());
                &self.scratch
            }
        };
        let mut obs = obs.readwrite();
        let mut tobs = self.terminal_obs.bind(py).readwrite();
        let mut rew = self.reward.bind(py).readwrite();
        let mut agent_rew = self.agent_reward.bind(py).readwrite();
        let mut term = self.terminated.bind(py).readwrite();
        let mut trunc = self.truncated.bind(py).readwrite();
        let mut cov = self.coverage.bind(py).readwrite();
        let buf = StepBuffers {
            obs: obs.as_slice_mut().expect("contiguous"),
            terminal_obs: tobs.as_slice_mut().expect("contiguous"),
            reward: rew.as_slice_mut().expect("contiguous"),
            agent_reward: agent_rew.as_slice_mut().expect("contiguous"),
            terminated: bool_as_u8(term.as_slice_mut().expect("contiguous")),
            truncated: bool_as_u8(trunc.as_slice_mut().expect("contiguous")),
            coverage: cov.as_slice_mut().expect("contiguous"),
        };
        let inner = &mut self.inner;
        py.detach(|| inner.step(a, buf)).py()?;
        self.fill_active(py, 0..m)
    }

    /// An (M, N, D) buffer nothing else refers to: a free one of the pool, else a new one.
    fn spare_obs(&mut self, py: Python<'_>) -> Py<PyArray3<f32>> {
        // SAFETY: each pointer is a live object this list owns a reference to.
        let free = self.obs_pool.iter().position(|b| unsafe { pyo3::ffi::Py_REFCNT(b.as_ptr()) } == 1);
        match free {
            Some(i) => self.obs_pool.remove(i),
            None => {
                let (m, n, d) = (self.inner.num_envs(), self.inner.n_drones(), self.inner.obs_dim());
                PyArray3::zeros(py, [m, n, d], false).unbind()
            }
        }
    }

    /// Puts `buf` in the pool of spare buffers (the oldest leaves it past [`OBS_POOL_MAX`]).
    fn retire_obs(&mut self, buf: Py<PyArray3<f32>>) {
        self.obs_pool.push(buf);
        if self.obs_pool.len() > OBS_POOL_MAX {
            self.obs_pool.remove(0);
        }
    }

    /// Before an in-place write into `obs`: one `step_sub_envs` handed out is replaced by a
    /// copy of it, so the handed-out observations stay as they were.
    fn own_obs(&mut self, py: Python<'_>) {
        if !self.obs_lent {
            return;
        }
        let copy = self.spare_obs(py);
        copy.bind(py).readwrite().as_slice_mut().expect("own buffer is contiguous").copy_from_slice(self.obs.bind(py).readonly().as_slice().expect("own buffer is contiguous"));
        let handed = std::mem::replace(&mut self.obs, copy);
        self.retire_obs(handed);
        self.obs_lent = false;
    }

    /// Copies the environments' active masks into `active`.
    fn fill_active(&self, py: Python<'_>, envs: std::ops::Range<usize>) -> PyResult<()> {
        let n = self.inner.n_drones();
        let mut act = self.active.bind(py).readwrite();
        let a = act.as_slice_mut().expect("own buffer is contiguous");
        for e in envs {
            a[e * n..(e + 1) * n].copy_from_slice(self.inner.world(e).py()?.active());
        }
        Ok(())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBatchWorld>()?;
    Ok(())
}
