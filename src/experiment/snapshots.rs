//! Policy snapshots: the policies saved every
//! `episode.policy_snapshot_every` training episodes (episode 0 included),
//! which `eval` plays against each other (Sim III's snapshot evaluation).

use super::error::Result;
use super::learners::Learners;
use crate::spec::Spec;
use std::path::{Path, PathBuf};

/// Where training keeps the policy snapshots of `episode.policy_snapshot_every`.
pub const POLICY_SNAPSHOTS: &str = "policies_at";

/// The snapshot directory of the policies after `episode` training episodes.
pub fn policy_snapshot_dir(run: &Path, episode: usize) -> PathBuf {
    run.join(POLICY_SNAPSHOTS).join(snapshot_name(episode))
}

fn snapshot_name(episode: usize) -> String {
    format!("ep{episode:07}")
}

/// Saves the policies after `done` episodes into `snapshots` (the
/// snapshot folder under its `.partial` name until training finishes) if
/// the spec asks for a snapshot then (episode 0 included: the untrained
/// policies).
pub fn snapshot_if_due(spec: &Spec, snapshots: &Path, done: usize, learners: &Learners) -> Result<()> {
    let every = spec.episode.policy_snapshot_every;
    if every > 0 && done % every == 0 {
        learners.save(&snapshots.join(snapshot_name(done)))?;
    }
    Ok(())
}

