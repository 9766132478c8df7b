//! `encircle train`: the training loop of Fig. 5 and its outputs.

use super::episode::{run_episode, EpisodeSummary};
use super::learners::Learners;
use super::diagnostics::{self, DIAGNOSTICS_FILE};
use super::manifest::{record_stage, stage};
use super::output::{write_atomic, CsvSink, Fixed, F6};
use super::staging::Staging;
use crate::rng::env_stream;
use crate::env::Env;
use crate::sim::World;
use crate::spec::{to_ron_string, Spec};
use super::checkpoint::Progress;
use super::faults::Faults;
use super::error::{ExperimentError, Result};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How to run a training job (not part of the experiment: no effect on results).
#[derive(Clone, Debug)]
pub struct TrainOptions {
    pub out: PathBuf,
    pub threads: usize,
    /// Show a progress bar on stderr (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Continue `out`'s interrupted run from its latest checkpoint.
    pub resume: bool,
    /// Delete an existing run in `out` instead of refusing to start.
    pub force: bool,
    /// The command that continues the run after a signal stopped it, for
    /// the message (default `encircle train --resume OUT`; a study cell
    /// names its `encircle study ... --cell K`, which also evaluates).
    pub resume_with: Option<String>,
}

/// Training stopped by a signal after writing a checkpoint: the run is
/// whole and resumes with `resume` (`encircle train --resume RUN` unless
/// [`TrainOptions::resume_with`] says otherwise; exit status
/// [`Interrupted::EXIT_CODE`]).
#[derive(Debug, thiserror::Error)]
#[error("interrupted after episode {episodes_done} of {}; checkpoint written, continue with: {resume}", run.display())]
pub struct Interrupted {
    pub episodes_done: usize,
    pub run: PathBuf,
    pub resume: String,
}

impl Interrupted {
    /// The process exit status of an interrupted, resumable run (neither
    /// success nor failure: a scheduler may requeue it).
    pub const EXIT_CODE: i32 = crate::error::INTERRUPTED;
}

/// What a training run measured.
#[derive(Clone, Debug)]
pub struct TrainReport {
    pub episodes: usize,
    pub env_steps: u64,
    pub seconds: f64,
    /// Robot 0's per-episode summaries are in the CSV; these are the last
    /// episode's, for quick reporting (none when this command only resumed
    /// the final stage, after every episode had run).
    pub last: Option<EpisodeSummary>,
}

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

fn write_rows(csv: &mut CsvSink, ep: usize, s: &EpisodeSummary, learners: &Learners, learned_target: bool) -> Result<()> {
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
    if learned_target {
        csv.record(&row("target".into(), learners.target_collisions, learners.target_reward))?;
    }
    Ok(())
}

/// Files and folders a training run writes into its directory.
const RUN_OUTPUTS: [&str; 11] = [
    "spec.ron",
    "episodes.csv",
    "episodes.csv.partial",
    DIAGNOSTICS_FILE,
    "learner_diagnostics.csv.partial",
    "policies",
    "policies.partial",
    POLICY_SNAPSHOTS,
    "policies_at.partial",
    "manifest.json",
    super::checkpoint::CHECKPOINT_DIR,
];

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
fn snapshot_if_due(spec: &Spec, snapshots: &Path, done: usize, learners: &Learners) -> Result<()> {
    let every = spec.episode.policy_snapshot_every;
    if every > 0 && done % every == 0 {
        learners.save(&snapshots.join(snapshot_name(done)))?;
    }
    Ok(())
}

/// Whether a file of a run directory was written by `eval` or `plot`.
fn is_derived_output(name: &str) -> bool {
    (name.starts_with("eval_") || name.starts_with("trajectory_")) && (name.ends_with(".csv") || name.ends_with(".md"))
        || name.ends_with(".png")
}

/// A fresh run must not land on an existing one: refuse unless `force`,
/// and with `force` remove every file an earlier run wrote there.
fn prepare_fresh_dir(out: &Path, force: bool) -> Result<()> {
    let existing: Vec<&str> = RUN_OUTPUTS.iter().copied().filter(|f| out.join(f).exists()).collect();
    if existing.is_empty() {
        return Ok(());
    }
    if !force {
        let hint = if super::checkpoint::latest_path(out).exists() {
            format!("it holds an interrupted run: continue it with `encircle train --resume {}`, or", out.display())
        } else {
            "it holds a run:".to_string()
        };
        return Err(ExperimentError::RunExists { out: out.to_path_buf(), existing: existing.join(", "), hint });
    }
    for f in existing {
        let p = out.join(f);
        let r = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        r.map_err(ExperimentError::io("remove", &p))?;
    }
    for e in std::fs::read_dir(out).map_err(ExperimentError::io("list", out))?.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if is_derived_output(&name) {
            std::fs::remove_file(e.path()).map_err(ExperimentError::io("remove", e.path()))?;
        }
    }
    Ok(())
}

/// Set by the signal handler (Ctrl-C = SIGINT, and SIGTERM and SIGHUP, as a
/// cluster scheduler sends them before preempting or cancelling a job); the
/// loop checkpoints and stops after the current episode.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn install_ctrl_c_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Fails only if another handler is installed; then a signal just
        // kills the run, and the last periodic checkpoint still stands.
        let _ = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst));
    });
}

/// Trains every learner of `spec` and writes `out/spec.ron`,
/// `out/episodes.csv`, `out/policies/` and `out/manifest.json`, with a
/// checkpoint in `out/checkpoints/` every `episode.checkpoint_every`
/// episodes and on Ctrl-C (removed when the run completes).
///
/// With `opts.resume`, `spec` must be the run's own `out/spec.ron`, and
/// training continues from the latest checkpoint; the finished run is
/// byte-identical to one that was never interrupted.
pub fn train(spec: &Spec, opts: &TrainOptions) -> Result<TrainReport> {
    let out = &opts.out;
    let _lock = super::lock::lock_run(out, "encircle train")?;
    if opts.resume {
        super::checkpoint::ensure_resumable(out)?;
    } else {
        std::fs::create_dir_all(out).map_err(ExperimentError::io("create output directory", out))?;
        prepare_fresh_dir(out, opts.force)?;
        write_atomic(&out.join("spec.ron"), to_ron_string(&spec).as_bytes())?;
    }
    let spec_sha = super::checkpoint::spec_hash(out)?;
    let kernels = super::checkpoint::note_kernels(out)?;
    // The log, the diagnostics and the snapshots are the state the
    // checkpoint refers to: kept on a failure while it stands.
    let mut staged = Staging::resumable(out, super::checkpoint::latest_path(out));
    staged.keep("episodes.csv")?;
    staged.keep(DIAGNOSTICS_FILE)?;
    let snapshots = staged.keep(POLICY_SNAPSHOTS)?;
    let learned_target = matches!(spec.target_motion, crate::spec::TargetMotion::Learned);
    let mut learners = Learners::new(&spec, opts.threads);
    let mut env = Env::new(&spec, &spec.target_motion, env_stream(spec.seed), spec.episode.steps);
    let csv_path = out.join("episodes.csv");
    let diagnostics_path = out.join(DIAGNOSTICS_FILE);
    let (mut progress, mut csv, mut diagnostics) = if opts.resume {
        let p = super::checkpoint::restore(&super::checkpoint::latest_path(out), &spec_sha, env.world_mut(), &mut learners)?;
        (p, CsvSink::resume(&csv_path, p.csv_len)?, CsvSink::resume(&diagnostics_path, p.diagnostics_len)?)
    } else {
        let p = Progress { episodes_done: 0, env_steps: 0, seconds: 0.0, csv_len: 0, diagnostics_len: 0 };
        (p, CsvSink::for_rows(&csv_path)?, CsvSink::for_rows(&diagnostics_path)?)
    };
    install_ctrl_c_handler();
    let faults = Faults::from_env();
    let episodes = spec.episode.episodes;
    let every = spec.episode.checkpoint_every;
    let bar = progress_bar(opts.progress, episodes as u64);
    if let Some(b) = &bar {
        b.set_position(progress.episodes_done as u64);
    }
    let start = Instant::now();
    let steps_at_start = progress.env_steps;
    let mut avg_reward = MovingAverage::new(100);
    let mut log_line = ProgressLog::new(progress.episodes_done, episodes);
    let mut last = None;
    let checkpoint = |progress: &mut Progress, csv: &mut CsvSink, diagnostics: &mut CsvSink, world: &World, learners: &Learners| -> Result<()> {
        progress.csv_len = csv.sync()?;
        progress.diagnostics_len = diagnostics.sync()?;
        let mut p = *progress;
        p.seconds += start.elapsed().as_secs_f64();
        let bytes = super::checkpoint::encode(&spec_sha, &p, world, learners);
        super::checkpoint::write(out, &bytes, &faults, p.episodes_done).map_err(|e| {
            // The write removed its partial file; an earlier checkpoint, if
            // any, stands, and the log beyond it is cut back on resume.
            let kept = if super::checkpoint::latest_path(out).exists() {
                format!("; the last good checkpoint is kept: free some space and continue with `{}`", resume_hint(opts))
            } else {
                "; no checkpoint was written before it, so there is nothing to resume".to_string()
            };
            ExperimentError::CheckpointFailed { name: spec.name.clone(), episode: p.episodes_done, kept, source: Box::new(e) }
        })
    };
    let resumed_at = progress.episodes_done;
    if progress.episodes_done == 0 {
        snapshot_if_due(&spec, &snapshots, 0, &learners)?;
    }
    for ep in progress.episodes_done..episodes {
        learners.start_episode();
        faults.before_episode(ep, &mut learners);
        let result = run_episode(&mut env, spec.eval.success_window, &mut learners, &mut ())
            .and_then(|s| learners.check_finite_params().map(|_| s).map_err(|source| ExperimentError::AfterLastStep { source }));
        let s = match result {
            Ok(s) => s,
            Err(e) => {
                // The last checkpoint and the log it refers to stay; without
                // one, the log goes with the failed run.
                let kept = if super::checkpoint::latest_path(out).exists() {
                    format!("; the last good checkpoint is kept: continue with `{}`", resume_hint(opts))
                } else {
                    "; no checkpoint was written yet, so nothing is kept".to_string()
                };
                return Err(ExperimentError::TrainingStopped { name: spec.name.clone(), episode: ep, kept, source: Box::new(e) });
            }
        };
        progress.env_steps += s.steps as u64;
        write_rows(&mut csv, ep, &s, &learners, learned_target)?;
        if diagnostics::is_due(ep + 1, episodes) {
            diagnostics::write_rows(&mut diagnostics, ep + 1, &learners)?;
        }
        progress.episodes_done = ep + 1;
        snapshot_if_due(&spec, &snapshots, ep + 1, &learners)?;
        faults.after_episode(ep + 1, &mut csv);
        avg_reward.push(s.robots[0].cumulative_reward);
        let rate = || (progress.env_steps - steps_at_start) as f64 / start.elapsed().as_secs_f64().max(1e-9);
        match &bar {
            Some(b) => {
                b.set_position(ep as u64 + 1);
                if ep % 10 == 0 || ep + 1 == episodes {
                    b.set_message(format!("{:.0} env-steps/s, robot 0 reward (100-ep avg) {:.1}", rate(), avg_reward.mean()));
                }
            }
            None if opts.progress => log_line.report(ep + 1, episodes, rate(), start.elapsed().as_secs_f64()),
            None => {}
        }
        last = Some(s);
        let done = ep + 1 == episodes;
        if INTERRUPTED.load(Ordering::SeqCst) && !done {
            checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners)?;
            if let Some(b) = &bar {
                b.abandon();
            }
            return Err(Interrupted { episodes_done: ep + 1, run: out.clone(), resume: resume_hint(opts) }.into());
        }
        if every > 0 && (ep + 1) % every == 0 && !done {
            checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners)?;
        }
    }
    // The whole log is in. A final checkpoint lets a failure from here on
    // (the policies cannot be written, a full disk) resume into this last
    // stage without training again.
    if progress.episodes_done > resumed_at {
        checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners)?;
    }
    let mut files = write_final_outputs(csv, diagnostics, staged, &learners, &faults)
        .map_err(|e| ExperimentError::FinalOutputs { name: spec.name.clone(), resume: resume_hint(opts), source: Box::new(e) })?;
    files.insert(0, "spec.ron".to_string());
    if let Some(b) = bar {
        b.finish();
    }
    let seconds = progress.seconds + start.elapsed().as_secs_f64();
    // Recorded before the checkpoint goes: a crash in between resumes into
    // this stage again instead of leaving a run that is neither.
    let train_stage = super::manifest::Stage { kernels, ..stage(seconds, opts.threads, Some(progress.env_steps)) };
    record_stage(out, "train", train_stage.with_files(files))?;
    let ckpt_dir = out.join(super::checkpoint::CHECKPOINT_DIR);
    if ckpt_dir.exists() {
        std::fs::remove_dir_all(&ckpt_dir).map_err(ExperimentError::io("remove", &ckpt_dir))?;
    }
    Ok(TrainReport { episodes, env_steps: progress.env_steps, seconds, last })
}

/// The command that continues the run in `opts.out`.
fn resume_hint(opts: &TrainOptions) -> String {
    opts.resume_with.clone().unwrap_or_else(|| format!("encircle train --resume {}", opts.out.display()))
}

/// Training's last stage, once every episode ran and the final checkpoint
/// stands: the logs closed, the policies written, all renamed into place
/// together; returns the names of the outputs.
fn write_final_outputs(csv: CsvSink, diagnostics: CsvSink, mut staged: Staging, learners: &Learners, faults: &Faults) -> Result<Vec<String>> {
    csv.close()?;
    diagnostics.close()?;
    faults.before_policies();
    learners.save(&staged.dir("policies")?)?;
    faults.in_policies()?;
    staged.commit()
}

/// Progress for logs (stderr not a terminal, e.g. a batch job): a plain line
/// each time another 5 % of the episodes is done, so a long job's log is
/// never silent.
struct ProgressLog {
    next: usize,
    first: usize,
}

impl ProgressLog {
    fn new(done: usize, episodes: usize) -> Self {
        ProgressLog { next: next_report(done, episodes), first: done }
    }

    fn report(&mut self, done: usize, episodes: usize, rate: f64, seconds: f64) {
        if done < self.next {
            return;
        }
        self.next = next_report(done, episodes);
        let per_episode = seconds / (done - self.first).max(1) as f64;
        let eta = per_episode * (episodes - done) as f64;
        // A closed or full stderr loses the line, not the run.
        let _ = writeln!(
            std::io::stderr(),
            "episode {done}/{episodes} ({:.0} %), {rate:.0} env-steps/s, elapsed {}, ETA {}",
            100.0 * done as f64 / episodes as f64,
            clock(seconds),
            clock(eta)
        );
    }
}

/// The episode count at which the next progress line is due (every 5 %).
fn next_report(done: usize, episodes: usize) -> usize {
    let step = episodes.div_ceil(20).max(1);
    ((done / step + 1) * step).min(episodes)
}

/// Seconds as `1h02m03s`, `4m05s` or `6s`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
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

