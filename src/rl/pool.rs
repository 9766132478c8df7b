//! Persistent worker threads for [`UpdatePool::update_all`].
//!
//! Spawning threads every env step costs more than it saves on this kind of
//! machine (a new stack is mapped and unmapped each time, ~150 µs per step
//! measured with `encircle bench --robots 2 --threads 2`), so the workers
//! live as long as the pool and are handed one contiguous chunk of agents
//! per step. Agents are independent and each chunk is updated in index
//! order, so the result does not depend on the number of threads.
//!
//! Hand-off: a worker that has just answered spins for up to [`SPIN`]
//! waiting for the next job before it parks, and the caller spins (then
//! yields) while it waits for answers. Waking a parked thread goes through
//! the kernel and, on a virtual machine, through the hypervisor: measured
//! with `encircle bench --robots 2 --threads 2`, blocking channels cost
//! about 120 µs per env step, more than half of one update. Spinning only
//! decides when a thread notices its job, never what it computes.
//!
//! Centralised critics (MADDPG): before lending any chunk, the caller copies
//! the target actors of the first `peers` learners into the pool's own
//! snapshot, and every learner's update reads the others' target actors
//! from it ([`PeerTargets`]). So learner `i` sees learner `j`'s target actor
//! as it stood before this environment step's updates, whichever thread
//! updates either of them and in whatever order: the result still does
//! not depend on the number of threads. (Reading the live networks instead
//! would make `i`'s target depend on whether `j` had already taken its soft
//! update this step.)

use crate::nn::Mlp;
use crate::rl::learner::{Learner, LearnerError, PeerTargets};
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins before parking. Longer than the gap
/// between two updates in training (one environment step and the actors'
/// forward passes), so a worker stays awake for the whole episode.
const SPIN: Duration = Duration::from_micros(500);

/// A chunk of learners lent to a worker for one step: its start, its
/// length, the peers' target actors every update reads, and the chunk
/// update for the learners' type.
struct Job {
    agents: *mut u8,
    len: usize,
    peers: *const Mlp,
    n_peers: usize,
    run: unsafe fn(*mut u8, usize, &PeerTargets<'_>) -> Result<(), LearnerError>,
}

// SAFETY: a `Job` is only created by `update_all`, from one chunk of the
// `&mut [L]` it borrows uniquely (`L: Learner`, which is `Send`), with
// `run = run_chunk::<L>`, and each chunk goes to one worker only;
// `update_all` neither touches that chunk nor returns (it waits for the
// answer, and aborts rather than unwind if the worker died) before the
// worker has answered. So a `Job` is a unique `&mut [L]` in all but type,
// and that is `Send` because `L` is. `peers..peers + n_peers` is the pool's
// snapshot, which `update_all` only reads (and every worker only reads)
// until every answer is in; `Mlp` is plain data, so shared reads from
// several threads are sound.
unsafe impl Send for Job {}

type Answer = std::thread::Result<Result<(), LearnerError>>;

/// What the caller and one worker share. `posted` and `answered` count
/// jobs; the worker has work when `posted > answered`.
#[derive(Default)]
struct Slot {
    job: Mutex<Option<Job>>,
    answer: Mutex<Option<Answer>>,
    posted: AtomicU64,
    answered: AtomicU64,
    shutdown: AtomicBool,
}

struct Worker {
    slot: Arc<Slot>,
    handle: Option<JoinHandle<()>>,
}

/// `threads - 1` worker threads; the calling thread takes the first chunk.
pub struct UpdatePool {
    threads: usize,
    workers: Vec<Worker>,
    /// The peers' target actors of the current step (see the module docs).
    snapshot: Vec<Mlp>,
}

impl std::fmt::Debug for UpdatePool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "UpdatePool({} threads)", self.threads)
    }
}

/// Updates every agent of `chunk` in order (all of them, even after an
/// error) and returns the first error.
fn update_chunk<L: Learner>(chunk: &mut [L], peers: &PeerTargets<'_>) -> Result<(), LearnerError> {
    let mut first = Ok(());
    for agent in chunk {
        let r = agent.update(peers);
        if first.is_ok()
            && let Err(e) = r
        {
            first = Err(e);
        }
    }
    first
}

/// [`update_chunk`] on the `len` learners of type `L` at `agents`.
///
/// # Safety
/// `agents..agents + len` must be a live, uniquely borrowed `[L]`.
unsafe fn run_chunk<L: Learner>(agents: *mut u8, len: usize, peers: &PeerTargets<'_>) -> Result<(), LearnerError> {
    // SAFETY: the caller's contract.
    update_chunk(unsafe { std::slice::from_raw_parts_mut(agents.cast::<L>(), len) }, peers)
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // Nothing panics while a slot is locked, so poisoning cannot happen;
    // take the data either way.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Spins until `ready()` holds: busy for [`SPIN`], then `idle()` per check.
fn wait_until(ready: impl Fn() -> bool, idle: impl Fn()) {
    let start = Instant::now();
    while !ready() {
        if start.elapsed() < SPIN {
            for _ in 0..16 {
                std::hint::spin_loop();
            }
        } else {
            idle();
        }
    }
}

fn worker_loop(slot: Arc<Slot>) {
    let mut done = 0u64;
    loop {
        let has_work = || slot.shutdown.load(Ordering::Acquire) || slot.posted.load(Ordering::Acquire) > done;
        wait_until(has_work, std::thread::park);
        if slot.shutdown.load(Ordering::Acquire) {
            return;
        }
        let Some(job) = lock(&slot.job).take() else { std::process::abort() };
        // SAFETY: see `Job`: `agents..agents + len` is one chunk of a live,
        // uniquely borrowed `[L]` (initialised, aligned) with `run` made for
        // that `L`, and no other thread touches it until this worker's
        // answer is counted.
        let answer = panic::catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: see `Job`: the snapshot is live and only read until
            // this worker answers.
            let peers = PeerTargets::new(unsafe { std::slice::from_raw_parts(job.peers, job.n_peers) });
            unsafe { (job.run)(job.agents, job.len, &peers) }
        }));
        *lock(&slot.answer) = Some(answer);
        done += 1;
        slot.answered.store(done, Ordering::Release);
    }
}

impl UpdatePool {
    /// A pool that updates on `threads` threads (at least 1).
    pub fn new(threads: usize) -> Self {
        let threads = threads.max(1);
        let workers = (1..threads)
            .map(|i| {
                let slot = Arc::new(Slot::default());
                let theirs = Arc::clone(&slot);
                let handle = std::thread::Builder::new()
                    .name(format!("update-{i}"))
                    .spawn(move || worker_loop(theirs))
                    .expect("spawn update thread");
                Worker { slot, handle: Some(handle) }
            })
            .collect();
        UpdatePool { threads, workers, snapshot: Vec::new() }
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Copies the target actors of `agents[..peers]` into the snapshot
    /// (allocating only the first time, or if a shape changed).
    fn take_snapshot<L: Learner>(&mut self, agents: &[L], peers: usize) {
        self.snapshot.truncate(peers);
        for (j, a) in agents[..peers].iter().enumerate() {
            let t = a.target_actor();
            match self.snapshot.get_mut(j) {
                Some(s) if s.sizes() == t.sizes() => s.params_mut().copy_from_slice(t.params()),
                Some(s) => *s = t.clone(),
                None => self.snapshot.push(t.clone()),
            }
        }
    }

    /// One update of every learner, split into up to `threads` contiguous
    /// chunks. The target actors of the first `peers` learners (0 for
    /// independent critics) are read as they stand now, before any update
    /// (see the module docs). Every agent is updated even if another fails;
    /// the error of the lowest-index failing agent is returned. A panic in
    /// any chunk is re-raised here after every chunk has finished.
    pub fn update_all<L: Learner>(&mut self, agents: &mut [L], peers: usize) -> Result<(), LearnerError> {
        assert!(peers <= agents.len(), "{peers} peers among {} learners", agents.len());
        self.take_snapshot(agents, peers);
        let snapshot = &self.snapshot[..peers];
        let view = PeerTargets::new(snapshot);
        let n = agents.len();
        let used = self.threads.min(n.max(1));
        if used == 1 {
            return update_chunk(agents, &view);
        }
        let chunk = n.div_ceil(used);
        let mut chunks = agents.chunks_mut(chunk);
        let head = chunks.next().expect("at least one agent");
        let mut lent = 0;
        for (worker, c) in self.workers.iter().zip(chunks) {
            *lock(&worker.slot.job) = Some(Job { agents: c.as_mut_ptr().cast::<u8>(), len: c.len(), peers: snapshot.as_ptr(), n_peers: snapshot.len(), run: run_chunk::<L> });
            worker.slot.posted.fetch_add(1, Ordering::Release);
            if let Some(h) = &worker.handle {
                h.thread().unpark();
            }
            lent += 1;
        }
        let mut result = Ok(());
        let mut panicked = None;
        let mut take = |answer: Answer| match answer {
            Err(p) => panicked = panicked.take().or(Some(p)),
            Ok(Err(e)) if result.is_ok() => result = Err(e),
            Ok(_) => {}
        };
        take(panic::catch_unwind(AssertUnwindSafe(|| update_chunk(head, &view))));
        // Every lent chunk must come back before `agents` is released.
        for worker in &self.workers[..lent] {
            let slot = &worker.slot;
            let posted = slot.posted.load(Ordering::Relaxed);
            let gone = || worker.handle.as_ref().is_none_or(|h| h.is_finished());
            wait_until(
                || slot.answered.load(Ordering::Acquire) == posted,
                // A worker only ends at shutdown; one that died anyway would
                // never answer, and unwinding would free chunks it holds.
                || if gone() { std::process::abort() } else { std::thread::yield_now() },
            );
            match lock(&slot.answer).take() {
                Some(answer) => take(answer),
                // Unreachable (a worker always answers before counting),
                // and unwinding now would free chunks other workers hold.
                None => std::process::abort(),
            }
        }
        if let Some(p) = panicked {
            panic::resume_unwind(p);
        }
        result
    }
}

impl Drop for UpdatePool {
    fn drop(&mut self) {
        for w in self.workers.drain(..) {
            w.slot.shutdown.store(true, Ordering::Release);
            if let Some(h) = w.handle {
                h.thread().unpark();
                let _ = h.join();
            }
        }
    }
}
