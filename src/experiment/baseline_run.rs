//! `encircle baseline`: the classical controller on seeded episodes.

use super::episode::{run_episode, Controller, EpisodeRecorder, EpisodeSummary};
use crate::env::StepMetrics;
use super::output::{f6, CsvSink, Fixed, F6};
use crate::baseline::{baseline_accels, BaselineGains};
use crate::formation::FormationState;
use crate::math::Vec2;
use crate::rng::baseline_stream;
use crate::env::Env;
use crate::sim::World;
use crate::spec::Spec;
use super::error::{ExperimentError, Result};
use std::path::Path;

struct Baseline<'a> {
    spec: &'a Spec,
    gains: BaselineGains,
}

impl Controller for Baseline<'_> {
    fn act(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) {
        baseline_accels(&env.world().state, env.formation(), self.spec, &self.gains, robots);
        *target = Vec2::zeros();
    }
}

/// One row of `steps.csv`: one per step and robot.
#[derive(serde::Serialize)]
struct StepRow {
    episode: usize,
    step: usize,
    time: F6,
    robot: usize,
    x: F6,
    y: F6,
    vx: F6,
    vy: F6,
    rho: F6,
    phi: F6,
    omega: F6,
    e_rho: F6,
    e_phi: F6,
    e_omega: F6,
    contacts: u32,
    target_x: F6,
    target_y: F6,
}

struct StepRows<'a> {
    sink: &'a mut CsvSink,
    episode: usize,
    err: Option<ExperimentError>,
}

impl EpisodeRecorder for StepRows<'_> {
    fn step(&mut self, step: usize, world: &World, f: &FormationState, m: &[StepMetrics]) {
        if self.err.is_some() {
            return;
        }
        let s = &world.state;
        for (i, (b, p)) in s.robots.iter().zip(&f.robots).enumerate() {
            let row = StepRow {
                episode: self.episode,
                step: step + 1,
                time: Fixed(s.time),
                robot: i,
                x: Fixed(b.pos.x),
                y: Fixed(b.pos.y),
                vx: Fixed(b.vel.x),
                vy: Fixed(b.vel.y),
                rho: Fixed(p.rho),
                phi: Fixed(p.phi),
                omega: Fixed(p.omega),
                e_rho: Fixed(p.e_rho),
                e_phi: Fixed(p.e_phi),
                e_omega: Fixed(p.e_omega),
                contacts: m[i].contacts,
                target_x: Fixed(s.target.pos.x),
                target_y: Fixed(s.target.pos.y),
            };
            if let Err(e) = self.sink.record(&row) {
                self.err = Some(e);
                return;
            }
        }
    }
}

/// Header of the per-episode summary: means over robots, then per robot.
pub fn episode_header(n: usize) -> Vec<String> {
    let mut h: Vec<String> = ["episode", "steps", "terminated", "enclosed", "success", "collisions", "mean_abs_e_rho", "mean_abs_e_phi", "mean_abs_e_omega"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for i in 0..n {
        for k in ["abs_e_rho", "abs_e_phi", "abs_e_omega", "collisions"] {
            h.push(format!("r{i}_{k}"));
        }
    }
    h
}

pub fn episode_row(episode: usize, s: &EpisodeSummary) -> Vec<String> {
    let n = s.robots.len() as f64;
    let mean = |f: fn(&crate::experiment::RobotSummary) -> f64| s.robots.iter().map(f).sum::<f64>() / n;
    let mut row = vec![
        episode.to_string(),
        s.steps.to_string(),
        (s.terminated as u8).to_string(),
        (s.enclosed as u8).to_string(),
        (s.success as u8).to_string(),
        s.robots.iter().map(|r| r.collisions).sum::<u32>().to_string(),
        f6(mean(|r| r.final_abs_e_rho)),
        f6(mean(|r| r.final_abs_e_phi)),
        f6(mean(|r| r.final_abs_e_omega)),
    ];
    for r in &s.robots {
        row.extend([f6(r.final_abs_e_rho), f6(r.final_abs_e_phi), f6(r.final_abs_e_omega), r.collisions.to_string()]);
    }
    row
}

/// Runs `episodes` baseline episodes with the target moving by `motion` (stream `Purpose::Baseline`, index =
/// episode) and writes `out/steps.csv` and `out/episodes.csv`. Returns the
/// summaries.
pub fn run_baseline(spec: &Spec, motion: &crate::spec::TargetMotion, episodes: usize, out: &Path) -> Result<Vec<EpisodeSummary>> {
    std::fs::create_dir_all(out).map_err(ExperimentError::io("create output directory", out))?;
    let mut staged = super::staging::Staging::new(out);
    let mut steps_csv = staged.rows("steps.csv")?;
    let header = episode_header(spec.world.robots);
    let mut episodes_csv = staged.table("episodes.csv", &header.iter().map(|s| s.as_str()).collect::<Vec<_>>())?;
    let mut ctl = Baseline { spec, gains: BaselineGains::default() };
    let steps = spec.eval.steps.unwrap_or(spec.episode.steps);
    let mut all = Vec::with_capacity(episodes);
    for ep in 0..episodes {
        let mut env = Env::new(spec, motion, baseline_stream(spec.seed, ep as u32), steps);
        let mut rows = StepRows { sink: &mut steps_csv, episode: ep, err: None };
        let summary = run_episode(&mut env, &mut ctl, &mut rows)?;
        if let Some(e) = rows.err {
            return Err(e);
        }
        episodes_csv.row(&episode_row(ep, &summary))?;
        all.push(summary);
    }
    steps_csv.close()?;
    episodes_csv.close()?;
    staged.commit()?;
    Ok(all)
}
