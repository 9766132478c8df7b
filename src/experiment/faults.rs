//! Fault injection for the crash-safety tests, compiled only with the
//! `fault-injection` cargo feature (which `make test` enables). A release
//! binary built without it has none of this: the hooks below are empty and
//! `ENCIRCLE_FAULT` is never read.
//!
//! `ENCIRCLE_FAULT` names one fault. Aborts (no cleanup, like SIGKILL):
//! `after-episode:N` once episode N has been logged; `in-checkpoint:N`
//! halfway through writing the checkpoint taken after N episodes;
//! `before-policies` once the training log is complete and its final
//! checkpoint written, before the policies; `in-eval:N` after N evaluation
//! episodes; `in-report` once a report's text files are written, before its
//! figures. Errors (as a full disk gives them, so the command's own
//! cleanup runs): `fail-checkpoint:N`, `fail-policies`, `fail-eval:N`,
//! `fail-report` at the same points. `nan-weight:N` sets a weight of learner 0's actor to
//! NaN before episode N (0-based), which the run must catch and report.

use super::learners::Learners;
use super::output::CsvSink;
use super::error::Result;

#[cfg(feature = "fault-injection")]
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    AfterEpisode(usize),
    InCheckpoint(usize),
    FailCheckpoint(usize),
    BeforePolicies,
    FailPolicies,
    InEval(usize),
    FailEval(usize),
    InReport,
    FailReport,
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
            let (kind, n) = v.split_once(':').unwrap_or((v.as_str(), "0"));
            let n: usize = n.parse().ok()?;
            match kind {
                "after-episode" => Some(Fault::AfterEpisode(n)),
                "in-checkpoint" => Some(Fault::InCheckpoint(n)),
                "fail-checkpoint" => Some(Fault::FailCheckpoint(n)),
                "before-policies" => Some(Fault::BeforePolicies),
                "fail-policies" => Some(Fault::FailPolicies),
                "in-eval" => Some(Fault::InEval(n)),
                "fail-eval" => Some(Fault::FailEval(n)),
                "in-report" => Some(Fault::InReport),
                "fail-report" => Some(Fault::FailReport),
                "nan-weight" => Some(Fault::NanWeight(n)),
                _ => None,
            }
        };
        Faults { fault: parse() }
    }

    /// Aborts the process if the fault is `abort`, fails if it is `fail`.
    fn strike(&self, abort: Option<Fault>, fail: Option<Fault>) -> Result<()> {
        if self.fault.is_some() && self.fault == abort {
            std::process::abort();
        }
        if self.fault.is_some() && self.fault == fail {
            return Err(super::ExperimentError::InjectedFault(format!("{:?}", self.fault.expect("checked"))));
        }
        Ok(())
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
    pub fn in_checkpoint(&self, done: usize) -> Result<()> {
        self.strike(Some(Fault::InCheckpoint(done)), Some(Fault::FailCheckpoint(done)))
    }

    /// Training's log is complete and checkpointed; the policies are next.
    pub fn before_policies(&self) {
        let _ = self.strike(Some(Fault::BeforePolicies), None);
    }

    /// While the policies are written.
    pub fn in_policies(&self) -> Result<()> {
        self.strike(None, Some(Fault::FailPolicies))
    }

    /// After `done` evaluation episodes (all controllers counted).
    pub fn in_eval(&self, done: usize) -> Result<()> {
        self.strike(Some(Fault::InEval(done)), Some(Fault::FailEval(done)))
    }

    /// A report's text files are written, its figures are next.
    pub fn in_report(&self) -> Result<()> {
        self.strike(Some(Fault::InReport), Some(Fault::FailReport))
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
    #[inline(always)]
    pub fn before_policies(&self) {}
    #[inline(always)]
    pub fn in_policies(&self) -> Result<()> {
        Ok(())
    }
    #[inline(always)]
    pub fn in_eval(&self, _done: usize) -> Result<()> {
        Ok(())
    }
    #[inline(always)]
    pub fn in_report(&self) -> Result<()> {
        Ok(())
    }
}
