//! Fault injection for the crash-safety tests, compiled only with the
//! `fault-injection` cargo feature (which `make test` enables). A release
//! binary built without it has none of this: the hooks below are empty and
//! `ENCIRCLE_FAULT` is never read.
//!
//! `ENCIRCLE_FAULT=after-episode:N` aborts the process (no cleanup, like
//! SIGKILL) once episode N has been logged; `in-checkpoint:N` aborts halfway
//! through writing the checkpoint taken after N episodes; `nan-weight:N` sets
//! a weight of learner 0's actor to NaN before episode N (0-based), which the
//! run must catch and report.

use super::learners::Learners;
use super::output::CsvSink;

#[cfg(feature = "fault-injection")]
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    AfterEpisode(usize),
    InCheckpoint(usize),
    NanWeight(usize),
}

/// The fault `ENCIRCLE_FAULT` asks for (none without the feature).
#[derive(Clone, Copy, Debug, Default)]
pub struct Faults {
    #[cfg(feature = "fault-injection")]
    fault: Option<Fault>,
}

#[cfg(feature = "fault-injection")]
impl Faults {
    pub fn from_env() -> Self {
        let parse = || {
            let v = std::env::var("ENCIRCLE_FAULT").ok()?;
            let (kind, n) = v.split_once(':')?;
            let n: usize = n.parse().ok()?;
            match kind {
                "after-episode" => Some(Fault::AfterEpisode(n)),
                "in-checkpoint" => Some(Fault::InCheckpoint(n)),
                "nan-weight" => Some(Fault::NanWeight(n)),
                _ => None,
            }
        };
        Faults { fault: parse() }
    }

    /// Before episode `ep` starts.
    pub fn before_episode(&self, ep: usize, learners: &mut Learners) {
        if self.fault == Some(Fault::NanWeight(ep)) {
            learners.poison_actor(0);
        }
    }

    /// After `done` episodes are logged.
    pub fn after_episode(&self, done: usize, csv: &mut CsvSink) {
        if self.fault == Some(Fault::AfterEpisode(done)) {
            let _ = csv.sync();
            std::process::abort();
        }
    }

    /// Halfway through writing the checkpoint taken after `done` episodes.
    pub fn in_checkpoint(&self, done: usize) {
        if self.fault == Some(Fault::InCheckpoint(done)) {
            std::process::abort();
        }
    }
}

#[cfg(not(feature = "fault-injection"))]
impl Faults {
    pub fn from_env() -> Self {
        Faults {}
    }
    #[inline(always)]
    pub fn before_episode(&self, _ep: usize, _learners: &mut Learners) {}
    #[inline(always)]
    pub fn after_episode(&self, _done: usize, _csv: &mut CsvSink) {}
}
