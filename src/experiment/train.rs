//! `encircle train`: the training loop of Fig. 5 and its outputs.

use super::episode::{run_episode, EpisodeSummary};
use super::progress::ProgressDisplay;
use super::snapshots::{self, POLICY_SNAPSHOTS};
use super::training_log;
use super::learners::Learners;
use super::diagnostics::{self, DIAGNOSTICS_FILE};
use super::manifest::{record_stage, stage};
use super::output::{write_atomic, CsvSink};
use super::staging::Staging;
use crate::env::Env;
use crate::sim::World;
use crate::spec::{to_ron_string, Spec};
use super::checkpoint::Progress;
use super::faults::Faults;
use super::error::{ExperimentError, Result};
use std::path::{Path, PathBuf};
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
    /// What went wrong that did not stop the run (its final checkpoint
    /// could not be written, but the outputs were), for the user.
    pub warning: Option<String>,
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

/// Whether a file of a run directory was written by `eval` or `plot`.
fn is_derived_output(name: &str) -> bool {
    (name.starts_with("eval_") || name.starts_with("trajectory_")) && (name.ends_with(".csv") || name.ends_with(".md"))
        || name.ends_with(".png")
}

/// A fresh run must not land on an existing one: refuse unless `force`,
/// and with `force` remove every file an earlier run wrote there: its own
/// outputs, and the evaluations and figures its manifest records (a file
/// of the same kind that the manifest does not record is the user's, and
/// stays).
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
    let recorded: std::collections::BTreeSet<String> = super::manifest::read_manifest(out).ok().flatten().map(|m| m.files.into_keys().collect()).unwrap_or_default();
    for f in existing {
        let p = out.join(f);
        let r = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        r.map_err(ExperimentError::io("remove", &p))?;
    }
    for e in std::fs::read_dir(out).map_err(ExperimentError::io("list", out))?.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if is_derived_output(&name) && recorded.contains(&name) {
            std::fs::remove_file(e.path()).map_err(ExperimentError::io("remove", e.path()))?;
        }
    }
    Ok(())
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
    let streams = crate::rng::training_streams(spec.seed, spec.learner_count());
    let mut env = Env::training(spec, streams.env);
    let mut learners = Learners::with_dims(spec, &env.observation_dims(), streams.learners, opts.threads);
    let csv_path = out.join("episodes.csv");
    let diagnostics_path = out.join(DIAGNOSTICS_FILE);
    let (mut progress, mut csv, mut diagnostics) = if opts.resume {
        let p = super::checkpoint::restore(&super::checkpoint::latest_path(out), &spec_sha, env.world_mut(), &mut learners)?;
        (p, CsvSink::resume(&csv_path, p.csv_len)?, CsvSink::resume(&diagnostics_path, p.diagnostics_len)?)
    } else {
        let p = Progress { episodes_done: 0, env_steps: 0, seconds: 0.0, csv_len: 0, diagnostics_len: 0 };
        (p, CsvSink::for_rows(&csv_path)?, CsvSink::for_rows(&diagnostics_path)?)
    };
    // The binary installs it first thing; a library caller gets it here.
    crate::stop::install();
    let faults = Faults::from_env();
    let episodes = spec.episode.episodes;
    let every = spec.episode.checkpoint_every;
    let mut display = ProgressDisplay::new(opts.progress, progress.episodes_done, episodes, progress.env_steps);
    // The run's own clock (its manifest's and checkpoints' seconds).
    let start = Instant::now();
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
        snapshots::snapshot_if_due(spec, &snapshots, 0, &learners)?;
    }
    for ep in progress.episodes_done..episodes {
        learners.start_episode();
        faults.before_episode(ep, &mut learners);
        let result = run_episode(&mut env, &mut learners, &mut ())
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
        training_log::write_rows(&mut csv, ep, &s, &learners)?;
        if diagnostics::is_due(ep + 1, episodes) {
            diagnostics::write_rows(&mut diagnostics, ep + 1, &learners)?;
        }
        progress.episodes_done = ep + 1;
        snapshots::snapshot_if_due(spec, &snapshots, ep + 1, &learners)?;
        faults.after_episode(ep + 1, &mut csv);
        display.episode_done(ep, progress.env_steps, s.robots[0].cumulative_reward);
        last = Some(s);
        let done = ep + 1 == episodes;
        if crate::stop::requested() && !done {
            checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners)?;
            display.abandon();
            return Err(Interrupted { episodes_done: ep + 1, run: out.clone(), resume: resume_hint(opts) }.into());
        }
        if every > 0 && (ep + 1) % every == 0 && !done {
            checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners)?;
        }
    }
    // The whole log is in. A final checkpoint lets a failure from here on
    // (the policies cannot be written, a full disk) resume into this last
    // stage without training again. The outputs do not need it: if it
    // cannot be written, they are written all the same (finished work is
    // kept), and only if they fail too is the run lost back to its last
    // good checkpoint.
    let mut warning = None;
    if progress.episodes_done > resumed_at {
        if let Err(e) = checkpoint(&mut progress, &mut csv, &mut diagnostics, env.world(), &learners) {
            warning = Some(e);
        }
    }
    // A failure from here on: the run resumes into this stage from the
    // final checkpoint, or, if that could not be written either, from the
    // last good one (both said).
    let lost = |warning: Option<ExperimentError>, e: ExperimentError| match warning {
        Some(ExperimentError::CheckpointFailed { name, episode, kept, source }) => ExperimentError::FinalOutputsLost { name, episode, kept, checkpoint: source, source: Box::new(e) },
        _ => ExperimentError::FinalOutputs { name: spec.name.clone(), resume: resume_hint(opts), source: Box::new(e) },
    };
    let mut files = match write_final_outputs(csv, diagnostics, staged, &learners, &faults) {
        Ok(files) => files,
        Err(e) => return Err(lost(warning, e)),
    };
    files.insert(0, "spec.ron".to_string());
    let seconds = progress.seconds + start.elapsed().as_secs_f64();
    display.finish();
    // Recorded before the checkpoint goes: a crash in between resumes into
    // this stage again instead of leaving a run that is neither.
    let train_stage = super::manifest::Stage { kernels, ..stage(seconds, opts.threads, Some(progress.env_steps)) };
    if let Err(e) = faults.before_manifest().and_then(|_| record_stage(out, "train", train_stage.with_files(files))) {
        return Err(lost(warning, e));
    }
    let ckpt_dir = out.join(super::checkpoint::CHECKPOINT_DIR);
    if ckpt_dir.exists() {
        std::fs::remove_dir_all(&ckpt_dir).map_err(ExperimentError::io("remove", &ckpt_dir))?;
    }
    let warning = warning.map(|e| format!("{}; the outputs were written without it, so the run is finished", crate::error::Chain(&e)));
    Ok(TrainReport { episodes, env_steps: progress.env_steps, seconds, last, warning })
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

