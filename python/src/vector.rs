//! Many environments stepped in one call on numpy arrays, with auto-reset.
//! Sub-environment `i` is a lone [`crate::raw_env::RawEnv`] seeded
//! `seed + i`: its episodes are the training episodes of that seed, one
//! after another, bit for bit. Sub-environments are independent, so
//! stepping them on several threads (contiguous chunks claimed by the
//! threads of a [`Pool`], written by index) changes no bit.

use crate::pool::Pool;
use crate::raw_env::{observe_rows, rewards, shape_tuple, step_env, Task};
use encircle::env::{observation_dims, Env};
use crate::snapshot::{self, EpisodeLog};
use encircle::codec::{Reader, Writer};
use numpy::ndarray::ArrayView2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use encircle::error::Chain;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::mem::MaybeUninit;
use std::sync::Mutex;

/// The fewest sub-environments worth a thread of their own.
const MIN_ENVS_PER_THREAD: usize = 256;

/// Chunks per thread a step is cut into: enough that a thread the
/// scheduler runs late leaves its share to the others, few enough that a
/// chunk (tens of sub-environments) costs far more than claiming it.
const CHUNKS_PER_THREAD: usize = 16;

/// What one step of every sub-environment wrote (flat, row-major).
struct Batch {
    robot_obs: Vec<f32>,
    target_obs: Vec<f32>,
    final_robot_obs: Vec<f32>,
    final_target_obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

/// The per-environment lengths of a [`Batch`]'s rows.
#[derive(Clone, Copy)]
struct Layout {
    robots: usize,
    agents: usize,
    robot_dim: usize,
    target_dim: usize,
}

impl Batch {
    /// Room for every row, none written yet: [`Batch::block`] hands it
    /// out, each thread zeroes the rows it is about to write
    /// ([`RawBlock::init`]; zeroing the whole batch on the calling thread
    /// was a tenth of its share of a step at 1,024 environments), and
    /// [`Batch::written`] then gives the rows.
    fn new(e: usize, l: Layout) -> Self {
        let (r, t) = (e * l.robots * l.robot_dim, e * l.target_dim);
        Batch {
            robot_obs: Vec::with_capacity(r),
            target_obs: Vec::with_capacity(t),
            final_robot_obs: Vec::with_capacity(r),
            final_target_obs: Vec::with_capacity(t),
            rewards: Vec::with_capacity(e * l.agents),
            terminated: Vec::with_capacity(e),
            truncated: Vec::with_capacity(e),
        }
    }

    /// Every row, not yet written (the capacity [`Batch::new`] reserved).
    fn block(&mut self, e: usize, l: Layout) -> RawBlock<'_> {
        let (r, t) = (e * l.robots * l.robot_dim, e * l.target_dim);
        Cells {
            robot_obs: &mut self.robot_obs.spare_capacity_mut()[..r],
            target_obs: &mut self.target_obs.spare_capacity_mut()[..t],
            final_robot_obs: &mut self.final_robot_obs.spare_capacity_mut()[..r],
            final_target_obs: &mut self.final_target_obs.spare_capacity_mut()[..t],
            rewards: &mut self.rewards.spare_capacity_mut()[..e * l.agents],
            terminated: &mut self.terminated.spare_capacity_mut()[..e],
            truncated: &mut self.truncated.spare_capacity_mut()[..e],
        }
    }

    /// The batch with its rows.
    ///
    /// # Safety
    /// Every element of `block(e, l)` was initialised: the whole block, or
    /// every piece [`RawBlock::split`] cut it into, went through
    /// [`RawBlock::init`].
    unsafe fn written(mut self, e: usize, l: Layout) -> Self {
        let (r, t) = (e * l.robots * l.robot_dim, e * l.target_dim);
        // SAFETY: `new` reserved the capacity and, by the caller's promise,
        // the first `len` elements of each are initialised.
        unsafe {
            self.robot_obs.set_len(r);
            self.target_obs.set_len(t);
            self.final_robot_obs.set_len(r);
            self.final_target_obs.set_len(t);
            self.rewards.set_len(e * l.agents);
            self.terminated.set_len(e);
            self.truncated.set_len(e);
        }
        self
    }
}

/// One sub-environment's slices of a [`Batch`].
struct Rows<'a> {
    robot_obs: &'a mut [f32],
    target_obs: &'a mut [f32],
    final_robot_obs: &'a mut [f32],
    final_target_obs: &'a mut [f32],
    rewards: &'a mut [f64],
    terminated: &'a mut bool,
    truncated: &'a mut bool,
}

fn target_rows(v: &mut [f32], d: usize, e: usize) -> Vec<&mut [f32]> {
    if d == 0 { (0..e).map(|_| &mut [][..]).collect() } else { v.chunks_mut(d).collect() }
}

/// The output rows of consecutive sub-environments: all of a [`Batch`],
/// or a chunk of it; `F`, `D`, `B` are its f32, f64 and bool cells.
struct Cells<'a, F, D, B> {
    robot_obs: &'a mut [F],
    target_obs: &'a mut [F],
    final_robot_obs: &'a mut [F],
    final_target_obs: &'a mut [F],
    rewards: &'a mut [D],
    terminated: &'a mut [B],
    truncated: &'a mut [B],
}

/// Rows written.
type Block<'a> = Cells<'a, f32, f64, bool>;

/// Rows before they are written: cut on the calling thread, zeroed and
/// split into [`Rows`] by the thread that steps them.
type RawBlock<'a> = Cells<'a, MaybeUninit<f32>, MaybeUninit<f64>, MaybeUninit<bool>>;

/// `s` zeroed, as initialised values.
fn zeroed<T: Copy>(s: &mut [MaybeUninit<T>], zero: T) -> &mut [T] {
    s.fill(MaybeUninit::new(zero));
    // SAFETY: every element was just written, and `MaybeUninit<T>` has the
    // layout of `T`.
    unsafe { &mut *(s as *mut [MaybeUninit<T>] as *mut [T]) }
}

impl<'a, F, D, B> Cells<'a, F, D, B> {
    /// The first `n` sub-environments' rows, and the rest's.
    fn split(self, n: usize, l: Layout) -> (Self, Self) {
        let (r, t) = (n * l.robots * l.robot_dim, n * l.target_dim);
        let (robot_obs, ro) = self.robot_obs.split_at_mut(r);
        let (final_robot_obs, fro) = self.final_robot_obs.split_at_mut(r);
        let (target_obs, to) = self.target_obs.split_at_mut(t);
        let (final_target_obs, fto) = self.final_target_obs.split_at_mut(t);
        let (rewards, rw) = self.rewards.split_at_mut(n * l.agents);
        let (terminated, te) = self.terminated.split_at_mut(n);
        let (truncated, tr) = self.truncated.split_at_mut(n);
        (
            Cells { robot_obs, target_obs, final_robot_obs, final_target_obs, rewards, terminated, truncated },
            Cells { robot_obs: ro, target_obs: to, final_robot_obs: fro, final_target_obs: fto, rewards: rw, terminated: te, truncated: tr },
        )
    }
}

impl<'a> RawBlock<'a> {
    /// The rows, zeroed (then each sub-environment writes all of its own).
    fn init(self) -> Block<'a> {
        Cells {
            robot_obs: zeroed(self.robot_obs, 0.0),
            target_obs: zeroed(self.target_obs, 0.0),
            final_robot_obs: zeroed(self.final_robot_obs, 0.0),
            final_target_obs: zeroed(self.final_target_obs, 0.0),
            rewards: zeroed(self.rewards, 0.0),
            terminated: zeroed(self.terminated, false),
            truncated: zeroed(self.truncated, false),
        }
    }
}

impl<'a> Block<'a> {
    fn rows(self, l: Layout) -> Vec<Rows<'a>> {
        let e = self.terminated.len();
        let ro = self.robot_obs.chunks_mut(l.robots * l.robot_dim);
        let fro = self.final_robot_obs.chunks_mut(l.robots * l.robot_dim);
        let to = target_rows(self.target_obs, l.target_dim, e);
        let fto = target_rows(self.final_target_obs, l.target_dim, e);
        let rw = self.rewards.chunks_mut(l.agents);
        ro.zip(fro)
            .zip(to.into_iter().zip(fto))
            .zip(rw.zip(self.terminated.iter_mut().zip(self.truncated.iter_mut())))
            .map(|(((robot_obs, final_robot_obs), (target_obs, final_target_obs)), (rewards, (terminated, truncated)))| Rows { robot_obs, target_obs, final_robot_obs, final_target_obs, rewards, terminated, truncated })
            .collect()
    }
}

/// Steps one sub-environment, writes its rows, and resets it if the
/// episode ended (the rows then hold the new episode's first observation;
/// `final_*` the last one of the old).
fn step_one(sub: &mut Sub, actions: &[f32], out: Rows<'_>) -> Result<(), String> {
    let agents = actions.len() / 2;
    let view = ArrayView2::from_shape((agents, 2), actions).map_err(|e| e.to_string())?;
    let Sub { env, log } = sub;
    let outcome = step_env(env, view, None, &mut log.commands)?;
    rewards(env, &outcome, out.rewards);
    observe_rows(env, out.final_robot_obs, (!out.final_target_obs.is_empty()).then_some(&mut *out.final_target_obs));
    *out.terminated = outcome.terminated;
    *out.truncated = outcome.truncated;
    if outcome.terminated || outcome.truncated {
        log.reset(env).map_err(|e| format!("auto-reset: {}", Chain(&e)))?;
        observe_rows(env, out.robot_obs, (!out.target_obs.is_empty()).then_some(&mut *out.target_obs));
    } else {
        out.robot_obs.copy_from_slice(out.final_robot_obs);
        out.target_obs.copy_from_slice(out.final_target_obs);
    }
    Ok(())
}

/// One sub-environment and its episode's log (what a copy replays).
struct Sub {
    env: Env<'static>,
    log: EpisodeLog,
}

impl Sub {
    fn new(task: &Task, seed: u64) -> Sub {
        Sub { env: task.train_env(seed), log: EpisodeLog::default() }
    }
}

/// `num_envs` copies of one task (see the module doc).
#[pyclass(unsendable, module = "encircle._encircle")]
pub struct RawVectorEnv {
    task: Task,
    envs: Vec<Sub>,
    seeds: Vec<u64>,
    layout: Layout,
    threads: usize,
    started: bool,
    /// The stepping threads, started at the first step that uses them.
    pool: Option<Pool>,
}

#[pymethods]
impl RawVectorEnv {
    #[new]
    #[pyo3(signature = (spec, num_envs, overrides = Vec::new(), path = None, seed = None, threads = 1))]
    fn new(spec: PathBuf, num_envs: usize, overrides: Vec<String>, path: Option<String>, seed: Option<u64>, threads: usize) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs: must be at least 1"));
        }
        if threads == 0 {
            return Err(PyValueError::new_err("threads: must be at least 1"));
        }
        let task = Task::load(&spec, &overrides, path.as_deref(), seed)?;
        let base = task.spec.seed;
        let seeds: Vec<u64> = (0..num_envs as u64).map(|i| base.wrapping_add(i)).collect();
        let envs = seeds.iter().map(|&s| Sub::new(&task, s)).collect();
        let layout = layout(&task);
        Ok(RawVectorEnv { task, envs, seeds, layout, threads, started: false, pool: None })
    }

    /// Resets every sub-environment (`seed`: sub-environment `i` restarts
    /// from `seed + i`). Returns the robots' observations (num_envs,
    /// robots, obs_dim) and, with a learned target, its (num_envs,
    /// target_obs_dim), else None.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyArray3<f32>>, Option<Bound<'py, PyArray2<f32>>>)> {
        if let Some(s) = seed {
            self.seeds = (0..self.envs.len() as u64).map(|i| s.wrapping_add(i)).collect();
            self.envs = self.seeds.iter().map(|&s| Sub::new(&self.task, s)).collect();
        }
        let l = self.layout;
        let e = self.envs.len();
        let mut b = Batch::new(e, l);
        for (sub, r) in self.envs.iter_mut().zip(b.block(e, l).init().rows(l)) {
            sub.log.reset(&mut sub.env).map_err(|e| PyRuntimeError::new_err(format!("reset: {}", Chain(&e))))?;
            observe_rows(&sub.env, r.robot_obs, (l.target_dim > 0).then_some(r.target_obs));
        }
        // SAFETY: the whole block went through `init`.
        let b = unsafe { b.written(e, l) };
        self.started = true;
        let robots = b.robot_obs.into_pyarray(py).reshape([e, l.robots, l.robot_dim])?;
        let target = if l.target_dim > 0 { Some(b.target_obs.into_pyarray(py).reshape([e, l.target_dim])?) } else { None };
        Ok((robots, target))
    }

    /// Steps every sub-environment with `actions` (float32, C-contiguous,
    /// (num_envs, agents, 2)); ended ones reset at once. Returns a tuple:
    /// robot observations (num_envs, robots, d), target observations
    /// (num_envs, d_t) or None, rewards (num_envs, agents) float64,
    /// terminated and truncated (num_envs,) bool, the observations
    /// before any reset (`final_*`, same shapes), and which sub-environments
    /// ended (terminated or truncated, (num_envs,) bool: Gymnasium's
    /// `_final_obs` mask, made here for less than a numpy `|` costs).
    #[allow(clippy::type_complexity)]
    fn step<'py>(&mut self, py: Python<'py>, actions: PyReadonlyArray3<'py, f32>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        if !self.started {
            return Err(PyRuntimeError::new_err("step() before reset(): call reset() first"));
        }
        let (e, l) = (self.envs.len(), self.layout);
        if actions.shape() != [e, l.agents, 2] {
            return Err(PyValueError::new_err(format!("actions: expected shape ({e}, {}, 2), got {}", l.agents, shape_tuple(actions.shape()))));
        }
        // `as_slice` would also take an F-ordered array, read here in the wrong order.
        if !actions.is_c_contiguous() {
            return Err(PyValueError::new_err("actions: expected a C-contiguous float32 array"));
        }
        let acts = actions.as_slice().map_err(|_| PyValueError::new_err("actions: expected a C-contiguous float32 array"))?;
        let mut b = Batch::new(e, l);
        // Below about 256 environments a thread costs more to wake than it
        // saves (measured with a thread started per call: 64 environments
        // on 2 threads ran at 0.7x of 1 thread).
        let threads = self.threads.min(e.div_ceil(MIN_ENVS_PER_THREAD));
        if threads > 1 && self.pool.as_ref().is_none_or(|p| p.threads() != threads || !p.usable()) {
            if let Some(old) = self.pool.take().filter(|p| !p.usable()) {
                std::mem::forget(old); // a forked child's copy: its helpers are not here
            }
            self.pool = Some(Pool::new(threads - 1));
        }
        let pool = if threads > 1 { self.pool.as_ref() } else { None };
        let envs = &mut self.envs;
        let result = py.detach(|| step_all(envs, acts, &mut b, l, pool));
        result.map_err(|(i, msg)| PyValueError::new_err(format!("sub-environment {i}: {msg}")))?;
        // SAFETY: `step_all` succeeded, so every chunk went through `init`.
        let b = unsafe { b.written(e, l) };
        let robots = |v: Vec<f32>| v.into_pyarray(py).reshape([e, l.robots, l.robot_dim]);
        let target = |v: Vec<f32>| -> PyResult<Option<Bound<'py, PyArray2<f32>>>> { if l.target_dim > 0 { Ok(Some(v.into_pyarray(py).reshape([e, l.target_dim])?)) } else { Ok(None) } };
        let rewards = b.rewards.into_pyarray(py).reshape([e, l.agents])?;
        let ended: Vec<bool> = b.terminated.iter().zip(&b.truncated).map(|(t, u)| *t || *u).collect();
        let terminated: Bound<'py, PyArray1<bool>> = b.terminated.into_pyarray(py);
        let truncated: Bound<'py, PyArray1<bool>> = b.truncated.into_pyarray(py);
        let items: Vec<Bound<'py, PyAny>> = vec![
            robots(b.robot_obs)?.into_any(),
            target(b.target_obs)?.into_pyobject(py)?.into_any(),
            rewards.into_any(),
            terminated.into_any(),
            truncated.into_any(),
            robots(b.final_robot_obs)?.into_any(),
            target(b.final_target_obs)?.into_pyobject(py)?.into_any(),
            ended.into_pyarray(py).into_any(),
        ];
        pyo3::types::PyTuple::new(py, items)
    }

    /// Every sub-environment as bytes (see `crate::snapshot`);
    /// `from_snapshot` gives a vector environment that goes on bit for bit
    /// as this one.
    fn snapshot<'py>(&self, py: Python<'py>) -> Bound<'py, pyo3::types::PyBytes> {
        let mut w = Writer::default();
        snapshot::write_task(&mut w, b"VENV", &self.task);
        w.usize(self.threads);
        w.u64(self.started as u64);
        w.usize(self.envs.len());
        for (sub, &seed) in self.envs.iter().zip(&self.seeds) {
            w.u64(seed);
            sub.log.write(&mut w, &sub.env);
        }
        pyo3::types::PyBytes::new(py, &w.bytes)
    }

    /// The vector environment `snapshot()` saved.
    #[classmethod]
    fn from_snapshot(_cls: &Bound<'_, pyo3::types::PyType>, bytes: &[u8]) -> PyResult<Self> {
        let mut r = Reader::new(bytes);
        let task = snapshot::read_task(&mut r, b"VENV")?;
        let body = (|| -> Result<_, encircle::codec::DecodeError> {
            let threads = r.usize("the thread count")?.max(1);
            let started = r.u64("the started flag")? == 1;
            let e = r.usize("the number of sub-environments")?;
            let (mut envs, mut seeds) = (Vec::new(), Vec::new());
            for _ in 0..e {
                let seed = r.u64("a seed")?;
                let mut sub = Sub::new(&task, seed);
                sub.log = EpisodeLog::restore(&mut r, &mut sub.env, |_, _| {})?;
                envs.push(sub);
                seeds.push(seed);
            }
            Ok((threads, started, envs, seeds))
        })();
        let (threads, started, envs, seeds) = body.map_err(snapshot::decode_error)?;
        snapshot::finish(&r)?;
        if envs.is_empty() {
            return Err(snapshot::decode_error(encircle::codec::DecodeError { offset: 0, what: "no sub-environment".into() }));
        }
        let layout = layout(&task);
        Ok(RawVectorEnv { task, envs, seeds, layout, threads, started, pool: None })
    }

    /// Pickling and `copy.deepcopy`: `from_snapshot(snapshot())`.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, pyo3::types::PyBytes>,))> {
        let restore = slf.get_type().getattr(pyo3::intern!(slf.py(), "from_snapshot"))?;
        Ok((restore, (slf.borrow().snapshot(slf.py()),)))
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    #[getter]
    fn seeds(&self) -> Vec<u64> {
        self.seeds.clone()
    }

    #[getter]
    fn robots(&self) -> usize {
        self.layout.robots
    }

    #[getter]
    fn agents(&self) -> usize {
        self.layout.agents
    }

    #[getter]
    fn obs_dims(&self) -> Vec<usize> {
        observation_dims(&self.task.spec)
    }
}

fn layout(task: &Task) -> Layout {
    let dims = observation_dims(&task.spec);
    Layout { robots: task.robots(), agents: task.agents(), robot_dim: dims[0], target_dim: if task.learned_target() { dims[task.robots()] } else { 0 } }
}

/// The first non-finite action (lowest sub-environment, then agent), as
/// [`step_env`] names it: checked before any sub-environment moves, so a
/// refused step leaves them all as they were.
fn check_actions(actions: &[f32], l: Layout) -> Result<(), (usize, String)> {
    let Some(k) = actions.iter().position(|a| !a.is_finite()) else { return Ok(()) };
    let (i, agent) = (k / (2 * l.agents), k / 2 % l.agents);
    let name = if agent < l.robots { format!("robot_{agent}") } else { "target".to_string() };
    let (x, y) = (actions[k - k % 2], actions[k - k % 2 + 1]);
    Err((i, format!("the action of {name} is not finite ({x}, {y})")))
}

/// Steps every environment: on the calling thread alone, or in chunks
/// shared out by `pool`. The first failure (lowest index) is returned with
/// its index.
fn step_all(envs: &mut [Sub], actions: &[f32], b: &mut Batch, l: Layout, pool: Option<&Pool>) -> Result<(), (usize, String)> {
    check_actions(actions, l)?;
    let per = 2 * l.agents;
    // Ok only if every block went through `init` (`Batch::written`).
    let run = |start: usize, envs: &mut [Sub], block: RawBlock<'_>| -> Result<(), (usize, String)> {
        for (k, (sub, r)) in envs.iter_mut().zip(block.init().rows(l)).enumerate() {
            let i = start + k;
            step_one(sub, &actions[i * per..(i + 1) * per], r).map_err(|m| (i, m))?;
        }
        Ok(())
    };
    let e = envs.len();
    let Some(pool) = pool else { return run(0, envs, b.block(e, l)) };
    // Each chunk's sub-environments and output rows, taken once by
    // whichever thread claims it.
    let size = envs.len().div_ceil(pool.threads() * CHUNKS_PER_THREAD).max(1);
    let mut rest = b.block(e, l);
    let mut chunks: Vec<Mutex<Option<(usize, &mut [Sub], RawBlock<'_>)>>> = Vec::new();
    for (k, chunk) in envs.chunks_mut(size).enumerate() {
        let (mine, others) = rest.split(chunk.len(), l);
        rest = others;
        chunks.push(Mutex::new(Some((k * size, chunk, mine))));
    }
    let failed: Mutex<Option<(usize, String)>> = Mutex::new(None);
    let ok = pool.run(chunks.len(), &|k| {
        let Some((start, envs, block)) = lock(&chunks[k]).take() else { return };
        if let Err((i, msg)) = run(start, envs, block) {
            let mut f = lock(&failed);
            if f.as_ref().is_none_or(|(j, _)| i < *j) {
                *f = Some((i, msg));
            }
        }
    });
    if !ok {
        return Err((0, "a stepping thread panicked".to_string()));
    }
    failed.into_inner().unwrap_or_else(|e| e.into_inner()).map_or(Ok(()), Err)
}

/// A lock whose holder never panics mid-update (a poisoned one is still whole).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Env-steps per second of the task of `spec` stepped from Rust alone for
/// about `seconds` (`encircle::experiment::throughput`, the `env alone`
/// column of `encircle bench`): the cost Python's overhead is measured
/// against (bench/).
#[pyfunction]
pub fn rust_env_steps_per_sec(py: Python<'_>, spec: PathBuf, seconds: f64) -> PyResult<f64> {
    let task = Task::load(&spec, &[], None, None)?;
    py.detach(|| encircle::experiment::throughput::env_steps_per_sec(&task.spec, seconds)).ok_or_else(|| PyRuntimeError::new_err(format!("{}: the spawn failed", spec.display())))
}
