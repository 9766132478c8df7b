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
    let series = crate::plot::read_training_csv(&run.join("episodes.csv"), "0")?;
    let out = run.join("training.png");
    crate::plot::plot_training(&series, &format!("{}: training errors, collisions and reward of robot 1", spec.name), &out)?;
    let mut files = vec![out];
    files.extend(plot_scenes(run, spec)?);
    record_stage(run, "plot", stage(start.elapsed().as_secs_f64(), 1, None))?;
    Ok(RunFigures { name: spec.name.clone(), series, files })
}

/// For every `trajectory_<label>.csv` of the run: the snapshot sequence
/// (`snapshots_<label>.png`) and whole paths (`paths_<label>.png`).
fn plot_scenes(run: &Path, spec: &crate::spec::Spec) -> Result<Vec<PathBuf>, PlotError> {
    let g = SceneGeometry { half: spec.world.arena_size / 2.0, rho_star: spec.formation.rho_star };
    let entries = std::fs::read_dir(run).map_err(crate::experiment::ExperimentError::io("list", run))?;
    let mut labels: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            f.strip_prefix("trajectory_").and_then(|l| l.strip_suffix(".csv")).map(str::to_string)
        })
        .collect();
    labels.sort();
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
