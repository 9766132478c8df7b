//! `encircle train`: the training loop of Fig. 5 and its outputs.

use super::episode::{run_episode, EpisodeSummary};
use super::learners::Learners;
use super::manifest::{record_stage, stage};
use super::output::{f6, write_atomic, CsvSink};
use crate::rng::{stream, Purpose};
use crate::sim::World;
use crate::spec::{to_ron_string, Spec};
use anyhow::{Context, Result};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// How to run a training job (not part of the experiment: no effect on results).
#[derive(Clone, Debug)]
pub struct TrainOptions {
    pub out: PathBuf,
    /// Overrides `episode.episodes` (e.g. for a quick run).
    pub episodes: Option<usize>,
    pub threads: usize,
    /// Show a progress bar on stderr (only drawn when stderr is a terminal).
    pub progress: bool,
}

/// What a training run measured.
#[derive(Clone, Debug)]
pub struct TrainReport {
    pub episodes: usize,
    pub env_steps: u64,
    pub seconds: f64,
    /// Robot 0's per-episode summaries are in the CSV; these are the last
    /// episode's, for quick reporting.
    pub last: EpisodeSummary,
}

/// Header of the training `episodes.csv`: one row per episode and learner
/// (robots by index, then `target` in Sim III, whose error columns are empty).
pub const TRAIN_HEADER: [&str; 14] = [
    "episode", "learner", "steps", "terminated", "enclosed", "mean_abs_e_rho", "mean_abs_e_phi", "mean_abs_e_omega",
    "final_abs_e_rho", "final_abs_e_phi", "final_abs_e_omega", "collisions", "reward", "min_separation",
];

fn write_rows(csv: &mut CsvSink, ep: usize, s: &EpisodeSummary, learners: &Learners, learned_target: bool) -> Result<()> {
    for (i, r) in s.robots.iter().enumerate() {
        csv.row([
            ep.to_string(),
            i.to_string(),
            s.steps.to_string(),
            (s.terminated as u8).to_string(),
            (s.enclosed as u8).to_string(),
            f6(r.mean_abs_e_rho),
            f6(r.mean_abs_e_phi),
            f6(r.mean_abs_e_omega),
            f6(r.final_abs_e_rho),
            f6(r.final_abs_e_phi),
            f6(r.final_abs_e_omega),
            r.collisions.to_string(),
            f6(r.cumulative_reward),
            f6(r.min_separation),
        ])?;
    }
    if learned_target {
        let e = String::new();
        csv.row([
            ep.to_string(),
            "target".into(),
            s.steps.to_string(),
            (s.terminated as u8).to_string(),
            (s.enclosed as u8).to_string(),
            e.clone(),
            e.clone(),
            e.clone(),
            e.clone(),
            e.clone(),
            e.clone(),
            learners.target_collisions.to_string(),
            f6(learners.target_reward),
            e,
        ])?;
    }
    Ok(())
}

/// Trains every learner of `spec` and writes `out/spec.ron`,
/// `out/episodes.csv`, `out/policies/` and `out/manifest.json`.
pub fn train(spec: &Spec, opts: &TrainOptions) -> Result<TrainReport> {
    let out = &opts.out;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create output directory {}", out.display()))?;
    let mut spec = spec.clone();
    if let Some(e) = opts.episodes {
        spec.episode.episodes = e;
    }
    write_atomic(&out.join("spec.ron"), to_ron_string(&spec).as_bytes())?;
    let learned_target = matches!(spec.target_motion, crate::spec::TargetMotion::Learned);
    let mut learners = Learners::new(&spec, opts.threads);
    let mut world = World::new(&spec.world, &spec.target_motion, stream(spec.seed, Purpose::Env, 0));
    let mut csv = CsvSink::create(&out.join("episodes.csv"), &TRAIN_HEADER)?;
    let episodes = spec.episode.episodes;
    let bar = progress_bar(opts.progress, episodes as u64);
    let start = Instant::now();
    let mut env_steps = 0u64;
    let mut avg_reward = MovingAverage::new(100);
    let mut last = EpisodeSummary::default();
    for ep in 0..episodes {
        learners.start_episode();
        let result = run_episode(&spec, &mut world, spec.episode.steps, spec.eval.success_window, &mut learners, &mut ());
        let s = match result {
            Ok(s) => s,
            Err(e) => {
                // Keep what was logged so far, then report.
                csv.finish()?;
                return Err(e.context(format!("training {} stopped in episode {ep}; {} holds episodes 0..{ep}", spec.name, out.join("episodes.csv").display())));
            }
        };
        env_steps += s.steps as u64;
        write_rows(&mut csv, ep, &s, &learners, learned_target)?;
        avg_reward.push(s.robots[0].cumulative_reward);
        if let Some(b) = &bar {
            b.set_position(ep as u64 + 1);
            if ep % 10 == 0 || ep + 1 == episodes {
                let rate = env_steps as f64 / start.elapsed().as_secs_f64().max(1e-9);
                b.set_message(format!("{rate:.0} env-steps/s, robot 0 reward (100-ep avg) {:.1}", avg_reward.mean()));
            }
        }
        last = s;
    }
    csv.finish()?;
    learners.save(&out.join("policies"))?;
    if let Some(b) = bar {
        b.finish();
    }
    let seconds = start.elapsed().as_secs_f64();
    record_stage(out, "train", stage(seconds, opts.threads, Some(env_steps)))?;
    Ok(TrainReport { episodes, env_steps, seconds, last })
}

fn progress_bar(enabled: bool, len: u64) -> Option<indicatif::ProgressBar> {
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] episode {pos}/{len} ETA {eta} | {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    Some(b)
}

/// Mean of the last `n` values.
pub struct MovingAverage {
    buf: Vec<f64>,
    next: usize,
    full: bool,
}

impl MovingAverage {
    pub fn new(n: usize) -> Self {
        MovingAverage { buf: vec![0.0; n.max(1)], next: 0, full: false }
    }
    pub fn push(&mut self, x: f64) {
        self.buf[self.next] = x;
        self.next = (self.next + 1) % self.buf.len();
        self.full |= self.next == 0;
    }
    pub fn mean(&self) -> f64 {
        let k = if self.full { self.buf.len() } else { self.next };
        if k == 0 { 0.0 } else { self.buf[..k].iter().sum::<f64>() / k as f64 }
    }
}

