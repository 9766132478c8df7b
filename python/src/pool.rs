//! A few long-lived helper threads that share out one call's work with the
//! calling thread: the work is cut into chunks, claimed one at a time by
//! index, so a helper the scheduler runs late (a loaded machine) only
//! leaves more chunks to the others instead of holding up the call. The
//! threads start once, with the vector environment, not at every step (a
//! thread start costs tens of microseconds, a share of a step's work).
//!
//! What a chunk computes may not depend on which thread runs it (the
//! vector environment steps sub-environment `i` the same way on any
//! thread), so the results do not depend on the thread count.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};

/// How long a thread spins before it sleeps: a helper after its last
/// chunk, waiting for the next step's job (a vector environment stepped in
/// a loop posts one within this), and the caller waiting for the chunks
/// helpers still run (one chunk at the most). Waking a sleeping thread
/// costs tens of microseconds on a virtual machine, a good share of a step.
const SPIN: Duration = Duration::from_micros(100);

/// Spins until `ready()` or [`SPIN`] has passed; whether it is ready.
fn spin_until(ready: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    loop {
        for _ in 0..64 {
            if ready() {
                return true;
            }
            std::hint::spin_loop();
        }
        if start.elapsed() >= SPIN {
            return ready();
        }
    }
}

/// The closure of one [`Pool::run`] call, its lifetime erased.
type Task = dyn Fn(usize) + Sync + 'static;

/// One call's chunks `0..chunks`, claimed through `next`.
struct Job {
    /// Dereferenced only for a claimed chunk index below `chunks`; `run`
    /// returns (and the closure's borrows end) only after every such chunk
    /// has finished, so the pointer is valid wherever it is read.
    task: *const Task,
    chunks: usize,
    next: AtomicUsize,
    done: AtomicUsize,
    panicked: AtomicBool,
    caller: Thread,
}

// SAFETY: `task` points to a `Sync` closure that outlives every
// dereference (see the field); the rest is atomics and a thread handle.
unsafe impl Send for Job {}
unsafe impl Sync for Job {}

impl Job {
    /// Claims and runs chunks until none is left.
    fn work(&self) {
        loop {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            if i >= self.chunks {
                return;
            }
            // SAFETY: `i < chunks` and chunk `i` is not done yet, so the
            // caller is still inside `run`, waiting for it.
            let task = unsafe { &*self.task };
            if catch_unwind(AssertUnwindSafe(|| task(i))).is_err() {
                self.panicked.store(true, Ordering::Relaxed);
            }
            if self.done.fetch_add(1, Ordering::Release) + 1 == self.chunks {
                self.caller.unpark();
            }
        }
    }
}

#[derive(Default)]
struct Slot {
    job: Option<Arc<Job>>,
    /// How many jobs were posted: a helper works on each one once.
    posted: u64,
    stop: bool,
}

#[derive(Default)]
struct Shared {
    slot: Mutex<Slot>,
    wake: Condvar,
    /// `Slot::posted`, readable without the lock (what a helper spins on).
    posted: AtomicU64,
}

impl Shared {
    fn slot(&self) -> MutexGuard<'_, Slot> {
        // Nothing that holds the lock can panic; a poisoned lock still
        // holds a consistent slot.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The calling thread and `helpers` threads (see the module doc).
pub struct Pool {
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    /// The process the helpers run in: a forked child has none of them.
    owner: u32,
}

impl Pool {
    /// A pool with up to `helpers` helper threads (fewer if the system
    /// refuses to start more: the caller alone still does all the work).
    pub fn new(helpers: usize) -> Pool {
        let shared = Arc::new(Shared::default());
        let helpers = (0..helpers)
            .map_while(|k| {
                let s = Arc::clone(&shared);
                thread::Builder::new().name(format!("encircle-step-{k}")).spawn(move || helper(&s)).ok()
            })
            .collect();
        Pool { shared, helpers, owner: std::process::id() }
    }

    /// False in a process forked from the one that started the helpers
    /// (they do not run there): make a new pool, and `forget` this one.
    pub fn usable(&self) -> bool {
        self.owner == std::process::id()
    }

    /// Threads that work on a call: the caller and the helpers.
    pub fn threads(&self) -> usize {
        1 + self.helpers.len()
    }

    /// Runs `task(i)` for every `i` in `0..chunks`, each exactly once, on
    /// the calling thread and the helpers; returns when all are done.
    /// False if any panicked (the others still ran).
    pub fn run(&self, chunks: usize, task: &(dyn Fn(usize) + Sync)) -> bool {
        if chunks == 0 {
            return true;
        }
        let task: *const (dyn Fn(usize) + Sync + '_) = task;
        // SAFETY: only the lifetime changes; see `Job::task` for why no
        // dereference outlives this call.
        let task: *const Task = unsafe { std::mem::transmute(task) };
        let job = Arc::new(Job { task, chunks, next: AtomicUsize::new(0), done: AtomicUsize::new(0), panicked: AtomicBool::new(false), caller: thread::current() });
        if !self.helpers.is_empty() {
            let mut slot = self.shared.slot();
            slot.job = Some(Arc::clone(&job));
            slot.posted += 1;
            self.shared.posted.store(slot.posted, Ordering::Release);
            drop(slot);
            self.shared.wake.notify_all();
        }
        job.work();
        // Wait for the chunks helpers still run: a short spin (they are
        // usually about to finish), then sleep until the last one wakes us.
        let finished = || job.done.load(Ordering::Acquire) >= chunks;
        if !spin_until(finished) {
            while !finished() {
                thread::park();
            }
        }
        if !self.helpers.is_empty() {
            // A helper that wakes only now finds no job (or this one, with
            // no chunk left, which it never runs).
            self.shared.slot().job = None;
        }
        !job.panicked.load(Ordering::Relaxed)
    }
}

fn helper(shared: &Shared) {
    let mut seen = 0;
    loop {
        spin_until(|| shared.posted.load(Ordering::Acquire) != seen);
        let job = {
            let mut slot = shared.slot();
            while slot.posted == seen && !slot.stop {
                slot = shared.wake.wait(slot).unwrap_or_else(|e| e.into_inner());
            }
            if slot.stop {
                return;
            }
            seen = slot.posted;
            slot.job.clone()
        };
        if let Some(job) = job {
            job.work();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        if !self.usable() {
            return; // no helper to stop or join in a forked child
        }
        self.shared.slot().stop = true;
        self.shared.wake.notify_all();
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_chunk_runs_once_whatever_the_threads() {
        for helpers in 0..4 {
            let pool = Pool::new(helpers);
            for chunks in [0, 1, 3, 64, 1000] {
                let hits: Vec<AtomicUsize> = (0..chunks).map(|_| AtomicUsize::new(0)).collect();
                assert!(pool.run(chunks, &|i| {
                    hits[i].fetch_add(1, Ordering::Relaxed);
                }));
                assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1), "helpers {helpers}, chunks {chunks}");
            }
        }
    }

    #[test]
    fn a_panicking_chunk_is_reported_and_the_others_run() {
        let pool = Pool::new(1);
        let ran = AtomicUsize::new(0);
        let ok = pool.run(16, &|i| {
            ran.fetch_add(1, Ordering::Relaxed);
            if i == 5 {
                panic!("chunk 5");
            }
        });
        assert!(!ok);
        assert_eq!(ran.load(Ordering::Relaxed), 16);
        assert!(pool.run(4, &|_| {}), "the pool still works after a panic");
    }
}
