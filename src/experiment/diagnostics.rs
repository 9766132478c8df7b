//! `learner_diagnostics.csv`: how each learner's networks stand, every
//! [`DIAGNOSTICS_EVERY`] training episodes, so an actor that saturates at a
//! corner of the action box (the collapse of PAPER.md, "Learner collapse")
//! can be seen and dated. A new file beside `episodes.csv`; probing reads
//! the learners and never changes training (no stream is drawn), so the
//! log and the policies keep their bytes.

use super::learners::{policy_file, Learners};
use super::output::{CsvSink, Fixed, F6};
use crate::rl::LearnerDiagnostics;
use super::error::Result;

/// The file, in the run directory.
pub const DIAGNOSTICS_FILE: &str = "learner_diagnostics.csv";

/// Episodes between two probes (the report's block length).
pub const DIAGNOSTICS_EVERY: usize = 50;

/// Most recent stored transitions each probe evaluates.
pub const PROBE_ROWS: usize = 256;

/// One row: one learner after `episode` training episodes.
#[derive(serde::Serialize)]
struct DiagnosticsRow {
    episode: usize,
    learner: String,
    updates: u64,
    noise_sigma: F6,
    probe_rows: usize,
    saturated_share: F6,
    mean_abs_preact: F6,
    mean_action_0: F6,
    mean_action_1: F6,
    actor_norm: F6,
    critic_norm: F6,
    critic_loss: F6,
    mean_q: F6,
}

/// Whether a probe is due after `done` of `total` episodes.
pub fn is_due(done: usize, total: usize) -> bool {
    done > 0 && (done % DIAGNOSTICS_EVERY == 0 || done == total)
}

/// Appends one row per learner (robots by index, then `target`) probed now,
/// after `done` episodes; a learner with an empty buffer is skipped.
pub fn write_rows(sink: &mut CsvSink, done: usize, learners: &Learners) -> Result<()> {
    let n = learners.robots();
    for (i, a) in learners.agents.iter().enumerate() {
        let Some(d) = learners.diagnostics(i, PROBE_ROWS) else { continue };
        let LearnerDiagnostics { rows, saturated_share, mean_abs_preact, mean_action, actor_norm, critic_norm, critic_loss, mean_q } = d;
        let label = if i < n { i.to_string() } else { policy_file(i, n).trim_end_matches(".bin").to_string() };
        sink.record(&DiagnosticsRow {
            episode: done,
            learner: label,
            updates: a.updates(),
            noise_sigma: Fixed(a.exploration_sigma()),
            probe_rows: rows,
            saturated_share: Fixed(saturated_share),
            mean_abs_preact: Fixed(mean_abs_preact),
            mean_action_0: Fixed(mean_action[0]),
            mean_action_1: Fixed(mean_action[1]),
            actor_norm: Fixed(actor_norm),
            critic_norm: Fixed(critic_norm),
            critic_loss: Fixed(critic_loss),
            mean_q: Fixed(mean_q),
        })?;
    }
    Ok(())
}
