//! `encircle.evaluate`: a Python policy scored by the protocol of `encircle
//! eval`: the same seeded evaluation episodes, the baseline and do-nothing
//! controllers beside it, and the same `eval_*` files, the policy's
//! episodes in the `learned` rows.

use crate::raw_env::{agent_names, Task};
use encircle::baseline::{baseline_accels, BaselineGains};
use encircle::env::{Env, StepOutcome};
use encircle::experiment::{evaluate_with, Controller, ExperimentError, Learners};
use encircle::math::Vec2;
use numpy::PyArray1;
use pyo3::exceptions::{PyFileExistsError, PyRuntimeError, PyValueError};
use encircle::error::Chain;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

/// A Python callable `{agent: obs} -> {agent: action}` as a controller.
/// With a run's learners, those drive a learned target (as in `encircle
/// eval`) and the callable only the robots; else the callable drives every
/// agent. A Python exception stops the episode and is raised again as it
/// was.
struct PythonPolicy<'py> {
    py: Python<'py>,
    callable: Bound<'py, PyAny>,
    learners: Option<Learners>,
    /// A single-agent policy: it drives this agent alone, the others
    /// follow [`Solo::others`].
    solo: Option<Solo>,
    names: Vec<Bound<'py, PyString>>,
    obs: Vec<Vec<f32>>,
    error: Option<PyErr>,
}

/// `agent=`: the agent a single-agent policy drives, and what drives the
/// other robots (`SingleAgentEnv`'s `others`).
#[derive(Clone, Copy)]
pub struct Solo {
    agent: usize,
    baseline: bool,
}

impl Solo {
    /// `agent` (an agent name of `task`) and `others` (`"baseline"` or
    /// `"do_nothing"`).
    pub fn parse(task: &Task, agent: &str, others: &str) -> PyResult<Solo> {
        let names = agent_names(task);
        let Some(index) = names.iter().position(|n| n == agent) else {
            return Err(PyValueError::new_err(format!("agent: {agent:?} is not one of {names:?}")));
        };
        let baseline = match others {
            "baseline" => true,
            "do_nothing" => false,
            _ => return Err(PyValueError::new_err(format!("others: expected \"baseline\" or \"do_nothing\", got {others:?}"))),
        };
        Ok(Solo { agent: index, baseline })
    }
}

impl PythonPolicy<'_> {
    /// A single-agent policy's step: the other robots from the baseline
    /// (or zero), a learned target from the run's learners (or zero) unless
    /// it is the agent, and the agent from `policy(obs) -> action`.
    fn solo_actions(&mut self, solo: Solo, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) -> PyResult<()> {
        if solo.baseline {
            baseline_accels(&env.world().state, env.formation(), env.spec(), &BaselineGains::default(), robots);
        } else {
            robots.iter_mut().for_each(|a| *a = Vec2::zeros());
        }
        if self.learners.is_none() {
            *target = Vec2::zeros();
        }
        let i = solo.agent;
        env.observe(i, &mut self.obs[i]);
        let out = self.callable.call1((PyArray1::from_slice(self.py, &self.obs[i]),))?;
        let name = &self.names[i];
        let a = crate::raw_env::action_pair(&out).map_err(|why| PyValueError::new_err(format!("policy: action of '{name}': {why}")))?;
        let acc = env.accel(i, &a);
        if i < robots.len() { robots[i] = acc } else { *target = acc }
        Ok(())
    }

    fn actions(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) -> PyResult<()> {
        if let Some(solo) = self.solo {
            return self.solo_actions(solo, env, robots, target);
        }
        let n = robots.len();
        let drives_target = self.learners.is_none() && self.names.len() > n;
        let agents = if drives_target { self.names.len() } else { n };
        let obs = PyDict::new(self.py);
        for i in 0..agents {
            env.observe(i, &mut self.obs[i]);
            obs.set_item(&self.names[i], PyArray1::from_slice(self.py, &self.obs[i]))?;
        }
        let out = self.callable.call1((obs,))?;
        let out = out.cast::<PyDict>().map_err(|_| PyValueError::new_err("policy: expected it to return a dict {agent: action}"))?;
        for i in 0..agents {
            let name = &self.names[i];
            let Some(v) = out.get_item(name)? else {
                return Err(PyValueError::new_err(format!("policy: returned no action for '{name}'")));
            };
            let a: [f32; 2] = crate::raw_env::action_pair(&v).map_err(|why| PyValueError::new_err(format!("policy: action of '{name}': {why}")))?;
            let acc = env.accel(i, &a);
            if i < n { robots[i] = acc } else { *target = acc }
        }
        Ok(())
    }
}

impl Controller for PythonPolicy<'_> {
    fn start_episode(&mut self) {
        if let Some(l) = &mut self.learners {
            l.start_episode();
        }
    }

    fn act(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) {
        if let Some(l) = &mut self.learners {
            l.act(env, robots, target);
        }
        if self.error.is_none() {
            if let Err(e) = self.actions(env, robots, target) {
                self.error = Some(e);
            }
        }
        if self.error.is_some() {
            robots.iter_mut().for_each(|a| *a = Vec2::zeros());
        }
    }

    fn observe(&mut self, _env: &Env<'_>, _outcome: &StepOutcome) -> Result<(), ExperimentError> {
        match &self.error {
            Some(e) => Err(ExperimentError::Controller(format!("the Python policy failed: {e}"))),
            None => Ok(()),
        }
    }
}

/// Scores `policy` on `episodes` evaluation episodes (default the spec's
/// `eval.episodes`) of `spec` (a spec file or a run directory; a run's
/// learners drive a learned target) on `path`, writing the `eval_<path>*`
/// files of `encircle eval` into `out` (created, with the resolved
/// `spec.ron` and a manifest). Returns the three controllers' aggregate
/// rows as dicts.
#[pyfunction]
#[pyo3(signature = (policy, spec, out, episodes = None, path = None, overrides = Vec::new(), agent = None, others = "baseline"))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate<'py>(py: Python<'py>, policy: Bound<'py, PyAny>, spec: PathBuf, out: PathBuf, episodes: Option<usize>, path: Option<&str>, overrides: Vec<String>, agent: Option<&str>, others: &str) -> PyResult<Vec<Bound<'py, PyDict>>> {
    check_callable(&policy)?;
    let task = Task::load(&spec, &overrides, path, None)?;
    let solo = agent.map(|a| Solo::parse(&task, a, others)).transpose()?;
    let learners = if spec.join("policies").is_dir() {
        // A run's learners drive the target: verified before they are read.
        encircle::experiment::intact::check_inputs(&spec, &["spec.ron", "policies"]).map_err(|e| PyValueError::new_err(format!("cannot load the policies of {}: {}", spec.display(), Chain(&e))))?;
        let mut l = Learners::for_spec(&task.spec, 1);
        l.load(&spec.join("policies")).map_err(|e| PyValueError::new_err(format!("cannot load the policies of {}: {}", spec.display(), Chain(&e))))?;
        l.set_training(false);
        Some(l)
    } else {
        None
    };
    write_spec(&out, &task)?;
    let episodes = episodes.unwrap_or(task.spec.eval.episodes);
    score(py, policy, &task, learners, solo, &out, episodes)
}

fn check_callable(policy: &Bound<'_, PyAny>) -> PyResult<()> {
    if !policy.is_callable() {
        return Err(PyValueError::new_err("policy: expected a callable {agent: obs} -> {agent: action}"));
    }
    Ok(())
}

/// Runs `policy` on `task`'s evaluation episodes into `out` and returns the
/// controllers' aggregate rows as dicts.
fn score<'py>(py: Python<'py>, policy: Bound<'py, PyAny>, task: &Task, learners: Option<Learners>, solo: Option<Solo>, out: &Path, episodes: usize) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let dims = encircle::env::observation_dims(&task.spec);
    let names = agent_names(task).iter().map(|n| PyString::intern(py, n)).collect();
    let mut ctl = PythonPolicy { py, callable: policy, learners, solo, names, obs: dims.iter().map(|&d| vec![0.0; d]).collect(), error: None };
    let result = evaluate_with(out, &task.spec, &task.motion, &task.label, episodes, &mut ctl);
    if let Some(e) = ctl.error.take() {
        return Err(e);
    }
    let rows = result.map_err(|e| PyRuntimeError::new_err(format!("{}", Chain(&e))))?;
    rows.iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("path", &task.label)?;
            d.set_item("controller", r.driver.name())?;
            d.set_item("episodes", r.episodes)?;
            d.set_item("abs_e_rho", r.abs_e_rho)?;
            d.set_item("abs_e_phi", r.abs_e_phi)?;
            d.set_item("abs_e_omega", r.abs_e_omega)?;
            d.set_item("success_rate", r.success_rate)?;
            d.set_item("enclosure_rate", r.enclosure_rate)?;
            d.set_item("collisions_per_episode", r.collisions_per_episode)?;
            d.set_item("min_separation", r.min_separation)?;
            Ok(d)
        })
        .collect()
}

fn study_error(e: encircle::study::StudyError) -> PyErr {
    PyValueError::new_err(format!("{}", Chain(&e)))
}

/// The cells of the study file `study` (see `encircle study --list`), each
/// a dict: `index`, `name`, `group`, `variant`, `seed`, `spec_file`,
/// `overrides` (the `--set` list that resolves `spec_file` to the cell's
/// spec, for `parallel_env`), `trained_by` (`None`: encircle trains it),
/// `eval_paths` (the evaluations the cell carries) and `eval_episodes`.
#[pyfunction]
#[pyo3(signature = (study, paper_scale = false))]
pub fn study_cells(py: Python<'_>, study: PathBuf, paper_scale: bool) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let (plan, cells) = encircle::study::load_study_at(&study, paper_scale).map_err(study_error)?;
    cells
        .iter()
        .map(|c| {
            let d = PyDict::new(py);
            d.set_item("index", c.index)?;
            d.set_item("name", &c.name)?;
            d.set_item("group", c.group())?;
            d.set_item("variant", &c.variant)?;
            d.set_item("seed", c.seed)?;
            d.set_item("spec_file", c.spec_file.display().to_string())?;
            d.set_item("overrides", &c.overrides)?;
            d.set_item("trained_by", &c.trained_by)?;
            d.set_item("eval_paths", encircle::study::eval_labels(&plan.eval, c))?;
            d.set_item("eval_episodes", plan.eval.episodes.unwrap_or(c.spec.eval.episodes))?;
            Ok(d)
        })
        .collect()
}

/// Writes every evaluation that cell `cell` of the study `study` carries
/// (its training motion and the plan's paths its spec defines, the plan's
/// episodes) with `policy` into `out/cells/<name>/`, the layout `encircle
/// study --out out` writes, so that `encircle report out` decides claims
/// on it. Only a cell of a variant with `trained_by` (trained outside
/// encircle) is taken. Evaluations already recorded in the cell's
/// manifest are skipped. Returns every aggregate row written, with its
/// `path`.
#[pyfunction]
#[pyo3(signature = (policy, study, cell, out, paper_scale = false))]
pub fn evaluate_cell<'py>(py: Python<'py>, policy: Bound<'py, PyAny>, study: PathBuf, cell: usize, out: PathBuf, paper_scale: bool) -> PyResult<Vec<Bound<'py, PyDict>>> {
    check_callable(&policy)?;
    let (plan, cells) = encircle::study::load_study_at(&study, paper_scale).map_err(study_error)?;
    let c = cells.get(cell).ok_or_else(|| PyValueError::new_err(format!("{}: no cell {cell}; the study has cells 0..{}", study.display(), cells.len().saturating_sub(1))))?;
    if c.trained_here() {
        return Err(PyValueError::new_err(format!(
            "cell {cell} ({}) is trained by encircle (its variant has no trained_by): `encircle study {} --out {} --cell {cell}` trains and evaluates it",
            c.name,
            study.display(),
            out.display()
        )));
    }
    let dir = c.dir(&out);
    encircle::study::ensure_same_spec(c, &dir).map_err(study_error)?;
    let episodes = plan.eval.episodes.unwrap_or(c.spec.eval.episodes);
    let mut rows = Vec::new();
    let missing = encircle::study::missing_evaluations(c, &out, &plan.eval).map_err(study_error)?;
    for (label, motion) in missing {
        let motion = motion.clone();
        let task = Task { spec: c.spec.clone(), motion, label };
        write_spec(&dir, &task)?;
        rows.extend(score(py, policy.clone(), &task, None, None, &dir, episodes)?);
    }
    Ok(rows)
}

/// `out/spec.ron`: written if absent; an existing one must be this task's
/// spec, so that evaluations of different specs never share a directory.
fn write_spec(out: &std::path::Path, task: &Task) -> PyResult<()> {
    std::fs::create_dir_all(out).map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", out.display())))?;
    let text = encircle::spec::to_ron_string(&task.spec);
    let file = out.join("spec.ron");
    match std::fs::read_to_string(&file) {
        Ok(old) if old == text => Ok(()),
        Ok(_) => Err(PyFileExistsError::new_err(format!("{}: holds another spec; evaluate into a fresh directory", file.display()))),
        Err(_) => encircle::experiment::write_atomic(&file, text.as_bytes()).map_err(|e| PyRuntimeError::new_err(format!("{}", Chain(&e)))),
    }
}
