//! `--emit-slurm`: the study as a Slurm job array (one task per cell, one CPU
//! each, requeueable) and a dependent aggregate job. A task runs the same
//! `encircle study STUDY --out DIR --cell K` as `--jobs` does, so the cells,
//! and the aggregate, are the same bytes either way. Preemption is safe:
//! Slurm signals the task with SIGTERM, encircle writes a checkpoint and exits
//! with status 3, and the requeued task resumes the cell.

use super::plan::Cell;
use crate::experiment::clock;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The throughput assumed when no manifest tells one (env-steps/s per cell,
/// one thread; the slowest of this project's full-scale runs did 593).
pub const DEFAULT_ENV_STEPS_PER_SEC: f64 = 500.0;

/// Settings of the emitted scripts.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// At most this many array tasks at once (`%K`); `None` = all.
    pub max_parallel: Option<usize>,
    /// Directory searched for run manifests (`*/manifest.json`) whose
    /// training stage gives the env-steps/s of each experiment.
    pub rates_from: PathBuf,
    /// Cells run at the paper's scale (`encircle study --paper-scale`).
    pub paper_scale: bool,
    /// Tasks run `--allow-dirty` (given when the scripts were emitted).
    pub allow_dirty: bool,
    /// Extra `#SBATCH` lines (e.g. `--partition=debug`).
    pub extra: Vec<String>,
    /// A claims file: the aggregate job then also runs `encircle report`
    /// into `OUT/report/`.
    pub report: Option<PathBuf>,
}

/// Training throughput per experiment name, from the manifests under `dir`.
fn known_rates(dir: &Path) -> Vec<(String, f64)> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut paths: Vec<PathBuf> = entries.flatten().map(|e| e.path().join("manifest.json")).filter(|p| p.is_file()).collect();
    paths.sort();
    paths
        .iter()
        .filter_map(|p| serde_json::from_slice::<crate::experiment::manifest::Manifest>(&std::fs::read(p).ok()?).ok())
        .filter_map(|m| {
            let t = m.stages.get("train")?;
            let rate = t.env_steps? as f64 / t.wall_seconds;
            (rate.is_finite() && rate > 0.0).then_some((m.experiment, rate / t.threads.max(1) as f64))
        })
        .collect()
}

/// The longest time limit emitted, minutes: 2^32 - 1 minutes (about 8,000
/// years), past any Slurm time limit, which Slurm counts in 32-bit minutes.
pub const MAX_TIME_LIMIT_MINUTES: u64 = u32::MAX as u64;

/// Env steps of one cell: training (`episode.episodes x episode.steps`)
/// plus its three evaluated controllers, in f64 (which rounds but never
/// wraps, whatever the counts).
fn cell_env_steps(c: &Cell) -> f64 {
    let s = &c.spec;
    let eval_steps = 3.0 * s.eval.episodes as f64 * s.eval.steps.unwrap_or(s.episode.steps) as f64;
    s.episode.episodes as f64 * s.episode.steps as f64 + eval_steps
}

/// Time limit for the array tasks: the slowest cell's training at its
/// experiment's recorded rate (or the default), plus evaluation, times 1.5
/// and 10 minutes of margin. Returns the limit in minutes and how it was
/// made; a limit over [`MAX_TIME_LIMIT_MINUTES`] is an error naming the cell.
pub fn time_limit(cells: &[Cell], rates_from: &Path) -> Result<(u64, String)> {
    let rates = known_rates(rates_from);
    let mut worst = (0.0f64, String::new());
    for c in cells {
        let rate = rates.iter().find(|(n, _)| *n == c.spec.name).map(|r| r.1);
        let steps = cell_env_steps(c);
        let secs = steps / rate.unwrap_or(DEFAULT_ENV_STEPS_PER_SEC);
        if secs > worst.0 {
            let from = match rate {
                Some(r) => format!("{r:.0} env-steps/s recorded for {} in {}", c.spec.name, rates_from.display()),
                None => format!("the default {DEFAULT_ENV_STEPS_PER_SEC:.0} env-steps/s (no manifest of {} in {})", c.spec.name, rates_from.display()),
            };
            worst = (secs, format!("cell {} ({}): {steps:.0} env steps at {from}: {}", c.index, c.name, clock(secs)));
        }
    }
    let minutes = (worst.0 * 1.5 / 60.0).ceil() + 10.0;
    if minutes > MAX_TIME_LIMIT_MINUTES as f64 {
        bail!(
            "{}: a time limit of {minutes:.3e} minutes, more than the {MAX_TIME_LIMIT_MINUTES} minutes any Slurm time limit can hold: lower episode.episodes x episode.steps (or the study's scale.episodes)",
            worst.1
        );
    }
    Ok((minutes as u64, worst.1))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("cannot make {} absolute", p.display()))
}

fn slurm_time(minutes: u64) -> String {
    format!("{}-{:02}:{:02}:00", minutes / 1440, minutes / 60 % 24, minutes % 60)
}

/// Writes the array script to `file`, the aggregate job to
/// `<file>.aggregate`, and `<file>.submit` (submits both, the aggregate
/// after every task succeeded); returns the three paths and the time-limit
/// explanation.
pub fn emit_slurm(study: &Path, study_name: &str, cells: &[Cell], out: &Path, file: &Path, opts: &SlurmOptions) -> Result<(Vec<PathBuf>, String)> {
    let exe = std::env::current_exe().context("cannot find the encircle executable")?;
    let (study, out) = (absolute(study)?, absolute(out)?);
    // A limit Slurm cannot hold is refused before anything is written.
    let (minutes, why) = time_limit(cells, &opts.rates_from)?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let parallel = opts.max_parallel.map(|k| format!("%{k}")).unwrap_or_default();
    let extra: String = opts.extra.iter().map(|l| format!("#SBATCH {l}\n")).collect();
    let q = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', r"'\''"));
    let report_dir = out.join("report");
    let (exe, study, out) = (q(&exe), q(&study), q(&out));
    let scale = if opts.paper_scale { " --paper-scale" } else { "" };
    let dirty = if opts.allow_dirty { " --allow-dirty" } else { "" };
    let array = format!(
        "#!/bin/bash\n\
         # encircle study {study_name}: {n} cells, one array task each (written by `encircle study --emit-slurm`).\n\
         # Time limit from {why}, x 1.5 + 10 min.\n\
         #SBATCH --job-name=encircle-{study_name}\n\
         #SBATCH --array=0-{last}{parallel}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --time={time}\n\
         #SBATCH --requeue\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={logs}/slurm-%A_%a.log\n\
         {extra}\
         # exec: the signals Slurm sends on preemption or cancellation reach encircle,\n\
         # which checkpoints and exits 3; the requeued task resumes the cell.\n\
         exec {exe} study {study}{scale} --out {out}{dirty} --cell \"$SLURM_ARRAY_TASK_ID\"\n",
        n = cells.len(),
        last = cells.len() - 1,
        time = slurm_time(minutes),
        logs = logs.display(),
    );
    let aggregate_cmd = format!("{exe} study {study}{scale} --out {out} --aggregate");
    let commands = match &opts.report {
        None => format!("exec {aggregate_cmd}\n"),
        Some(claims) => {
            // Refuse a bad claims file now, not hours later in the last job.
            crate::report::claims::load_claims(claims)?;
            format!(
                "set -e\n{aggregate_cmd}\n# The claims decided over the cells' seeds (encircle report).\nexec {exe} report {out} --claims {claims} --study {study}{scale} --out {report}\n",
                claims = q(&absolute(claims)?),
                report = q(&report_dir),
            )
        }
    };
    let aggregate = format!(
        "#!/bin/bash\n\
         # encircle study {study_name}: the aggregate, after every array task succeeded.\n\
         #SBATCH --job-name=encircle-{study_name}-aggregate\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --time=00:30:00\n\
         #SBATCH --output={logs}/slurm-aggregate-%j.log\n\
         {extra}\
         {commands}",
        logs = logs.display(),
    );
    let agg_file = with_suffix(file, ".aggregate");
    let submit_file = with_suffix(file, ".submit");
    let submit = format!(
        "#!/bin/bash\n# Submits the study's array, then its aggregate once every task has succeeded.\nset -euo pipefail\narray=$(sbatch --parsable {})\nsbatch --parsable --dependency=afterok:\"${{array%%;*}}\" {}\necho \"array job $array\"\n",
        q(&absolute(file)?),
        q(&absolute(&agg_file)?)
    );
    for (path, text) in [(file, &array), (agg_file.as_path(), &aggregate), (submit_file.as_path(), &submit)] {
        crate::experiment::write_atomic(path, text.as_bytes())?;
        set_executable(path)?;
    }
    Ok((vec![file.to_path_buf(), agg_file, submit_file], why))
}

fn with_suffix(p: &Path, suffix: &str) -> PathBuf {
    let mut s = p.as_os_str().to_os_string();
    s.push(suffix);
    PathBuf::from(s)
}

fn set_executable(p: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let mut perm = std::fs::metadata(p)?.permissions();
    perm.set_mode(0o755);
    std::fs::set_permissions(p, perm).with_context(|| format!("cannot make {} executable", p.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(episodes: usize) -> Cell {
        let mut spec = crate::spec::Spec::default();
        spec.episode.episodes = episodes;
        Cell { index: 0, name: "a-x-s1".into(), spec_file: PathBuf::from("a.ron"), variant: "x".into(), seed: 1, spec }
    }

    #[test]
    fn the_time_limit_grows_with_the_training_and_never_wraps() {
        let none = Path::new("/nonexistent");
        let (small, _) = time_limit(&[cell(1000)], none).unwrap();
        let (large, why) = time_limit(&[cell(1_000_000_000)], none).unwrap();
        assert!(large > small, "{large} vs {small}");
        // 1e9 episodes x 60 steps + 3 controllers x 20 x 60 eval steps at 500 env-steps/s, x 1.5, + 10 min.
        assert_eq!(large, ((1e9 * 60.0 + 3600.0) / 500.0 * 1.5 / 60.0f64).ceil() as u64 + 10, "{why}");
        // usize::MAX episodes wrapped to an 11-minute limit; now the limit is refused, naming the cell.
        let e = time_limit(&[cell(usize::MAX)], none).unwrap_err().to_string();
        assert!(e.contains("cell 0 (a-x-s1)") && e.contains("episode.episodes x episode.steps"), "{e}");
    }

    #[test]
    fn slurm_time_format() {
        assert_eq!(slurm_time(75), "0-01:15:00");
        assert_eq!(slurm_time(1500), "1-01:00:00");
    }
}
