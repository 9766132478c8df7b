//! `encircle replay`: one seeded evaluation episode of a run, recorded on
//! the loop `encircle eval` scores (`experiment::record_eval_episode`) and
//! drawn as an animated GIF by `plot`. This module runs the policies and
//! keeps the run's lock and manifest; `plot` only draws.

use crate::experiment::{manifest, record_eval_episode, Driver, RecordedEpisode};
use crate::plot::{bad, frame_delay, write_replay_gif, PlotError};
use crate::spec::{Spec, TargetMotion};
use std::path::{Path, PathBuf};

type Result<T> = std::result::Result<T, PlotError>;

/// What `encircle replay` was asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Evaluation episode index (stream `Purpose::Eval`, index = episode).
    pub episode: usize,
    /// Output file; default `RUN/replay_<path>_<episode>.gif`.
    pub out: Option<PathBuf>,
    /// Frames per second; default real time (one frame per `stride` steps of `world.dt`).
    pub fps: Option<f64>,
    /// Steps per frame (trails and contacts still use every step).
    pub stride: usize,
    /// Draw the classical controller on the same episode beside the learned one.
    pub with_baseline: bool,
}

impl Default for ReplayOptions {
    /// Episode 0, learned policies only, real time, every step.
    fn default() -> Self {
        ReplayOptions { episode: 0, out: None, fps: None, stride: 1, with_baseline: false }
    }
}

/// What a replay wrote.
#[derive(Clone, Debug)]
pub struct ReplayReport {
    pub out: PathBuf,
    pub frames: usize,
    /// Frame delay in hundredths of a second.
    pub delay_cs: u16,
    pub size: (u32, u32),
    pub bytes: u64,
    /// The recorded episode of each controller drawn (learned first).
    pub episodes: Vec<RecordedEpisode>,
}

/// Refuses a RUN that `encircle train` did not write (no `spec.ron` or no
/// `policies/`) before anything is loaded.
pub fn check_run_dir(run: &Path) -> Result<()> {
    if !run.join("spec.ron").is_file() || !run.join("policies").is_dir() {
        return Err(bad(format!("{} is not a run directory: it needs spec.ron and policies/ (written by `encircle train`)", run.display())));
    }
    Ok(())
}

/// Episode `k` must be one `encircle eval` scores by default: `0..eval.episodes`.
fn check_episode(run: &Path, spec: &Spec, k: usize) -> Result<()> {
    let n = spec.eval.episodes;
    if k >= n {
        let range = if n == 0 { "none".to_string() } else { format!("0 to {}", n - 1) };
        return Err(bad(format!("--episode {k} is out of range: {} has field `eval.episodes` = {n} (episodes {range})", run.join("spec.ron").display())));
    }
    Ok(())
}

/// `replay_<label>_<episode>.gif`, with `_vs_baseline` when both are drawn.
fn default_name(label: &str, episode: usize, with_baseline: bool) -> String {
    format!("replay_{label}_{episode}{}.gif", if with_baseline { "_vs_baseline" } else { "" })
}

/// Writes the GIF of evaluation episode `opts.episode` of the run in `run`
/// on `motion` (named `label`). An output inside the run is recorded in its
/// manifest as a stage named after the file, like eval and plot outputs.
pub fn replay(run: &Path, spec: &Spec, motion: &TargetMotion, label: &str, opts: &ReplayOptions) -> Result<ReplayReport> {
    let start = std::time::Instant::now();
    check_episode(run, spec, opts.episode)?;
    let delay_cs = frame_delay(spec.world.dt, opts.stride, opts.fps)?;
    let out = opts.out.clone().unwrap_or_else(|| run.join(default_name(label, opts.episode, opts.with_baseline)));
    // Writing into the run (and its manifest) takes the run's lock.
    let _lock = if in_dir(&out, run) { Some(crate::experiment::lock::lock_run(run, "encircle replay")?) } else { None };
    if _lock.is_some() {
        // The stage it records vouches for every file of the run.
        crate::experiment::intact::check_all(run, &[])?;
    }
    let drivers: &[Driver] = if opts.with_baseline { &[Driver::Learned, Driver::Baseline] } else { &[Driver::Learned] };
    let episodes = record_eval_episode(run, spec, motion, opts.episode, drivers)?;
    let (frames, size, bytes) = write_replay_gif(&episodes, spec, label, opts.stride, delay_cs, &out)?;
    if in_dir(&out, run) {
        let env_steps = episodes.iter().map(|e| e.summary.steps as u64).sum();
        let name = out.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        manifest::record_stage(run, &name, manifest::stage(start.elapsed().as_secs_f64(), 1, Some(env_steps)).with_files(vec![name.clone()]))?;
    }
    Ok(ReplayReport { out, frames, delay_cs, size, bytes, episodes })
}

/// Whether file `f` (already written) lies directly in directory `dir`.
fn in_dir(f: &Path, dir: &Path) -> bool {
    let parent = f.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    matches!((parent.canonicalize(), dir.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

