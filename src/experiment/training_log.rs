//! The training log `episodes.csv`: one row per episode and learner
//! (robots by index, then `target` in Sim III, whose error columns are
//! empty).

use super::episode::EpisodeSummary;
use super::error::Result;
use super::learners::Learners;
use super::output::{CsvSink, Fixed, F6};

/// One row of the training `episodes.csv`: one per episode and learner
/// (robots by index, then `target` in Sim III, whose error columns are empty).
#[derive(serde::Serialize)]
struct TrainRow {
    episode: usize,
    learner: String,
    steps: usize,
    terminated: u8,
    enclosed: u8,
    mean_abs_e_rho: Option<F6>,
    mean_abs_e_phi: Option<F6>,
    mean_abs_e_omega: Option<F6>,
    final_abs_e_rho: Option<F6>,
    final_abs_e_phi: Option<F6>,
    final_abs_e_omega: Option<F6>,
    collisions: u32,
    reward: F6,
    min_separation: Option<F6>,
}

/// Appends episode `ep`'s rows (`s`; the learned target's from `learners`).
pub fn write_rows(csv: &mut CsvSink, ep: usize, s: &EpisodeSummary, learners: &Learners) -> Result<()> {
    let row = |learner: String, collisions: u32, reward: f64| TrainRow {
        episode: ep,
        learner,
        steps: s.steps,
        terminated: s.terminated as u8,
        enclosed: s.enclosed as u8,
        mean_abs_e_rho: None,
        mean_abs_e_phi: None,
        mean_abs_e_omega: None,
        final_abs_e_rho: None,
        final_abs_e_phi: None,
        final_abs_e_omega: None,
        collisions,
        reward: Fixed(reward),
        min_separation: None,
    };
    for (i, r) in s.robots.iter().enumerate() {
        csv.record(&TrainRow {
            mean_abs_e_rho: Some(Fixed(r.mean_abs_e_rho)),
            mean_abs_e_phi: Some(Fixed(r.mean_abs_e_phi)),
            mean_abs_e_omega: Some(Fixed(r.mean_abs_e_omega)),
            final_abs_e_rho: Some(Fixed(r.final_abs_e_rho)),
            final_abs_e_phi: Some(Fixed(r.final_abs_e_phi)),
            final_abs_e_omega: Some(Fixed(r.final_abs_e_omega)),
            min_separation: Some(Fixed(r.min_separation)),
            ..row(i.to_string(), r.collisions, r.cumulative_reward)
        })?;
    }
    if learners.has_learned_target() {
        csv.record(&row("target".into(), learners.target_collisions, learners.target_reward))?;
    }
    Ok(())
}

