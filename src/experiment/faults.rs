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
//! `fail-report` at the same points, and `fail-manifest` when training's
//! outputs are in place, before its manifest. `nan-weight:N` sets a weight of learner 0's actor to
//! NaN before episode N (0-based), which the run must catch and report.
//! Several faults, separated by commas, strike each at its own point.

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
    FailManifest,
    NanWeight(usize),
}

/// The fault `ENCIRCLE_FAULT` asks for (none without the feature).
#[derive(Clone, Copy, Debug, Default)]
pub struct Faults {
    #[cfg(feature = "fault-injection")]
    faults: [Option<Fault>; 2],
}

#[cfg(feature = "fault-injection")]
impl Faults {
    pub fn from_env() -> Self {
        let parse = |v: &str| {
            let (kind, n) = v.split_once(':').unwrap_or((v, "0"));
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
                "fail-manifest" => Some(Fault::FailManifest),
                "nan-weight" => Some(Fault::NanWeight(n)),
                _ => None,
            }
        };
        let v = std::env::var("ENCIRCLE_FAULT").unwrap_or_default();
        let mut faults = [None; 2];
        for (slot, f) in faults.iter_mut().zip(v.split(',').filter(|f| !f.is_empty())) {
            *slot = parse(f);
        }
        Faults { faults }
    }

    fn has(&self, f: Fault) -> bool {
        self.faults.contains(&Some(f))
    }

    /// Aborts the process if the fault `abort` is asked for, fails if `fail` is.
    fn strike(&self, abort: Option<Fault>, fail: Option<Fault>) -> Result<()> {
        if abort.is_some_and(|f| self.has(f)) {
            std::process::abort();
        }
        if let Some(f) = fail.filter(|f| self.has(*f)) {
            return Err(super::ExperimentError::InjectedFault(format!("{f:?}")));
        }
        Ok(())
    }

    /// Before episode `ep` starts.
    pub fn before_episode(&self, ep: usize, learners: &mut Learners) {
        if self.has(Fault::NanWeight(ep)) {
            learners.poison_actor(0);
        }
    }

    /// After `done` episodes are logged.
    pub fn after_episode(&self, done: usize, csv: &mut CsvSink) {
        if self.has(Fault::AfterEpisode(done)) {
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

    /// Training's outputs are in place; its manifest is next.
    pub fn before_manifest(&self) -> Result<()> {
        self.strike(None, Some(Fault::FailManifest))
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
    #[inline(always)]
    pub fn before_manifest(&self) -> Result<()> {
        Ok(())
    }
}
