//! `encircle plot`: a run's figures (Figs. 7-14) drawn from its CSV files,
//! under the run's lock, with the manifest's `plot` stage. [`crate::plot`]
//! only draws; this module decides which figures a run gets and records
//! that they were drawn.

use crate::experiment::manifest::{record_stage, stage};
use crate::plot::{PlotError, SceneGeometry, TrainingSeries};
use std::path::{Path, PathBuf};

/// What [`plot_run`] drew.
pub struct RunFigures {
    /// The experiment's name (the run's resolved spec).
    pub name: String,
    /// Robot 1's training curves, for a comparison across runs.
    pub series: TrainingSeries,
    pub files: Vec<PathBuf>,
}

/// Draws `training.png` from the run's `episodes.csv` and, for every
/// `trajectory_<label>.csv`, `snapshots_<label>.png` and `paths_<label>.png`;
/// records the `plot` stage in the run's manifest. `spec`: the run's own.
pub fn plot_run(run: &Path, spec: &crate::spec::Spec) -> Result<RunFigures, PlotError> {
    let start = std::time::Instant::now();
    let _lock = crate::experiment::lock::lock_run(run, "encircle plot")?;
    if !run.join("episodes.csv").is_file() {
        return Err(PlotError::BadArgument(crate::plot::BadArgument(format!("{} has no episodes.csv yet (it is written when `encircle train` finishes)", run.display()))));
    }
    // A run with a manifest is drawn only from the bytes it records, and
    // the figures are recorded beside them; CSV files without one (copied
    // out of a run) are drawn, but nothing vouches for them, so nothing is
    // recorded.
    let labels = trajectory_labels(run)?;
    let recorded = crate::experiment::manifest::read_manifest(run)?.is_some();
    if recorded {
        let inputs: Vec<String> = ["spec.ron".to_string(), "episodes.csv".to_string()].into_iter().chain(labels.iter().map(|l| format!("trajectory_{l}.csv"))).collect();
        crate::experiment::intact::check_all(run, &inputs.iter().map(String::as_str).collect::<Vec<_>>())?;
    }
    let series = crate::plot::read_training_csv(&run.join("episodes.csv"), "0")?;
    let out = run.join("training.png");
    crate::plot::plot_training(&series, &format!("{}: training errors, collisions and reward of robot 1", spec.name), &out)?;
    let mut files = vec![out];
    files.extend(plot_scenes(run, spec, &labels)?);
    if recorded {
        let names = files.iter().filter_map(|f| f.file_name()).map(|f| f.to_string_lossy().into_owned()).collect();
        record_stage(run, "plot", stage(start.elapsed().as_secs_f64(), 1, None).with_files(names))?;
    }
    Ok(RunFigures { name: spec.name.clone(), series, files })
}

/// The labels of the run's `trajectory_<label>.csv` files, sorted.
fn trajectory_labels(run: &Path) -> Result<Vec<String>, PlotError> {
    let entries = std::fs::read_dir(run).map_err(crate::experiment::ExperimentError::io("list", run))?;
    let mut labels: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            f.strip_prefix("trajectory_").and_then(|l| l.strip_suffix(".csv")).map(str::to_string)
        })
        .collect();
    labels.sort();
    Ok(labels)
}

/// For every `trajectory_<label>.csv` of the run: the snapshot sequence
/// (`snapshots_<label>.png`) and whole paths (`paths_<label>.png`).
fn plot_scenes(run: &Path, spec: &crate::spec::Spec, labels: &[String]) -> Result<Vec<PathBuf>, PlotError> {
    let g = SceneGeometry { half: spec.world.arena_size / 2.0, rho_star: spec.formation.rho_star };
    let mut files = Vec::new();
    for label in labels {
        let tracks = crate::plot::read_trajectory_csv(&run.join(format!("trajectory_{label}.csv")))?;
        let out = run.join(format!("snapshots_{label}.png"));
        crate::plot::plot_snapshots(&tracks, g, &format!("{}: learned policies enclosing the target ({label} motion)", spec.name), &out)?;
        files.push(out);
        let out = run.join(format!("paths_{label}.png"));
        crate::plot::plot_paths(&tracks, g, &format!("{}: trajectories of robots and target ({label} motion)", spec.name), &out)?;
        files.push(out);
    }
    Ok(files)
}

/// Robot 1's training curves of several runs in one figure, `out`.
pub fn plot_runs_compared(series: &[(String, TrainingSeries)], out: &Path) -> Result<(), PlotError> {
    let refs: Vec<(&str, &TrainingSeries)> = series.iter().map(|(n, s)| (n.as_str(), s)).collect();
    let names: Vec<&str> = refs.iter().map(|r| r.0).collect();
    crate::plot::plot_comparison(&refs, &format!("robot 1 in training: {}", names.join(" vs ")), out)
}
