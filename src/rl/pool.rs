//! Persistent worker threads for [`UpdatePool::update_all`].
//!
//! Spawning threads every env step costs more than it saves on this kind of
//! machine (a new stack is mapped and unmapped each time, ~150 µs per step
//! measured with `encircle bench --robots 2 --threads 2`), so the workers
//! live as long as the pool and are handed one contiguous chunk of agents
//! per step. Agents are independent and each chunk is updated in index
//! order, so the result does not depend on the number of threads.

use crate::rl::ddpg::{DdpgAgent, DdpgError};
use std::panic::{self, AssertUnwindSafe};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;

/// A chunk of agents lent to a worker for one step.
struct Job {
    agents: *mut DdpgAgent,
    len: usize,
}

// SAFETY: a `Job` is only created by `update_all`, which holds the unique
// borrow of the agents and does not return before the worker has answered.
unsafe impl Send for Job {}

type Answer = std::thread::Result<Result<(), DdpgError>>;

struct Worker {
    jobs: Sender<Job>,
    answers: Receiver<Answer>,
    handle: Option<JoinHandle<()>>,
}

/// `threads - 1` worker threads; the calling thread takes the first chunk.
pub struct UpdatePool {
    threads: usize,
    workers: Vec<Worker>,
}

impl std::fmt::Debug for UpdatePool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "UpdatePool({} threads)", self.threads)
    }
}

/// Updates every agent of `chunk` in order (all of them, even after an
/// error) and returns the first error.
fn update_chunk(chunk: &mut [DdpgAgent]) -> Result<(), DdpgError> {
    let mut first = Ok(());
    for agent in chunk {
        let r = agent.update();
        if first.is_ok()
            && let Err(e) = r
        {
            first = Err(e);
        }
    }
    first
}

fn worker_loop(jobs: Receiver<Job>, answers: Sender<Answer>) {
    while let Ok(job) = jobs.recv() {
        // SAFETY: see `Job`; no other thread touches this chunk until we answer.
        let chunk = unsafe { std::slice::from_raw_parts_mut(job.agents, job.len) };
        let answer = panic::catch_unwind(AssertUnwindSafe(|| update_chunk(chunk)));
        if answers.send(answer).is_err() {
            return;
        }
    }
}

impl UpdatePool {
    /// A pool that updates on `threads` threads (at least 1).
    pub fn new(threads: usize) -> Self {
        let threads = threads.max(1);
        let workers = (1..threads)
            .map(|i| {
                let (jobs, job_rx) = channel::<Job>();
                let (answer_tx, answers) = channel::<Answer>();
                let handle = std::thread::Builder::new()
                    .name(format!("update-{i}"))
                    .spawn(move || worker_loop(job_rx, answer_tx))
                    .expect("spawn update thread");
                Worker { jobs, answers, handle: Some(handle) }
            })
            .collect();
        UpdatePool { threads, workers }
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// One DDPG update of every agent, split into up to `threads` contiguous
    /// chunks. Every agent is updated even if another fails; the error of
    /// the lowest-index failing agent is returned. A panic in any chunk is
    /// re-raised here after every chunk has finished.
    pub fn update_all(&mut self, agents: &mut [DdpgAgent]) -> Result<(), DdpgError> {
        let n = agents.len();
        let used = self.threads.min(n.max(1));
        if used == 1 {
            return update_chunk(agents);
        }
        let chunk = n.div_ceil(used);
        let mut chunks = agents.chunks_mut(chunk);
        let head = chunks.next().expect("at least one agent");
        let mut lent = 0;
        for (worker, c) in self.workers.iter().zip(chunks) {
            let job = Job { agents: c.as_mut_ptr(), len: c.len() };
            if worker.jobs.send(job).is_err() {
                // Unreachable (workers only exit when the pool drops), and
                // unwinding now would free chunks other workers still hold.
                std::process::abort();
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
        take(panic::catch_unwind(AssertUnwindSafe(|| update_chunk(head))));
        // Every lent chunk must come back before `agents` is released.
        for worker in &self.workers[..lent] {
            match worker.answers.recv() {
                Ok(answer) => take(answer),
                Err(_) => std::process::abort(),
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
            drop(w.jobs);
            if let Some(h) = w.handle {
                let _ = h.join();
            }
        }
    }
}
