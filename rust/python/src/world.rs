//! `_engine.World`: one environment. Converts numpy arrays and Python values to the engine's
//! types and back; no simulation logic lives here.

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use swarmcover::config::ScenarioConfig;
use swarmcover::world::Phase;
use swarmcover::World;

use crate::errors::IntoPyResult;

/// One swarmcover environment (the Rust engine). Build it from a config JSON string; the Python
/// package's `swarmcover.config` turns files, dicts and keywords into that string.
#[pyclass(name = "World", module = "swarmcover._engine")]
pub struct PyWorld {
    pub(crate) inner: World,
}

fn rows_f64<'py, const K: usize>(py: Python<'py>, rows: &[[f64; K]]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), K]).expect("shape matches")
}

/// Reads an `(N, 3)` action array (any real dtype, any strides) into the engine's layout.
pub(crate) fn read_actions(actions: &PyArrayLike2<'_, f64, AllowTypeChange>, n: usize) -> PyResult<Vec<[f64; 3]>> {
    let shape = actions.shape();
    if shape != [n, 3] {
        return Err(crate::errors::to_py_err(swarmcover::Error::argument("actions", format!("expected shape ({n}, 3), got {shape:?}"))));
    }
    let a = actions.as_array();
    Ok((0..n).map(|k| [a[[k, 0]], a[[k, 1]], a[[k, 2]]]).collect())
}

// ----- conversions shared by `World` and `BatchWorld` (one engine world → numpy/JSON) -----

/// `state()` of one world as a new (state_dim,) float32 array.
pub(crate) fn state_array<'py>(py: Python<'py>, w: &World) -> Bound<'py, PyArray1<f32>> {
    let mut buf = vec![0f32; w.state_dim()];
    w.state_into(&mut buf);
    PyArray1::from_vec(py, buf)
}

/// The SPEC §4 metrics of one world as JSON.
pub(crate) fn metrics_json(w: &World) -> String {
    serde_json::to_string(&w.metrics()).expect("metrics serialise")
}

/// Positions of one world's drones, (N, 3) metres.
pub(crate) fn states_array<'py>(py: Python<'py>, w: &World) -> Bound<'py, PyArray2<f64>> {
    rows_f64(py, w.states())
}

/// A (height_px, width_px) uint8 image of one world's best-quality raster (row 0 north).
pub(crate) fn quality_image_array<'py>(py: Python<'py>, w: &World, width_px: usize, height_px: usize) -> PyResult<Bound<'py, PyArray2<u8>>> {
    if width_px == 0 || height_px == 0 || width_px > 8192 || height_px > 8192 {
        return Err(crate::errors::to_py_err(swarmcover::Error::argument("width_px/height_px", "must lie in [1, 8192]")));
    }
    let img = w.raster().quality_image(width_px, height_px);
    Ok(PyArray1::from_vec(py, img).reshape([height_px, width_px]).expect("shape matches"))
}

/// The observation layout of one world as `(name, start, stop, description)` tuples.
pub(crate) fn layout_tuples(w: &World) -> Vec<(&'static str, usize, usize, String)> {
    w.observation_layout().iter().map(|e| (e.name, e.start, e.start + e.len, e.description.clone())).collect()
}

fn ring_list(r: &swarmcover::map::Ring) -> Vec<[f64; 2]> {
    r.pts.clone()
}

/// A map as plain Python data (see `World.map_geometry`).
pub(crate) fn map_dict<'py>(py: Python<'py>, m: &swarmcover::map::Map) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("outline", ring_list(&m.outline))?;
    d.set_item("holes", m.holes.iter().map(ring_list).collect::<Vec<_>>())?;
    let zones = m
        .zones
        .iter()
        .map(|z| {
            let zd = PyDict::new(py);
            zd.set_item("polygon", ring_list(&z.ring))?;
            zd.set_item("height_m", z.height_m)?;
            Ok(zd)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("zones", zones)?;
    d.set_item("plain", m.plain)?;
    Ok(d)
}

#[pymethods]
impl PyWorld {
    /// `World(config_json)`: validates the config; raises `ConfigError` naming the field.
    #[new]
    fn new(config_json: &str) -> PyResult<Self> {
        let cfg = ScenarioConfig::from_json_str(config_json).py()?;
        Ok(PyWorld { inner: World::new(cfg).py()? })
    }

    /// The default config as JSON.
    #[staticmethod]
    fn default_config_json() -> String {
        ScenarioConfig::default().to_json_string()
    }

    /// Parses and validates a TOML config; returns it as JSON (all fields filled).
    #[staticmethod]
    fn config_toml_to_json(text: &str) -> PyResult<String> {
        Ok(ScenarioConfig::from_toml_str(text).py()?.to_json_string())
    }

    /// Validates a JSON config; returns it normalised (all fields filled).
    #[staticmethod]
    fn normalize_config_json(text: &str) -> PyResult<String> {
        Ok(ScenarioConfig::from_json_str(text).py()?.to_json_string())
    }

    /// The config of this world as JSON.
    fn config_json(&self) -> String {
        self.inner.config().to_json_string()
    }

    /// Starts an episode; the seed fixes the bandwidth field and everything after it.
    fn reset(&mut self, seed: u64) {
        self.inner.reset(Some(seed));
    }

    /// One step with normalised actions of shape (N, 3) (any real dtype; finite values outside
    /// [−1, 1] are clipped, NaN/inf raise `ActionError` with `.agent_index`). Returns
    /// `(reward, terminated, truncated)`.
    fn step(&mut self, actions: PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<(f64, bool, bool)> {
        let a = read_actions(&actions, self.inner.n_drones())?;
        let info = self.inner.step(&a).py()?;
        Ok((info.reward, info.terminated, info.truncated))
    }

    /// Each drone's reward of the last step under `reward.mode` (the team reward in the shared mode).
    #[getter]
    fn agent_rewards(&self) -> Vec<f64> {
        self.inner.agent_rewards().to_vec()
    }

    /// Observations of all agents, shape (N, obs_dim), float32 (a new array each call).
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let (n, d) = (self.inner.n_drones(), self.inner.obs_dim());
        let mut buf = vec![0f32; n * d];
        self.inner.observe_all(&mut buf);
        PyArray1::from_vec(py, buf).reshape([n, d]).expect("shape matches")
    }

    /// Global state for centralised critics, shape (state_dim,), float32.
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        state_array(py, &self.inner)
    }

    /// Team figures of the last step (reward, new area, quality gained, coverage, safety).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = self.inner.last_info();
        let d = PyDict::new(py);
        d.set_item("reward", i.reward)?;
        d.set_item("new_area_m2", i.new_area_m2)?;
        d.set_item("quality_gain_m2", i.quality_gain_m2)?;
        d.set_item("coverage", i.coverage_fraction)?;
        d.set_item("mean_quality", i.mean_quality)?;
        d.set_item("stitchable", i.stitchable)?;
        d.set_item("min_distance_m", if i.min_distance_m.is_finite() { Some(i.min_distance_m) } else { None })?;
        d.set_item("unsafe_pairs", i.unsafe_pairs)?;
        d.set_item("altitude_rms_error_m", i.altitude_rms_error_m)?;
        d.set_item("geofence_hits", i.geofence_hits)?;
        Ok(d)
    }

    /// One info dict per drone: the team figures of [`PyWorld::info`] (without the team reward)
    /// plus the drone's own `bandwidth_kbps`, `reference_altitude_m`, `altitude_error_m`,
    /// `quality`, `own_new_area_m2`, `own_quality_gain_m2`, `own_geofence_hit` and `reward` (its
    /// reward under `reward.mode`).
    fn agent_infos<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let team = self.info(py)?;
        team.del_item("reward")?;
        let w = &self.inner;
        (0..w.n_drones())
            .map(|k| {
                let d = team.copy()?;
                d.set_item(pyo3::intern!(py, "bandwidth_kbps"), w.bandwidth_kbps()[k])?;
                d.set_item(pyo3::intern!(py, "reference_altitude_m"), w.reference_altitudes_m()[k])?;
                d.set_item(pyo3::intern!(py, "altitude_error_m"), w.states()[k][2] - w.reference_altitudes_m()[k])?;
                d.set_item(pyo3::intern!(py, "quality"), w.qualities()[k])?;
                let (area, gain, hit) = w.agent_terms(k);
                d.set_item(pyo3::intern!(py, "own_new_area_m2"), area)?;
                d.set_item(pyo3::intern!(py, "own_quality_gain_m2"), gain)?;
                d.set_item(pyo3::intern!(py, "own_geofence_hit"), hit)?;
                d.set_item(pyo3::intern!(py, "reward"), w.agent_rewards()[k])?;
                d.set_item(pyo3::intern!(py, "active"), w.active()[k])?;
                Ok(d)
            })
            .collect()
    }

    /// The SPEC §4 metrics so far, as JSON.
    fn metrics_json(&self) -> String {
        metrics_json(&self.inner)
    }

    #[getter]
    fn n_drones(&self) -> usize {
        self.inner.n_drones()
    }
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }
    /// The observation layout: `[(name, start, stop, description), ...]` in order.
    fn observation_layout(&self) -> Vec<(&'static str, usize, usize, String)> {
        layout_tuples(&self.inner)
    }
    /// Names of the active scenario rules, in hook order.
    fn rule_names(&self) -> Vec<&'static str> {
        self.inner.rule_names()
    }
    /// This episode's map: `{"outline": [[x, y], ...], "holes": [[[x, y], ...], ...],
    /// "zones": [{"polygon": [[x, y], ...], "height_m": h}, ...], "plain": bool}`, metres
    /// (`height_m` is `inf` for a no-fly zone of all altitudes).
    fn map_geometry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        map_dict(py, self.inner.map())
    }
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }
    #[getter]
    fn step_count(&self) -> u64 {
        self.inner.step_count()
    }
    #[getter]
    fn time_s(&self) -> f64 {
        self.inner.time_s()
    }
    #[getter]
    fn max_cycles(&self) -> u64 {
        self.inner.max_cycles()
    }
    #[setter]
    fn set_max_cycles(&mut self, v: u64) -> PyResult<()> {
        self.inner.set_max_cycles(v).py()
    }
    /// "needs_reset", "running" or "done".
    #[getter]
    fn phase(&self) -> &'static str {
        match self.inner.phase() {
            Phase::NeedsReset => "needs_reset",
            Phase::Running => "running",
            Phase::Done => "done",
        }
    }
    #[getter]
    fn coverage(&self) -> f64 {
        self.inner.raster().covered_fraction()
    }
    /// Positions (N, 3): x, y, z in metres.
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        states_array(py, &self.inner)
    }
    /// (N,) whether each drone is in the mission (`[failures]` takes drones out).
    #[getter]
    fn active<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.inner.active())
    }
    /// The current leader's index (the lowest-index drone in the mission).
    #[getter]
    fn leader(&self) -> usize {
        self.inner.leader()
    }
    /// Measured positions (N, 3), metres: what observations and the reference controller see
    /// (equal to `states` unless `[wind]` adds a GPS error).
    #[getter]
    fn measured_states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_f64(py, self.inner.measured_states())
    }
    /// Velocities applied in the last step (N, 3), m/s.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_f64(py, self.inner.velocities())
    }
    /// Per-axis input bounds (N, 3), m/s.
    #[getter]
    fn u_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_f64(py, self.inner.u_max())
    }
    /// Footprints (N, 4): x0, y0, x1, y1 in metres.
    #[getter]
    fn footprints<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let r: Vec<[f64; 4]> = self.inner.footprints().iter().map(|f| [f.x0, f.y0, f.x1, f.y1]).collect();
        rows_f64(py, &r)
    }
    /// Available bandwidth at each drone (N,), kbit/s.
    #[getter]
    fn bandwidth_kbps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.bandwidth_kbps())
    }
    /// H(b) of (17) at each drone (N,), metres.
    #[getter]
    fn reference_altitudes_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.reference_altitudes_m())
    }
    /// Quality each drone streams at (N,).
    #[getter]
    fn qualities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.qualities())
    }
    /// Pairwise overlap fractions (N, N).
    #[getter]
    fn overlap<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.inner.n_drones();
        PyArray1::from_slice(py, &self.inner.geometry().overlap).reshape([n, n]).expect("shape matches")
    }
    /// Area width and height, metres.
    #[getter]
    fn area_size_m(&self) -> (f64, f64) {
        let b = self.inner.area().bounds();
        (b.width(), b.height())
    }
    /// Raster cell side, metres.
    #[getter]
    fn raster_cell_m(&self) -> f64 {
        self.inner.raster().cell_m()
    }

    /// Best quality per raster cell, (ny, nx) float32 in [0, 1] (0 = uncovered, NaN = not
    /// coverable: a hole, a no-fly zone, outside the outline), row 0 at y = 0.
    fn best_quality<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let r = self.inner.raster();
        let (nx, ny) = r.dims();
        let v: Vec<f32> =
            r.best_quality().iter().enumerate().map(|(i, &q)| if r.is_coverable(i) { q as f32 / 65535.0 } else { f32::NAN }).collect();
        PyArray1::from_vec(py, v).reshape([ny, nx]).expect("shape matches")
    }

    /// Step each raster cell was first covered at, (ny, nx) int64, −1 if never.
    fn first_step<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let r = self.inner.raster();
        let (nx, ny) = r.dims();
        let v: Vec<i64> = r.first_step().iter().map(|&s| if s == swarmcover::coverage::NEVER { -1 } else { s as i64 }).collect();
        PyArray1::from_vec(py, v).reshape([ny, nx]).expect("shape matches")
    }

    /// A (height_px, width_px) uint8 image of the best quality (row 0 = north).
    fn quality_image<'py>(&self, py: Python<'py>, width_px: usize, height_px: usize) -> PyResult<Bound<'py, PyArray2<u8>>> {
        quality_image_array(py, &self.inner, width_px, height_px)
    }

    /// Bandwidth sampled at the centres of an (ny, nx) grid over the area (row 0 at y = 0) at
    /// altitude `z_m` (default z_min; only the `cellular` field depends on it), kbit/s.
    #[pyo3(signature = (nx, ny, z_m = None))]
    fn bandwidth_grid<'py>(&self, py: Python<'py>, nx: usize, ny: usize, z_m: Option<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if nx == 0 || ny == 0 || nx > 4096 || ny > 4096 {
            return Err(crate::errors::to_py_err(swarmcover::Error::argument("nx/ny", "must lie in [1, 4096]")));
        }
        let z = z_m.unwrap_or(self.inner.config().drones.z_min_m);
        if !z.is_finite() || !(0.0..=1e4).contains(&z) {
            return Err(crate::errors::to_py_err(swarmcover::Error::argument("z_m", "must be finite and lie in [0, 1e4] m")));
        }
        Ok(PyArray1::from_vec(py, self.inner.bandwidth_grid_at(nx, ny, z)).reshape([ny, nx]).expect("shape matches"))
    }

    /// The whole episode state as a checked, versioned blob (`swarmcover.snapshot` format);
    /// `shell` is an opaque section kept for the caller (the Python env's own state).
    #[pyo3(signature = (shell = None))]
    fn snapshot<'py>(&self, py: Python<'py>, shell: Option<&[u8]>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.snapshot(shell.unwrap_or(&[])))
    }

    /// Restores a blob from `snapshot()` of a world with the same config and returns its shell
    /// section; a bad blob raises `ArgumentError` (`.name == "snapshot"`) and changes nothing.
    fn restore<'py>(&mut self, py: Python<'py>, blob: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let shell = self.inner.restore(blob).py()?;
        Ok(PyBytes::new(py, &shell))
    }

    /// Exact union area of the current footprints clipped to the area, m² (test oracle).
    fn exact_footprint_union_m2(&self) -> f64 {
        let b = self.inner.area().bounds();
        let rects: Vec<_> = self.inner.footprints().iter().filter_map(|f| f.intersection(&b)).collect();
        swarmcover::union_area::union_area_m2(&rects)
    }
}
