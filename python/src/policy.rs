//! A trained run's policies from Python, and the evaluation episodes of
//! `encircle eval` recorded step by step (what the bit-identity tests hold
//! a Python-driven episode against).

use crate::raw_env::Task;
use encircle::experiment::{record_eval_episode as record, Driver, Learners};
use encircle::nn::MlpCache;
use encircle::spec::load_file;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use encircle::error::Chain;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The deterministic policies (actors, no exploration noise) of a run:
/// `RUN/spec.ron` and `RUN/policies/`, as `encircle eval` loads them.
#[pyclass(unsendable, module = "encircle._encircle")]
pub struct Policy {
    learners: Learners,
    caches: Vec<MlpCache>,
    robots: usize,
}

#[pymethods]
impl Policy {
    #[new]
    fn load(run: PathBuf) -> PyResult<Self> {
        let file = run.join("spec.ron");
        if !file.is_file() {
            return Err(PyFileNotFoundError::new_err(format!("{}: no spec.ron: not a run directory", run.display())));
        }
        // As `encircle eval` does: nothing is read from a file that changed
        // after its run recorded it.
        encircle::experiment::intact::check_inputs(&run, &["spec.ron", "policies"]).map_err(|e| PyValueError::new_err(format!("cannot load the policies of {}: {}", run.display(), Chain(&e))))?;
        let spec = load_file(&file).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut learners = Learners::for_spec(&spec, 1);
        learners.load(&run.join("policies")).map_err(|e| PyFileNotFoundError::new_err(format!("cannot load the policies of {}: {}", run.display(), Chain(&e))))?;
        learners.set_training(false);
        let caches = learners.agents.iter().map(|a| a.act_scratch()).collect();
        Ok(Policy { robots: spec.world.robots, learners, caches })
    }

    /// Agent `agent`'s action (float32 (2,), in [-1, 1]) for its
    /// observation `obs` (float32, length `obs_dims[agent]`).
    fn act<'py>(&mut self, py: Python<'py>, agent: usize, obs: PyReadonlyArray1<'py, f32>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let k = self.learners.agents.len();
        let Some(a) = self.learners.agents.get(agent) else {
            return Err(PyValueError::new_err(format!("agent {agent}: this run has {k} learners")));
        };
        let d = a.dims().obs_dim;
        let obs = obs.as_slice().map_err(|_| PyValueError::new_err("obs: expected a contiguous float32 array"))?;
        if obs.len() != d {
            return Err(PyValueError::new_err(format!("obs of agent {agent}: expected length {d}, got {}", obs.len())));
        }
        let mut out = [0.0f32; 2];
        a.act(obs, &mut out, &mut self.caches[agent]);
        Ok(out.to_vec().into_pyarray(py))
    }

    #[getter]
    fn robots(&self) -> usize {
        self.robots
    }

    /// Learners: robots, then a learned target.
    #[getter]
    fn agents(&self) -> usize {
        self.learners.agents.len()
    }
}

fn driver(name: &str) -> PyResult<Driver> {
    match name {
        "learned" => Ok(Driver::Learned),
        "baseline" => Ok(Driver::Baseline),
        "do_nothing" => Ok(Driver::DoNothing),
        other => Err(PyValueError::new_err(format!("driver {other:?}: expected \"learned\", \"baseline\" or \"do_nothing\""))),
    }
}

/// Evaluation episode `episode` of the run `run` on `path` (default the
/// training motion), driven by `driver`, exactly as `encircle eval` scores
/// it: a dict of float64 arrays `robots` (steps + 1, robots, 2), `target`
/// and `target_vel` (steps + 1, 2), `mean_abs_e_rho` (steps + 1,), and the
/// episode's per-robot `final_abs_e_rho`/`_phi`/`_omega`, `collisions`,
/// `min_separation`, and `steps`, `enclosed`, `success`.
#[pyfunction]
#[pyo3(signature = (run, episode, driver_name = "learned", path = None))]
pub fn record_eval_episode<'py>(py: Python<'py>, run: PathBuf, episode: usize, driver_name: &str, path: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let d = driver(driver_name)?;
    let task = Task::load(&run, &[], path, None)?;
    let mut eps = record(&run, &task.spec, &task.motion, episode, &[d]).map_err(|e| PyValueError::new_err(format!("{}", Chain(&e))))?;
    let e = eps.pop().expect("one driver, one episode");
    let (t, n) = (e.steps.len(), task.robots());
    let out = PyDict::new(py);
    out.set_item("robots", Array3::from_shape_fn((t, n, 2), |(s, i, k)| if k == 0 { e.steps[s].robots[i].x } else { e.steps[s].robots[i].y }).into_pyarray(py))?;
    let pair = |f: &dyn Fn(usize) -> encircle::math::Vec2| Array2::from_shape_fn((t, 2), |(s, k)| if k == 0 { f(s).x } else { f(s).y }).into_pyarray(py);
    out.set_item("target", pair(&|s| e.steps[s].target.coords))?;
    out.set_item("target_vel", pair(&|s| e.steps[s].target_vel))?;
    out.set_item("mean_abs_e_rho", e.steps.iter().map(|s| s.mean_abs_e_rho).collect::<Vec<_>>().into_pyarray(py))?;
    let r = &e.summary.robots;
    out.set_item("final_abs_e_rho", r.iter().map(|x| x.final_abs_e_rho).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("final_abs_e_phi", r.iter().map(|x| x.final_abs_e_phi).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("final_abs_e_omega", r.iter().map(|x| x.final_abs_e_omega).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("cumulative_reward", r.iter().map(|x| x.cumulative_reward).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("collisions", r.iter().map(|x| x.collisions as i64).collect::<Vec<_>>().into_pyarray(py))?;
    out.set_item("steps", e.summary.steps)?;
    out.set_item("enclosed", e.summary.enclosed)?;
    out.set_item("success", e.summary.success)?;
    Ok(out)
}
