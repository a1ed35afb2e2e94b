//! `_engine.ReferenceController`: binding of the paper's reference controller
//! (`swarmcover-control`). Converts types and errors only.
//!
//! | controller error | Python |
//! |---|---|
//! | `ControlError::Engine` | as the engine's error (`ConfigError` with `.field`, …) |
//! | `ControlError::Config` | `ControlError` (`.kind = "config"`) |
//! | `ControlError::World` | `ControlError` (`.kind = "world"`) |
//! | `ControlError::Problem` | `ControlError` (`.kind = "problem"`) |
//! | `ControlError::Plan` | `PlanError`, a `ControlError` (`.kind = "plan"`) |

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use swarmcover_control::nmpc::{NmpcProblem, SolverSettings};
use swarmcover_control::{ControlError, ReferenceController, Variant};

use crate::errors::{control_err, control_err_of, to_py_err};
use crate::world::PyWorld;

fn ctl_err(e: ControlError) -> PyErr {
    let kind = match e {
        ControlError::Engine(e) => return to_py_err(e),
        ControlError::Config(_) => "config",
        ControlError::World(_) => "world",
        ControlError::Problem(_) => "problem",
        ControlError::Plan(_) => return control_err_of("PlanError", "plan", e.to_string()),
    };
    control_err(kind, e.to_string())
}

fn json_loads<'py>(py: Python<'py>, s: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (s,))
}

fn parse_variant(v: &str) -> PyResult<Variant> {
    match v {
        "reference" | "aware" | "bandwidth_aware" => Ok(Variant::BandwidthAware),
        "blind" => Ok(Variant::Blind),
        other => Err(to_py_err(swarmcover::Error::argument("variant", format!("must be \"reference\" or \"blind\", got {other:?}")))),
    }
}

/// The paper's reference controller (Algorithm 1 planner + per-drone NMPC) for one `World`.
///
/// `ReferenceController(world, variant="reference")`: `variant` is `"reference"` (reference
/// altitude H(b), the paper) or `"blind"` (fixed reference altitude). The world's config is used.
#[pyclass(name = "ReferenceController", module = "swarmcover._engine")]
pub struct PyReferenceController {
    inner: ReferenceController,
}

#[pymethods]
impl PyReferenceController {
    #[new]
    #[pyo3(signature = (world, variant = "reference"))]
    fn new(world: PyRef<'_, PyWorld>, variant: &str) -> PyResult<Self> {
        let v = parse_variant(variant)?;
        Ok(PyReferenceController { inner: ReferenceController::new(world.inner.config(), v).map_err(ctl_err)? })
    }

    /// `"reference"` or `"blind"`.
    #[getter]
    fn variant(&self) -> &'static str {
        match self.inner.variant() {
            Variant::BandwidthAware => "reference",
            Variant::Blind => "blind",
        }
    }

    /// `"tracking"` or `"recovery"`.
    #[getter]
    fn state(&self) -> &'static str {
        match self.inner.state() {
            swarmcover_control::machine::SwarmState::Tracking => "tracking",
            swarmcover_control::machine::SwarmState::Recovery => "recovery",
        }
    }

    /// Forces `"tracking"` or `"recovery"` for the next `act` (tests, benchmarks).
    fn set_state(&mut self, state: &str) -> PyResult<()> {
        let s = match state {
            "tracking" => swarmcover_control::machine::SwarmState::Tracking,
            "recovery" => swarmcover_control::machine::SwarmState::Recovery,
            other => return Err(to_py_err(swarmcover::Error::argument("state", format!("must be \"tracking\" or \"recovery\", got {other:?}")))),
        };
        self.inner.set_state(s);
        Ok(())
    }

    /// Forgets the episode (call after `world.reset`; `act` also detects a reset world).
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// Normalised actions (N, 3) float32 for the world's current state: feed them to `world.step`.
    fn act<'py>(&mut self, py: Python<'py>, world: PyRef<'py, PyWorld>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let w = &world.inner;
        let ctl = &mut self.inner;
        let a = py.detach(|| ctl.act(w)).map_err(ctl_err)?;
        let flat: Vec<f32> = a.iter().flatten().map(|&v| v as f32).collect();
        PyArray1::from_vec(py, flat).reshape([a.len(), 3])
    }

    /// `act` then `world.step` in one call; returns `(reward, terminated, truncated)`.
    fn step(&mut self, py: Python<'_>, mut world: PyRefMut<'_, PyWorld>) -> PyResult<(f64, bool, bool)> {
        let w = &mut world.inner;
        let ctl = &mut self.inner;
        let r = py.detach(|| -> Result<(f64, bool, bool), PyErrKind> {
            let a = ctl.act(w).map_err(PyErrKind::Ctl)?;
            let info = w.step(&a).map_err(PyErrKind::Engine)?;
            Ok((info.reward, info.terminated, info.truncated))
        });
        r.map_err(PyErrKind::into_py)
    }

    /// Runs the episode to its end (terminated or truncated) from `world.reset(seed)`, all in
    /// Rust without the GIL. Returns the number of steps.
    fn run_episode(&mut self, py: Python<'_>, mut world: PyRefMut<'_, PyWorld>, seed: u64) -> PyResult<u64> {
        let w = &mut world.inner;
        let ctl = &mut self.inner;
        let r = py.detach(|| -> Result<u64, PyErrKind> {
            w.reset(Some(seed));
            ctl.reset();
            loop {
                let a = ctl.act(w).map_err(PyErrKind::Ctl)?;
                let info = w.step(&a).map_err(PyErrKind::Engine)?;
                if info.terminated || info.truncated {
                    return Ok(w.step_count());
                }
            }
        });
        r.map_err(PyErrKind::into_py)
    }

    /// The controller's figures: state, steps in recovery, solver status counts, fallbacks,
    /// planner reference point, last p, turning flag, … (see `ControllerStats`).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = serde_json::to_value(self.inner.stats()).map_err(|e| to_py_err(swarmcover::Error::argument("stats", e.to_string())))?;
        if let Some(o) = v.as_object_mut() {
            o.insert("state".into(), serde_json::Value::from(self.state()));
            o.insert("variant".into(), serde_json::Value::from(self.variant()));
        }
        json_loads(py, &v.to_string())
    }

    /// Vertex count of the planner's explored polygon.
    fn explored_vertices(&self) -> usize {
        self.inner.explored_vertices()
    }

    /// `"decoupled"` (default: R_i in J_l/J_f from the predicted altitude, a parameter) or
    /// `"coupled"` (the paper's (13)/(16) literally: R_i from the decision altitude).
    fn set_formation_altitude(&mut self, mode: &str) -> PyResult<()> {
        let f = match mode {
            "decoupled" => swarmcover_control::FormationAltitude::Decoupled,
            "coupled" => swarmcover_control::FormationAltitude::Coupled,
            other => return Err(to_py_err(swarmcover::Error::argument("mode", format!("must be \"decoupled\" or \"coupled\", got {other:?}")))),
        };
        self.inner.set_formation_altitude(f);
        Ok(())
    }

    /// Whether the NMPC tries the dense active-set solver before Clarabel (default True; False:
    /// the previous path, unconstrained and box-only shortcuts then Clarabel).
    fn set_active_set(&mut self, on: bool) {
        self.inner.set_active_set(on);
    }

    /// Keep the NMPC problems/solutions of the last `act` (see `recorded`).
    fn set_recording(&mut self, on: bool) {
        self.inner.set_recording(on);
    }

    /// The last `act`'s per-drone problems and solutions as a list of
    /// `{"problem": {...}, "solution": {...}}` dicts (empty unless recording).
    fn recorded<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<serde_json::Value> = self.inner.recorded().iter().map(|(p, s)| serde_json::json!({"problem": p, "solution": s})).collect();
        json_loads(py, &serde_json::Value::from(v).to_string())
    }

    /// Solves a recorded problem (a dict or JSON string of `recorded()[i]["problem"]`) with
    /// `qp_iterations` Gauss–Newton QPs; returns the solution dict.
    #[staticmethod]
    #[pyo3(signature = (problem, qp_iterations = 1, tol = 1e-7, max_iter = 50, active_set = true))]
    fn solve_problem<'py>(py: Python<'py>, problem: &Bound<'py, PyAny>, qp_iterations: usize, tol: f64, max_iter: u32, active_set: bool) -> PyResult<Bound<'py, PyAny>> {
        let p = problem_from(py, problem)?;
        let s = SolverSettings { tol, max_iter, qp_iterations, step_tol: 1e-12, active_set };
        let sol = py.detach(|| p.solve(&s)).map_err(ctl_err)?;
        json_loads(py, &serde_json::to_string(&sol).expect("solution serialises"))
    }

    /// Times `solve` natively: for each problem (dicts or JSON strings) the median wall time of
    /// `repeats` solves with `qp_iterations` QPs, seconds. Parsing is outside the timing.
    #[staticmethod]
    #[pyo3(signature = (problems, qp_iterations = 1, repeats = 20, tol = 1e-7, max_iter = 50, active_set = true))]
    fn time_solves(py: Python<'_>, problems: Vec<Bound<'_, PyAny>>, qp_iterations: usize, repeats: usize, tol: f64, max_iter: u32, active_set: bool) -> PyResult<Vec<f64>> {
        let ps: Vec<NmpcProblem> = problems.iter().map(|p| problem_from(py, p)).collect::<PyResult<_>>()?;
        let s = SolverSettings { tol, max_iter, qp_iterations, step_tol: 1e-12, active_set };
        let reps = repeats.max(1);
        py.detach(|| {
            ps.iter()
                .map(|p| {
                    let mut t: Vec<f64> = (0..reps)
                        .map(|_| {
                            let t0 = std::time::Instant::now();
                            let r = p.solve(&s);
                            let dt = t0.elapsed().as_secs_f64();
                            r.map(|_| dt)
                        })
                        .collect::<Result<_, _>>()?;
                    t.sort_by(f64::total_cmp);
                    Ok(t[t.len() / 2])
                })
                .collect::<Result<Vec<f64>, ControlError>>()
        })
        .map_err(ctl_err)
    }

    /// The exact cost of a recorded problem at inputs `u` (3·N_c) and slacks.
    #[staticmethod]
    #[pyo3(signature = (problem, u, slack = None))]
    fn problem_cost(py: Python<'_>, problem: &Bound<'_, PyAny>, u: Vec<f64>, slack: Option<Vec<f64>>) -> PyResult<f64> {
        let p = problem_from(py, problem)?;
        p.validate().map_err(ctl_err)?;
        if u.len() != 3 * p.n_c {
            return Err(ctl_err(ControlError::Problem(format!("u must have {} entries", 3 * p.n_c))));
        }
        let slack = slack.unwrap_or_else(|| p.min_slack(&u));
        if slack.len() != p.n_slack {
            return Err(ctl_err(ControlError::Problem(format!("slack must have {} entries", p.n_slack))));
        }
        Ok(p.cost(&u, &slack))
    }
}

enum PyErrKind {
    Ctl(ControlError),
    Engine(swarmcover::Error),
}

impl PyErrKind {
    fn into_py(self) -> PyErr {
        match self {
            PyErrKind::Ctl(e) => ctl_err(e),
            PyErrKind::Engine(e) => to_py_err(e),
        }
    }
}

fn problem_from(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<NmpcProblem> {
    let text: String = if let Ok(s) = obj.extract::<String>() { s } else { py.import("json")?.call_method1("dumps", (obj,))?.extract()? };
    serde_json::from_str(&text).map_err(|e| ctl_err(ControlError::Problem(format!("cannot parse the problem: {e}"))))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyReferenceController>()?;
    Ok(())
}
