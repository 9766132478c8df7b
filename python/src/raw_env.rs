//! One task driven from Python: [`Task`] (a spec, its overrides and the
//! target path) and [`RawEnv`] (an [`Env`] with the episode bookkeeping a
//! Python caller needs: reset before the first step, no step after the end).

use encircle::baseline::{baseline_accels, BaselineGains};
use encircle::env::{observation_dims, Env, StepOutcome};
use encircle::experiment::{eval_steps, Driver, StepRecorder};
use encircle::math::Vec2;
use encircle::rng::{env_stream, eval_stream};
use encircle::spec::{load_file_with, parse_with_overrides, Override, Spec, TargetMotion};
use numpy::ndarray::{Array2, ArrayView2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::intern;
use encircle::error::Chain;
use crate::snapshot::{self, EpisodeLog};
use encircle::codec::{Reader, Writer};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};

/// A spec file (or a run directory's `spec.ron`) with `--set`-style
/// overrides and the target path the episodes run on.
#[derive(Clone)]
pub struct Task {
    pub spec: Spec,
    pub motion: TargetMotion,
    /// `train`, or the name of one of the spec's `eval.paths`.
    pub label: String,
}

impl Task {
    /// Loads `spec` (a file, a run directory holding `spec.ron`, or the
    /// name of a packaged task: `sim1_priority`, `sim1_priority_v0`, see
    /// [`crate::tasks`]), applies `overrides` (`field.path=value`) and
    /// `seed`, and picks the target path `path` (`None` or `"train"`: the
    /// training motion).
    pub fn load(spec: &Path, overrides: &[String], path: Option<&str>, seed: Option<u64>) -> PyResult<Task> {
        let file = if spec.is_dir() { spec.join("spec.ron") } else { spec.to_path_buf() };
        let parsed: Vec<Override> = overrides.iter().map(|o| Override::parse_set(o)).collect::<Result<_, _>>().map_err(|e| PyValueError::new_err(format!("overrides: {e}")))?;
        let (mut spec, file) = if file.is_file() {
            (load_file_with(&file, &parsed).map_err(|e| PyValueError::new_err(e.to_string()))?, file.display().to_string())
        } else {
            let Some(task) = crate::tasks::find(&spec.to_string_lossy())? else {
                return Err(PyFileNotFoundError::new_err(format!("{}: no such spec file, nor a packaged task (encircle.tasks() lists them)", file.display())));
            };
            let file = format!("{} (packaged as {})", task.file, task.versioned());
            (parse_with_overrides(task.text, &file, &parsed).map_err(|e| PyValueError::new_err(e.to_string()))?, file)
        };
        if let Some(seed) = seed {
            spec.seed = seed;
        }
        Task::with_path(spec, path, &file)
    }

    /// `spec` on the target path `path` (`None` or `"train"`: its training
    /// motion); `file` names the spec in errors.
    pub fn with_path(spec: Spec, path: Option<&str>, file: &str) -> PyResult<Task> {
        let (motion, label) = match path {
            None | Some("train") => (spec.target_motion.clone(), "train".to_string()),
            Some(name) => {
                let m = spec.eval.path_motion(name).map_err(|why| PyValueError::new_err(format!("{file}: {why} (or \"train\")")))?;
                (m.clone(), name.to_string())
            }
        };
        Ok(Task { spec, motion, label })
    }

    /// Training episodes: one stream for the whole run, as `encircle
    /// train` draws its spawns (episode k after k - 1 resets).
    pub fn train_env(&self, seed: u64) -> Env<'static> {
        Env::owning(self.spec.clone(), &self.motion, env_stream(seed), self.spec.episode.steps)
    }

    /// Evaluation episode `k` of a run seeded `seed`: the episode `encircle
    /// eval` scores as number `k`.
    pub fn eval_env(&self, seed: u64, k: u32) -> Env<'static> {
        Env::owning(self.spec.clone(), &self.motion, eval_stream(seed, k), eval_steps(&self.spec))
    }

    pub fn robots(&self) -> usize {
        self.spec.world.robots
    }

    pub fn learned_target(&self) -> bool {
        self.motion.is_learned()
    }

    pub fn agents(&self) -> usize {
        self.robots() + self.learned_target() as usize
    }
}

/// Checks that `a` has shape `(rows, 2)`, naming `what`.
pub fn check_pairs(what: &str, shape: &[usize], rows: usize) -> PyResult<()> {
    if shape != [rows, 2] {
        return Err(PyValueError::new_err(format!("{what}: expected shape ({rows}, 2), got {}", shape_tuple(shape))));
    }
    Ok(())
}

/// Steps `env` once: robots from `accels` (m/s^2, exactly as a hand-written
/// controller gives them) if given, else from their actions; a learned
/// target always from its action (row `robots`). Non-finite actions are
/// refused here, by agent name; non-finite accelerations by `Env::step`,
/// both before the world moves. The step's accelerations (robots, then the
/// target) are appended to `log`, the episode's commands.
pub fn step_env(env: &mut Env<'static>, actions: ArrayView2<'_, f32>, accels: Option<ArrayView2<'_, f64>>, log: &mut Vec<Vec2>) -> Result<StepOutcome, String> {
    let n = env.spec().world.robots;
    let base = log.len();
    // The accelerations go into the episode's log (crate::snapshot); a
    // refused action takes its step's back out.
    let refuse = |log: &mut Vec<Vec2>, why: String| {
        log.truncate(base);
        Err(why)
    };
    for i in 0..n {
        let a = match &accels {
            Some(acc) => Vec2::new(acc[[i, 0]], acc[[i, 1]]),
            None => {
                let (x, y) = (actions[[i, 0]], actions[[i, 1]]);
                if !(x.is_finite() && y.is_finite()) {
                    return refuse(log, format!("the action of robot_{i} is not finite ({x}, {y})"));
                }
                env.accel(i, &[x, y])
            }
        };
        log.push(a);
    }
    let target = if env.agents() > n {
        let (x, y) = (actions[[n, 0]], actions[[n, 1]]);
        if !(x.is_finite() && y.is_finite()) {
            return refuse(log, format!("the action of target is not finite ({x}, {y})"));
        }
        env.accel(n, &[x, y])
    } else {
        Vec2::zeros()
    };
    log.push(target);
    env.step(&log[base..base + n], target).map_err(|e| format!("{}", Chain(&e)))
}

/// Every agent's observation into row `agent` of `out` (robots first).
pub fn observe_rows(env: &Env<'static>, robots: &mut [f32], target: Option<&mut [f32]>) {
    let n = env.spec().world.robots;
    let d = robots.len() / n;
    for (i, row) in robots.chunks_mut(d).enumerate() {
        env.observe(i, row);
    }
    if let Some(t) = target {
        env.observe(n, t);
    }
}

/// The rewards of the last step: robots (eq. 20, + eq. 22 in Sim III),
/// then a learned target's (eq. 16 + eq. 21).
pub fn rewards(env: &Env<'static>, outcome: &StepOutcome, out: &mut [f64]) {
    let n = env.spec().world.robots;
    for (i, m) in env.metrics().iter().enumerate() {
        out[i] = m.reward.total;
    }
    if out.len() > n {
        out[n] = outcome.target_reward;
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Built, not reset yet.
    Fresh,
    Running,
    /// Terminated or truncated: only a reset may follow.
    Ended,
}

/// One encirclement task (see the module doc of `encircle.env`).
#[pyclass(unsendable, module = "encircle._encircle")]
pub struct RawEnv {
    task: Task,
    env: Env<'static>,
    seed: u64,
    phase: Phase,
    /// The episode's reset and commands: what a copy replays.
    log: EpisodeLog,
    last: StepOutcome,
    /// The episode so far, for `render` (only with `record=True`).
    recorder: Option<StepRecorder>,
    record: bool,
    /// The evaluation episode being played, if any.
    eval_episode: Option<u32>,
    /// `robot_0 .. robot_{n-1}` (and `target`), the PettingZoo agent names.
    names: Vec<Py<PyString>>,
    obs_buf: Vec<Vec<f32>>,
    act_buf: Array2<f32>,
    /// The caller's arrays of `bind()`.
    bound: Option<BoundArrays>,
}

/// The arrays `RawEnv.bind` keeps: actions read, observations and rewards
/// written at every `step_bound()`.
struct BoundArrays {
    actions: Py<PyArray2<f32>>,
    robot_obs: Py<PyArray2<f32>>,
    rewards: Py<PyArray1<f64>>,
    target_obs: Option<Py<PyArray1<f32>>>,
}

/// The bytes an array's elements span, `[lo, hi)` (for the overlap test).
fn byte_span<T: numpy::Element, D: numpy::ndarray::Dimension>(a: &Bound<'_, numpy::PyArray<T, D>>) -> (usize, usize) {
    let lo = a.data() as usize;
    (lo, lo + a.len() * std::mem::size_of::<T>())
}

/// Whether numpy lets the array be written.
fn writeable<T: numpy::Element, D: numpy::ndarray::Dimension>(a: &Bound<'_, numpy::PyArray<T, D>>) -> bool {
    // SAFETY: reads the flags field of a live array object (the Bound
    // keeps it alive).
    unsafe { (*a.as_array_ptr()).flags & numpy::npyffi::NPY_ARRAY_WRITEABLE != 0 }
}

/// A bound array that is borrowed elsewhere (e.g. the same array bound
/// twice, once read and once written).
fn borrow_error(what: &'static str) -> impl Fn(numpy::BorrowError) -> PyErr {
    move |e| PyValueError::new_err(format!("{what}: {e} (each bound array must be its own array)"))
}

#[pymethods]
impl RawEnv {
    #[new]
    #[pyo3(signature = (spec, overrides = Vec::new(), path = None, seed = None, record = false))]
    fn new(py: Python<'_>, spec: PathBuf, overrides: Vec<String>, path: Option<String>, seed: Option<u64>, record: bool) -> PyResult<Self> {
        let task = Task::load(&spec, &overrides, path.as_deref(), seed)?;
        let seed = task.spec.seed;
        Ok(RawEnv::from_task(py, task, seed, record, None))
    }

    /// The whole environment as bytes (see `crate::snapshot`): the task,
    /// the seed, the episode's reset and commands. `from_snapshot` gives
    /// an environment that goes on bit for bit as this one; arrays given to
    /// `bind()` are not part of it (bind them to the copy again).
    fn snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        let mut w = Writer::default();
        snapshot::write_task(&mut w, b"RENV", &self.task);
        w.u64(self.seed);
        w.u64(self.record as u64);
        w.u64(match self.phase {
            Phase::Fresh => 0,
            Phase::Running => 1,
            Phase::Ended => 2,
        });
        w.u64(self.eval_episode.map_or(0, |k| k as u64 + 1));
        self.log.write(&mut w, &self.env);
        pyo3::types::PyBytes::new(py, &w.bytes)
    }

    /// The environment `snapshot()` saved.
    #[classmethod]
    fn from_snapshot(_cls: &Bound<'_, pyo3::types::PyType>, py: Python<'_>, bytes: &[u8]) -> PyResult<Self> {
        let mut r = Reader::new(bytes);
        let task = snapshot::read_task(&mut r, b"RENV")?;
        let head = (|| -> Result<_, encircle::codec::DecodeError> {
            let seed = r.u64("the seed")?;
            let record = r.u64("the record flag")? == 1;
            let phase = match r.u64("the phase")? {
                0 => Phase::Fresh,
                1 => Phase::Running,
                2 => Phase::Ended,
                x => return r.fail(format!("phase {x}, expected 0, 1 or 2")),
            };
            let k = r.u64("the evaluation episode")?;
            let eval_episode = if k == 0 { None } else { Some(u32::try_from(k - 1).or_else(|_| r.fail(format!("evaluation episode {}", k - 1)))?) };
            Ok((seed, record, phase, eval_episode))
        })();
        let (seed, record, phase, eval_episode) = head.map_err(snapshot::decode_error)?;
        let mut raw = RawEnv::from_task(py, task, seed, record, eval_episode);
        let (recorder, last) = (&mut raw.recorder, &mut raw.last);
        raw.log = EpisodeLog::restore(&mut r, &mut raw.env, |env, outcome| match outcome {
            None => *recorder = record.then(|| start_recorder(env, eval_episode)),
            Some(o) => {
                *last = o;
                record_step(recorder, env);
            }
        })
        .map_err(snapshot::decode_error)?;
        snapshot::finish(&r)?;
        raw.phase = phase;
        Ok(raw)
    }

    /// Pickling and `copy.deepcopy`: `from_snapshot(snapshot())`.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let restore = slf.get_type().getattr(intern!(slf.py(), "from_snapshot"))?;
        Ok((restore, (slf.borrow().snapshot(slf.py()),)))
    }

    /// The global state (float32, `state_dim` entries; the layout of
    /// `encircle.EncircleParallelEnv.state`).
    fn global_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.require_started("state()")?;
        let mut out = Vec::with_capacity(crate::state::state_dim(&self.task.spec, &self.task.motion));
        crate::state::global_state(&self.env, &self.task.motion, &mut out);
        Ok(out.into_pyarray(py))
    }

    /// `(low, high)` of `global_state()`, entry by entry (float32).
    fn state_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        crate::state::state_bounds(&self.task.spec, &self.task.motion)
    }

    /// Starts an episode. `eval_episode=k`: evaluation episode `k` of the
    /// run seeded `seed` (default the spec's), as `encircle eval` runs it.
    /// Otherwise the next training episode; `seed`, or coming back from an
    /// evaluation episode, restarts the training stream from the seed.
    #[pyo3(signature = (seed = None, eval_episode = None))]
    fn reset(&mut self, seed: Option<u64>, eval_episode: Option<u32>) -> PyResult<()> {
        if let Some(s) = seed {
            self.seed = s;
        }
        match eval_episode {
            Some(k) => self.env = self.task.eval_env(self.seed, k),
            None if seed.is_some() || self.eval_episode.is_some() => self.env = self.task.train_env(self.seed),
            None => {}
        }
        self.log.reset(&mut self.env).map_err(|e| PyRuntimeError::new_err(format!("reset: {}", Chain(&e))))?;
        self.phase = Phase::Running;
        self.eval_episode = eval_episode;
        self.last = StepOutcome::default();
        self.recorder = self.record.then(|| start_recorder(&self.env, eval_episode));
        Ok(())
    }

    /// One step. `actions`: float32, shape (agents, 2), each in [-1, 1]
    /// (clipped to the unit disc, times the body's `max_accel`).
    /// `accelerations`: float64, shape (robots, 2), m/s^2, replaces the
    /// robots' actions (the baseline's commands, bit for bit). Returns
    /// (rewards float64 (agents,), terminated, truncated).
    #[pyo3(signature = (actions, accelerations = None))]
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray2<'py, f32>, accelerations: Option<PyReadonlyArray2<'py, f64>>) -> PyResult<(Bound<'py, PyArray1<f64>>, bool, bool)> {
        self.require_running()?;
        check_pairs("actions", actions.shape(), self.task.agents())?;
        if let Some(a) = &accelerations {
            check_pairs("accelerations", a.shape(), self.task.robots())?;
        }
        let acc = accelerations.as_ref().map(|a| a.as_array());
        let outcome = step_env(&mut self.env, actions.as_array(), acc, &mut self.log.commands).map_err(|e| PyValueError::new_err(format!("step {}: {e}", self.env.steps_taken() + 1)))?;
        self.after_step(outcome);
        let mut r = vec![0.0; self.task.agents()];
        rewards(&self.env, &outcome, &mut r);
        Ok((r.into_pyarray(py), outcome.terminated, outcome.truncated))
    }

    /// `step` without allocating: the robots' observations into `robot_obs`
    /// (float32, C-contiguous, (robots, obs_dim)), a learned target's into
    /// `target_obs` ((target_obs_dim,)), the rewards into `rewards` (float64,
    /// (agents,)); returns (terminated, truncated). For loops that reuse
    /// their arrays.
    #[pyo3(signature = (actions, robot_obs, rewards, target_obs = None))]
    fn step_into<'py>(&mut self, actions: PyReadonlyArray2<'py, f32>, mut robot_obs: numpy::PyReadwriteArray2<'py, f32>, mut rewards: numpy::PyReadwriteArray1<'py, f64>, target_obs: Option<numpy::PyReadwriteArray1<'py, f32>>) -> PyResult<(bool, bool)> {
        let mut target_obs = target_obs;
        self.step_arrays(&actions, &mut robot_obs, &mut rewards, target_obs.as_mut())
    }

    /// Binds the arrays of `step_into` to this environment once: then
    /// `step_bound()` steps with the actions the caller wrote into
    /// `actions` (float32, (agents, 2)) and writes the observations and
    /// rewards into the others, with no argument to convert per step (the
    /// cheapest step from Python). `observe_bound()` fills the observation
    /// arrays after a `reset()`. The shapes are checked here and again at
    /// every step (an array can be reshaped in place).
    #[pyo3(signature = (actions, robot_obs, rewards, target_obs = None))]
    fn bind(&mut self, actions: Bound<'_, PyArray2<f32>>, robot_obs: Bound<'_, PyArray2<f32>>, rewards: Bound<'_, PyArray1<f64>>, target_obs: Option<Bound<'_, PyArray1<f32>>>) -> PyResult<()> {
        check_pairs("actions", actions.shape(), self.task.agents())?;
        self.check_outputs(&robot_obs, &rewards, target_obs.as_ref())?;
        let mut spans = vec![("actions", byte_span(&actions), true), ("robot_obs", byte_span(&robot_obs), writeable(&robot_obs)), ("rewards", byte_span(&rewards), writeable(&rewards))];
        if let Some(t) = &target_obs {
            spans.push(("target_obs", byte_span(t), writeable(t)));
        }
        for (k, (what, (lo, hi), w)) in spans.iter().enumerate() {
            if !w {
                return Err(PyValueError::new_err(format!("{what}: the array is read-only")));
            }
            if let Some((other, _, _)) = spans[..k].iter().find(|(_, (l, h), _)| l < hi && lo < h) {
                return Err(PyValueError::new_err(format!("{what} and {other} share memory: bind arrays of their own")));
            }
        }
        if !actions.is_c_contiguous() {
            return Err(PyValueError::new_err("actions: expected a C-contiguous array"));
        }
        self.bound = Some(BoundArrays { actions: actions.unbind(), robot_obs: robot_obs.unbind(), rewards: rewards.unbind(), target_obs: target_obs.map(Bound::unbind) });
        Ok(())
    }

    /// `step_into` on the arrays given to `bind()`.
    fn step_bound(&mut self, py: Python<'_>) -> PyResult<(bool, bool)> {
        let b = self.bound.as_ref().ok_or_else(|| PyRuntimeError::new_err("step_bound() before bind(): bind the arrays first"))?;
        let (actions, robot_obs, rewards) = (b.actions.bind(py).clone(), b.robot_obs.bind(py).clone(), b.rewards.bind(py).clone());
        let target_obs = b.target_obs.as_ref().map(|t| t.bind(py).clone());
        // An array can be reshaped, re-ordered or made read-only after
        // bind(): the same checks as step_into's, every step.
        self.require_running()?;
        check_pairs("actions", actions.shape(), self.task.agents())?;
        self.check_outputs(&robot_obs, &rewards, target_obs.as_ref())?;
        if !actions.is_c_contiguous() || ![&robot_obs].iter().all(|a| writeable(a)) || !writeable(&rewards) || !target_obs.as_ref().is_none_or(writeable) {
            return Err(PyValueError::new_err("bound arrays: no longer C-contiguous or writeable; bind() them again"));
        }
        // SAFETY: the GIL is held for this whole call, so no Python code
        // reads or writes these arrays meanwhile; bind() refused arrays
        // that share memory (a reallocation by `resize(refcheck=False)`
        // gives fresh memory, and the data pointers are read anew here),
        // so the one read and the writes below never alias; and no Rust
        // borrow of them outlives a call of this package, so skipping
        // rust-numpy's borrow registry (a lookup per array, a third of the
        // step's cost from Python) breaks no borrow. Shapes, order and
        // writeability were checked just above.
        let a = unsafe { actions.as_array() };
        let obs = unsafe { robot_obs.as_slice_mut() }.map_err(|_| PyValueError::new_err("robot_obs: expected a C-contiguous array"))?;
        let r = unsafe { rewards.as_slice_mut() }.map_err(|_| PyValueError::new_err("rewards: expected a C-contiguous array"))?;
        let t = match &target_obs {
            Some(t) => Some(unsafe { t.as_slice_mut() }.map_err(|_| PyValueError::new_err("target_obs: expected a C-contiguous array"))?),
            None => None,
        };
        let outcome = step_env(&mut self.env, a, None, &mut self.log.commands).map_err(|e| PyValueError::new_err(format!("step {}: {e}", self.env.steps_taken() + 1)))?;
        self.after_step(outcome);
        observe_rows(&self.env, obs, t);
        crate::raw_env::rewards(&self.env, &outcome, r);
        Ok((outcome.terminated, outcome.truncated))
    }

    /// The current observations into the arrays given to `bind()` (after
    /// a `reset()`).
    fn observe_bound(&mut self, py: Python<'_>) -> PyResult<()> {
        self.require_started("observe_bound()")?;
        let b = self.bound.as_ref().ok_or_else(|| PyRuntimeError::new_err("observe_bound() before bind(): bind the arrays first"))?;
        let mut robot_obs = b.robot_obs.bind(py).try_readwrite().map_err(borrow_error("robot_obs"))?;
        let mut target_obs = b.target_obs.as_ref().map(|t| t.bind(py).try_readwrite()).transpose().map_err(borrow_error("target_obs"))?;
        let obs = robot_obs.as_slice_mut().map_err(|_| PyValueError::new_err("robot_obs: expected a C-contiguous array"))?;
        let t = match target_obs.as_mut() {
            Some(t) => Some(t.as_slice_mut().map_err(|_| PyValueError::new_err("target_obs: expected a C-contiguous array"))?),
            None => None,
        };
        observe_rows(&self.env, obs, t);
        Ok(())
    }

    /// PettingZoo's `step` in one call: `actions` is `{agent: (2,)}` for
    /// every agent (robots may be left out when `accelerations` drives
    /// them); returns the dicts (observations, rewards, terminations,
    /// truncations, infos). Unknown or missing agents, wrong shapes and
    /// non-finite values raise `ValueError` before the world moves.
    #[pyo3(signature = (actions, accelerations = None))]
    fn step_dict<'py>(&mut self, py: Python<'py>, actions: &Bound<'py, PyDict>, accelerations: Option<PyReadonlyArray2<'py, f64>>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        self.require_running()?;
        if let Some(a) = &accelerations {
            check_pairs("accelerations", a.shape(), self.task.robots())?;
            if let Some(bad) = a.as_array().iter().find(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!("accelerations: not finite ({bad})")));
            }
        }
        self.read_actions(py, actions, accelerations.is_some())?;
        let acc = accelerations.as_ref().map(|a| a.as_array());
        let outcome = step_env(&mut self.env, self.act_buf.view(), acc, &mut self.log.commands).map_err(|e| PyValueError::new_err(format!("step {}: {e}", self.env.steps_taken() + 1)))?;
        self.after_step(outcome);
        let mut r = vec![0.0; self.task.agents()];
        rewards(&self.env, &outcome, &mut r);
        let (obs, rew, term, trunc) = (PyDict::new(py), PyDict::new(py), PyDict::new(py), PyDict::new(py));
        self.observations_into(py, &obs)?;
        for (i, name) in self.names.iter().enumerate() {
            rew.set_item(name.bind(py), r[i])?;
            term.set_item(name.bind(py), outcome.terminated)?;
            trunc.set_item(name.bind(py), outcome.truncated)?;
        }
        let infos = self.infos(py)?;
        pyo3::types::PyTuple::new(py, [obs.into_any(), rew.into_any(), term.into_any(), trunc.into_any(), infos.into_any()])
    }

    /// After `reset`: the observation and info dicts PettingZoo's `reset`
    /// returns.
    fn reset_dicts<'py>(&mut self, py: Python<'py>) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        self.require_started("reset_dicts()")?;
        let obs = PyDict::new(py);
        self.observations_into(py, &obs)?;
        Ok((obs, self.infos(py)?))
    }

    /// Every agent's observation: a list of float32 arrays (robots, then a
    /// learned target), of lengths `obs_dims`.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyArray1<f32>>>> {
        self.require_started("observe()")?;
        Ok(observation_dims(&self.task.spec)
            .into_iter()
            .enumerate()
            .map(|(i, d)| {
                let mut v = vec![0.0f32; d];
                self.env.observe(i, &mut v);
                v.into_pyarray(py)
            })
            .collect())
    }

    /// Positions and velocities (float64): robots (robots, 2) twice, then
    /// the target's position and velocity (2,).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        self.require_started("state()")?;
        let s = &self.env.world().state;
        let pairs = |f: &dyn Fn(&encircle::sim::Body) -> Vec2| Array2::from_shape_fn((s.robots.len(), 2), |(i, k)| if k == 0 { f(&s.robots[i]).x } else { f(&s.robots[i]).y }).into_pyarray(py);
        let t = &s.target;
        Ok((pairs(&|b| b.pos.coords), pairs(&|b| b.vel), vec![t.pos.x, t.pos.y].into_pyarray(py), vec![t.vel.x, t.vel.y].into_pyarray(py)))
    }

    /// What does not move: the robots' radii (robots,), the target's
    /// radius, and the obstacles as rows (x, y, radius) (obstacles, 3).
    fn layout<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, Bound<'py, PyArray2<f64>>)> {
        self.require_started("layout()")?;
        let s = &self.env.world().state;
        let radii = s.robots.iter().map(|b| b.radius).collect::<Vec<_>>().into_pyarray(py);
        let obstacles = Array2::from_shape_fn((s.obstacles.len(), 3), |(k, c)| {
            let o = &s.obstacles[k];
            [o.pos.x, o.pos.y, o.radius][c]
        });
        Ok((radii, s.target.radius, obstacles.into_pyarray(py)))
    }

    /// The classical baseline's accelerations for the current state
    /// (float64, (robots, 2), m/s^2): what `encircle eval` gives its
    /// baseline robots.
    fn baseline_accelerations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.require_started("baseline_accelerations()")?;
        let mut out = vec![Vec2::zeros(); self.task.robots()];
        baseline_accels(&self.env.world().state, self.env.formation(), &self.task.spec, &BaselineGains::default(), &mut out);
        Ok(Array2::from_shape_fn((out.len(), 2), |(i, k)| if k == 0 { out[i].x } else { out[i].y }).into_pyarray(py))
    }

    /// The acceleration (m/s^2, float64 (2,)) that `action` asks of agent
    /// `agent`: clipped to the unit disc, times the body's `max_accel`,
    /// exactly as `step` computes it.
    fn accel<'py>(&self, py: Python<'py>, agent: usize, action: [f32; 2]) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if agent >= self.task.agents() {
            return Err(PyValueError::new_err(format!("agent {agent}: this task has {} agents", self.task.agents())));
        }
        let a = self.env.accel(agent, &action);
        Ok(vec![a.x, a.y].into_pyarray(py))
    }

    /// The frame `encircle replay` draws at this step, as uint8 RGB of
    /// shape (height, width, 3). Needs `record=True`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.require_started("render()")?;
        let Some(r) = &self.recorder else {
            return Err(PyRuntimeError::new_err("render(): this environment was made without render_mode=\"rgb_array\""));
        };
        let s = r.episode.steps.len() - 1;
        let title = match self.eval_episode {
            Some(k) => format!("{}, {} motion, evaluation episode {k}", self.task.spec.name, self.task.label),
            None => format!("{}, {} motion, training stream of seed {}", self.task.spec.name, self.task.label, self.seed),
        };
        let (rgb, (w, h)) = encircle::plot::render_frame(&self.task.spec, &self.task.label, &title, &r.episode, s).map_err(|e| PyRuntimeError::new_err(format!("render: {}", Chain(&e))))?;
        let flat = rgb.into_pyarray(py);
        flat.reshape([h as usize, w as usize, 3])
    }

    /// The spec as resolved (overrides and seed applied), in RON.
    fn spec_ron(&self) -> String {
        encircle::spec::to_ron_string(&self.task.spec)
    }

    #[getter]
    fn robots(&self) -> usize {
        self.task.robots()
    }

    #[getter]
    fn learned_target(&self) -> bool {
        self.task.learned_target()
    }

    #[getter]
    fn obs_dims(&self) -> Vec<usize> {
        observation_dims(&self.task.spec)
    }

    /// Per agent, the bounds `|x| <= b` of each observation entry
    /// (float32; see `encircle::formation::robot_obs_bounds`).
    fn obs_bounds(&self) -> Vec<Vec<f32>> {
        self.env.observation_bounds()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    #[getter]
    fn label(&self) -> String {
        self.task.label.clone()
    }

    #[getter]
    fn name(&self) -> String {
        self.task.spec.name.clone()
    }

    /// Steps of this episode before truncation.
    #[getter]
    fn max_steps(&self) -> usize {
        self.env.max_steps()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.task.spec.world.dt
    }

    #[getter]
    fn steps_taken(&self) -> usize {
        self.env.steps_taken()
    }

    #[getter]
    fn ended(&self) -> bool {
        self.phase == Phase::Ended
    }
}

impl RawEnv {
    /// A fresh environment of `task` (the one that reset next draws from:
    /// evaluation episode `eval_episode` of `seed`, else the training
    /// stream of `seed`).
    fn from_task(py: Python<'_>, task: Task, seed: u64, record: bool, eval_episode: Option<u32>) -> RawEnv {
        let env = match eval_episode {
            Some(k) => task.eval_env(seed, k),
            None => task.train_env(seed),
        };
        let names = agent_names(&task).into_iter().map(|n| PyString::intern(py, &n).unbind()).collect();
        let obs_buf = observation_dims(&task.spec).into_iter().map(|d| vec![0.0; d]).collect();
        let act_buf = Array2::zeros((task.agents(), 2));
        RawEnv { env, seed, phase: Phase::Fresh, log: EpisodeLog::default(), last: StepOutcome::default(), recorder: None, record, eval_episode, names, obs_buf, act_buf, bound: None, task }
    }

    /// The output arrays of `step_into`, checked before the world moves:
    /// shapes, and C order (`as_slice_mut` would also take an F-ordered
    /// array, whose rows are not the memory order written here).
    fn check_outputs(&self, robot_obs: &Bound<'_, PyArray2<f32>>, rewards: &Bound<'_, PyArray1<f64>>, target_obs: Option<&Bound<'_, PyArray1<f32>>>) -> PyResult<()> {
        // Lengths from the observation buffers: no allocation per step.
        let (robot_dim, target_dim) = (self.obs_buf[0].len(), self.obs_buf[self.obs_buf.len() - 1].len());
        let n = self.task.robots();
        if robot_obs.shape() != [n, robot_dim] {
            return Err(PyValueError::new_err(format!("robot_obs: expected shape ({n}, {}), got {}", robot_dim, shape_tuple(robot_obs.shape()))));
        }
        if rewards.shape() != [self.task.agents()] {
            return Err(PyValueError::new_err(format!("rewards: expected shape ({},), got {}", self.task.agents(), shape_tuple(rewards.shape()))));
        }
        match (target_obs, self.task.learned_target()) {
            (Some(t), true) if t.shape() == [target_dim] => {}
            (Some(t), true) => return Err(PyValueError::new_err(format!("target_obs: expected shape ({},), got {}", target_dim, shape_tuple(t.shape())))),
            (None, true) => return Err(PyValueError::new_err("target_obs: this task's target learns: pass its observation array")),
            (Some(_), false) => return Err(PyValueError::new_err("target_obs: this task has no learned target")),
            (None, false) => {}
        }
        for (what, c) in [("robot_obs", robot_obs.is_c_contiguous()), ("rewards", rewards.is_c_contiguous()), ("target_obs", target_obs.is_none_or(|t| t.is_c_contiguous()))] {
            if !c {
                return Err(PyValueError::new_err(format!("{what}: expected a C-contiguous array")));
            }
        }
        Ok(())
    }

    /// One step of `step_into`: every input and output checked first, so
    /// that a refused step changes nothing.
    fn step_arrays(&mut self, actions: &PyReadonlyArray2<'_, f32>, robot_obs: &mut numpy::PyReadwriteArray2<'_, f32>, rewards: &mut numpy::PyReadwriteArray1<'_, f64>, target_obs: Option<&mut numpy::PyReadwriteArray1<'_, f32>>) -> PyResult<(bool, bool)> {
        self.require_running()?;
        check_pairs("actions", actions.shape(), self.task.agents())?;
        self.check_outputs(robot_obs, rewards, target_obs.as_deref().map(|t| &***t))?;
        let obs = robot_obs.as_slice_mut().map_err(|_| PyValueError::new_err("robot_obs: expected a C-contiguous array"))?;
        let t = match target_obs {
            Some(t) => Some(t.as_slice_mut().map_err(|_| PyValueError::new_err("target_obs: expected a C-contiguous array"))?),
            None => None,
        };
        let r = rewards.as_slice_mut().map_err(|_| PyValueError::new_err("rewards: expected a C-contiguous array"))?;
        let outcome = step_env(&mut self.env, actions.as_array(), None, &mut self.log.commands).map_err(|e| PyValueError::new_err(format!("step {}: {e}", self.env.steps_taken() + 1)))?;
        self.after_step(outcome);
        observe_rows(&self.env, obs, t);
        crate::raw_env::rewards(&self.env, &outcome, r);
        Ok((outcome.terminated, outcome.truncated))
    }

    fn require_running(&self) -> PyResult<()> {
        match self.phase {
            Phase::Fresh => Err(PyRuntimeError::new_err("step() before reset(): call reset() first")),
            Phase::Ended => Err(PyRuntimeError::new_err("step() after the episode ended (terminated or truncated): call reset() first")),
            Phase::Running => Ok(()),
        }
    }

    fn after_step(&mut self, outcome: StepOutcome) {
        if outcome.terminated || outcome.truncated {
            self.phase = Phase::Ended;
        }
        self.last = outcome;
        record_step(&mut self.recorder, &self.env);
    }

    /// Fills `act_buf` from `{agent: action}`, naming whatever is wrong.
    fn read_actions(&mut self, py: Python<'_>, actions: &Bound<'_, PyDict>, robots_optional: bool) -> PyResult<()> {
        let known = |k: &Bound<'_, PyAny>| self.names.iter().any(|n| n.bind(py).as_any().eq(k).unwrap_or(false));
        let unknown: Vec<String> = actions.keys().iter().filter(|k| !known(k)).map(|k| k.repr().map(|r| r.to_string()).unwrap_or_default()).collect();
        if !unknown.is_empty() {
            let known: Vec<String> = self.names.iter().map(|n| n.bind(py).to_string()).collect();
            return Err(PyValueError::new_err(format!("actions: unknown agents [{}]; the agents are {known:?}", unknown.join(", "))));
        }
        let n = self.task.robots();
        for (i, name) in self.names.iter().enumerate() {
            let name = name.bind(py);
            let Some(v) = actions.get_item(name)? else {
                if robots_optional && i < n {
                    self.act_buf.row_mut(i).fill(0.0);
                    continue;
                }
                return Err(PyValueError::new_err(format!("actions: no action for '{name}'; every live agent needs one")));
            };
            let a = action_pair(&v).map_err(|why| PyValueError::new_err(format!("actions['{name}']: {why}")))?;
            self.act_buf[[i, 0]] = a[0];
            self.act_buf[[i, 1]] = a[1];
        }
        Ok(())
    }

    fn observations_into(&mut self, py: Python<'_>, out: &Bound<'_, PyDict>) -> PyResult<()> {
        for (i, name) in self.names.iter().enumerate() {
            self.env.observe(i, &mut self.obs_buf[i]);
            out.set_item(name.bind(py), PyArray1::from_slice(py, &self.obs_buf[i]))?;
        }
        Ok(())
    }

    /// Per agent: the formation's `enclosed`/`within`, the step and time;
    /// per robot its errors, contacts and reward terms; the target its
    /// contacts.
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let f = self.env.formation();
        let m = self.env.metrics();
        let (step, time) = (self.env.steps_taken(), self.env.world().state.time);
        let out = PyDict::new(py);
        let common = |d: &Bound<'py, PyDict>| -> PyResult<()> {
            d.set_item(intern!(py, "enclosed"), f.enclosed)?;
            d.set_item(intern!(py, "within"), self.last.within)?;
            d.set_item(intern!(py, "step"), step)?;
            d.set_item(intern!(py, "time"), time)
        };
        for (i, name) in self.names.iter().enumerate() {
            let d = PyDict::new(py);
            common(&d)?;
            if i < f.robots.len() {
                let (r, x) = (&f.robots[i], &m[i]);
                d.set_item(intern!(py, "e_rho"), r.e_rho)?;
                d.set_item(intern!(py, "e_phi"), r.e_phi)?;
                d.set_item(intern!(py, "e_omega"), r.e_omega)?;
                d.set_item(intern!(py, "contacts"), x.contacts)?;
                d.set_item(intern!(py, "reward_collision"), x.reward.collision)?;
                d.set_item(intern!(py, "reward_rho"), x.reward.rho)?;
                d.set_item(intern!(py, "reward_phi"), x.reward.phi)?;
                d.set_item(intern!(py, "reward_omega"), x.reward.omega)?;
                d.set_item(intern!(py, "reward_target"), x.reward.target)?;
            } else {
                d.set_item(intern!(py, "contacts"), self.last.target_contacts)?;
            }
            out.set_item(name.bind(py), d)?;
        }
        Ok(out)
    }

    fn require_started(&self, what: &str) -> PyResult<()> {
        if self.phase == Phase::Fresh {
            return Err(PyRuntimeError::new_err(format!("{what} before reset(): call reset() first")));
        }
        Ok(())
    }
}

/// A recorder of the episode `env` has just started (`render`'s frames).
fn start_recorder(env: &Env<'static>, eval_episode: Option<u32>) -> StepRecorder {
    let mut r = StepRecorder::new(eval_episode.unwrap_or(0) as usize, Driver::Learned);
    encircle::experiment::EpisodeRecorder::start(&mut r, env.world(), env.formation());
    r
}

fn record_step(recorder: &mut Option<StepRecorder>, env: &Env<'static>) {
    if let Some(r) = recorder {
        encircle::experiment::EpisodeRecorder::step(r, env.steps_taken() - 1, env.world(), env.formation(), env.metrics());
    }
}

/// The PettingZoo agent names of `task`.
pub fn agent_names(task: &Task) -> Vec<String> {
    let mut v: Vec<String> = (0..task.robots()).map(|i| format!("robot_{i}")).collect();
    if task.learned_target() {
        v.push("target".to_string());
    }
    v
}

/// One agent's action: a float32 array of shape (2,), or any sequence of
/// two finite numbers.
pub fn action_pair(v: &Bound<'_, PyAny>) -> Result<[f32; 2], String> {
    let pair = if let Ok(a) = v.extract::<numpy::PyReadonlyArray1<'_, f32>>() {
        let a = a.as_array();
        if a.len() != 2 {
            return Err(format!("expected shape (2,), got ({},)", a.len()));
        }
        [a[0], a[1]]
    } else if let Ok(x) = v.extract::<Vec<f64>>() {
        if x.len() != 2 {
            return Err(format!("expected shape (2,), got ({},)", x.len()));
        }
        [x[0] as f32, x[1] as f32]
    } else {
        let shape = v.getattr("shape").and_then(|s| s.repr()).map(|r| r.to_string()).unwrap_or_else(|_| v.get_type().to_string());
        return Err(format!("expected shape (2,), got {shape}"));
    };
    if !(pair[0].is_finite() && pair[1].is_finite()) {
        return Err(format!("not finite: [{}, {}]", pair[0], pair[1]));
    }
    Ok(pair)
}

/// `shape` as Python prints it: `(3,)`, `(2, 2)`.
pub fn shape_tuple(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}
