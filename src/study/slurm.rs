//! `--emit-slurm`: the study as a Slurm job array (one task per cell, one CPU
//! each, requeueable) and a dependent aggregate job. A task runs the same
//! `encircle study STUDY --out DIR --cell K` as `--jobs` does, so the cells,
//! and the aggregate, are the same bytes either way.
//!
//! A study finishes without anyone watching it: a task ends with its cell
//! complete, or requeues itself. Slurm sends the batch shell SIGTERM some
//! time before the time limit (`--signal=B:TERM@S`) and on preemption; the
//! shell passes it on, encircle checkpoints and exits 3, and the shell runs
//! `scontrol requeue` on its own array task, whose next allocation resumes
//! the cell. The aggregate job waits for every task to end (`afterany`,
//! which a requeued task does not satisfy) and checks that every cell is
//! finished itself, listing the missing ones otherwise.

use super::plan::Cell;
use crate::experiment::clock;
use super::error::{Result, StudyError};
use std::path::{Path, PathBuf};

/// The throughput assumed when no manifest tells one (env-steps/s per cell,
/// one thread; the slowest of this project's full-scale runs did 593).
pub const DEFAULT_ENV_STEPS_PER_SEC: f64 = 500.0;

/// The time limit plans for this share of the recorded (or default) rate:
/// tasks sharing a loaded node ran Sim II at 296-367 env-steps/s against
/// the 614 recorded alone. A task that still runs out of time checkpoints
/// and requeues itself, so the limit costs queue time, never the cell.
pub const CONSERVATIVE_SHARE: f64 = 0.5;

/// Seconds before the time limit Slurm signals a task to checkpoint
/// (`--signal=B:TERM@S`) unless `--signal-before` says otherwise: a
/// checkpoint of the largest spec's replay buffers takes seconds.
pub const DEFAULT_SIGNAL_BEFORE: u64 = 300;

/// Settings of the emitted scripts.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// At most this many array tasks at once (`%K`); `None` = all.
    pub max_parallel: Option<usize>,
    /// Directory searched for run manifests (`*/manifest.json`) whose
    /// training stage gives the env-steps/s of each experiment, as given
    /// (`--rates-from`); `None` = the study's repository's `results/` (see
    /// [`default_rates_dir`]).
    pub rates_from: Option<PathBuf>,
    /// Cells run at the paper's scale (`encircle study --paper-scale`).
    pub paper_scale: bool,
    /// Tasks run `--allow-dirty` (given when the scripts were emitted).
    pub allow_dirty: bool,
    /// Extra `#SBATCH` lines of the array (e.g. `--partition=debug`).
    pub extra: Vec<String>,
    /// Extra `#SBATCH` lines of the aggregate job.
    pub extra_aggregate: Vec<String>,
    /// The encircle binary the jobs run (default: this one); it must be
    /// reachable under this path on the compute nodes.
    pub exe: Option<PathBuf>,
    /// The array's time limit in Slurm's format, instead of the estimate.
    pub time: Option<String>,
    /// Seconds before the time limit Slurm sends the task SIGTERM.
    pub signal_before: u64,
    /// A claims file: the aggregate job then also runs `encircle report`
    /// into `OUT/report/`.
    pub report: Option<PathBuf>,
}

/// Where the rates come from without `--rates-from`: the committed runs,
/// `results/` of the repository that holds the study file (the nearest
/// directory above it with `Cargo.toml` and `results/`), found from the
/// study as its specs are, so that the scripts do not depend on the
/// directory they were emitted from; else `results` here, as before.
pub fn default_rates_dir(study: &Path) -> PathBuf {
    let from = std::fs::canonicalize(study).unwrap_or_else(|_| study.to_path_buf());
    from.ancestors().skip(1).find(|d| d.join("Cargo.toml").is_file() && d.join("results").is_dir()).map_or_else(|| PathBuf::from("results"), |d| d.join("results"))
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

/// Time limit for the array tasks: the slowest cell's training, plus
/// evaluation, at [`CONSERVATIVE_SHARE`] of its experiment's recorded rate
/// (or of the default), times 1.5 and 10 minutes of margin. Returns the
/// limit in minutes and how it was made (the rate and where it came from);
/// a limit over [`MAX_TIME_LIMIT_MINUTES`] is an error naming the cell.
pub fn time_limit(cells: &[Cell], rates_from: &Path) -> Result<(u64, String)> {
    let rates = known_rates(rates_from);
    let mut worst = (0.0f64, String::new());
    for c in cells {
        let recorded = rates.iter().find(|(n, _)| *n == c.spec.name).map(|r| r.1);
        let rate = CONSERVATIVE_SHARE * recorded.unwrap_or(DEFAULT_ENV_STEPS_PER_SEC);
        let steps = cell_env_steps(c);
        let secs = steps / rate;
        if secs > worst.0 {
            let from = match recorded {
                Some(r) => format!("{r:.0} env-steps/s recorded for {} in {}", c.spec.name, rates_from.display()),
                None if !rates_from.is_dir() => format!("the default {DEFAULT_ENV_STEPS_PER_SEC:.0} env-steps/s ({} does not exist: give --rates-from)", rates_from.display()),
                None => format!("the default {DEFAULT_ENV_STEPS_PER_SEC:.0} env-steps/s (no manifest of {} in {})", c.spec.name, rates_from.display()),
            };
            worst = (secs, format!("cell {} ({}): {steps:.0} env steps at {rate:.0} env-steps/s, half of {from}: {}", c.index, c.name, clock(secs)));
        }
    }
    let minutes = (worst.0 * 1.5 / 60.0).ceil() + 10.0;
    if minutes > MAX_TIME_LIMIT_MINUTES as f64 {
        return Err(StudyError::Script(format!(
            "{}: a time limit of {minutes:.3e} minutes, more than the {MAX_TIME_LIMIT_MINUTES} minutes any Slurm time limit can hold: lower episode.episodes x episode.steps (or the study's scale.episodes)",
            worst.1
        )));
    }
    Ok((minutes as u64, worst.1))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(StudyError::io("make absolute", p))
}

fn slurm_time(minutes: u64) -> String {
    format!("{}-{:02}:{:02}:00", minutes / 1440, minutes / 60 % 24, minutes % 60)
}

/// Memory for one task, MiB: the largest cell's replay buffers twice (the
/// checkpoint is encoded in memory beside them) plus 128 MiB for the rest,
/// times 1.5.
pub fn mem_mib(cells: &[Cell]) -> u64 {
    let bytes = cells.iter().map(|c| replay_bytes(&c.spec)).fold(0.0, f64::max);
    (1.5 * (2.0 * bytes / (1024.0 * 1024.0) + 128.0)).ceil() as u64
}

/// Bytes of every learner's replay buffer under `spec`: per transition two
/// f32 rows of observation, action and the others' actions, a reward and
/// two flags (see [`crate::rl::ReplayBuffer`]), at the widest observation.
fn replay_bytes(spec: &crate::spec::Spec) -> f64 {
    let (n, m) = (spec.world.robots, spec.world.obstacles.count);
    let obs = crate::formation::robot_obs_dim(m).max(crate::formation::target_obs_dim(n, m));
    let row = obs + 2 + 2 * n.saturating_sub(1);
    let learners = n + matches!(spec.target_motion, crate::spec::TargetMotion::Learned) as usize;
    learners as f64 * spec.learner.buffer_capacity as f64 * (8.0 * row as f64 + 6.0)
}

/// `p` quoted for bash (single quotes).
fn shell_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// `p` for an `#SBATCH` line: in double quotes, which sbatch strips.
fn sbatch_quote(p: &Path) -> Result<String> {
    let s = p.display().to_string();
    if s.contains('"') {
        return Err(StudyError::Script(format!("{s}: a path in an #SBATCH line cannot hold a double quote")));
    }
    Ok(format!("\"{s}\""))
}

/// Refuses a path or option with a line break: it would end its script line
/// and inject the rest as a line of its own.
fn one_line(what: &str, s: &str) -> Result<()> {
    if s.contains('\n') || s.contains('\r') {
        return Err(StudyError::Script(format!("{what} {s:?} holds a line break, which would inject a line into the Slurm script")));
    }
    Ok(())
}

/// The binary the jobs run: `--exe` or this one, which must be an
/// executable file now (the compute nodes must reach it under this path).
fn job_exe(exe: Option<&Path>) -> Result<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let exe = match exe {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().map_err(|source| StudyError::NoExecutable { what: "", source })?,
    };
    let meta = match std::fs::metadata(&exe) {
        Ok(m) => m,
        Err(e) => return Err(StudyError::Exe { exe, reason: "no such file", source: Some(e) }),
    };
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(StudyError::Exe { exe, reason: "not an executable file", source: None });
    }
    Ok(exe)
}

/// The array's task ids: the cells encircle trains, as ranges (`0-9,13-20`).
fn array_indices(cells: &[Cell]) -> Result<String> {
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    for c in cells.iter().filter(|c| c.trained_here()) {
        match ranges.last_mut() {
            Some((_, hi)) if *hi + 1 == c.index => *hi = c.index,
            _ => ranges.push((c.index, c.index)),
        }
    }
    if ranges.is_empty() {
        return Err(StudyError::Script("every cell of the study is trained outside encircle: there is nothing for Slurm to run".into()));
    }
    Ok(ranges.iter().map(|&(lo, hi)| if lo == hi { lo.to_string() } else { format!("{lo}-{hi}") }).collect::<Vec<_>>().join(","))
}

/// Writes the array script to `file`, the aggregate job to
/// `<file>.aggregate`, and `<file>.submit` (submits both, the aggregate
/// after every task succeeded); returns the three paths and the time-limit
/// explanation.
pub fn emit_slurm(study: &Path, study_name: &str, cells: &[Cell], out: &Path, file: &Path, opts: &SlurmOptions) -> Result<(Vec<PathBuf>, String)> {
    // Everything that could break a script is refused before anything is written.
    let exe = job_exe(opts.exe.as_deref())?;
    let (study, out) = (absolute(study)?, absolute(out)?);
    for (what, p) in [("--exe", &exe), ("the study file", &study), ("--out", &out), ("--emit-slurm", &file.to_path_buf())] {
        one_line(what, &p.display().to_string())?;
    }
    for l in opts.extra.iter().chain(&opts.extra_aggregate).chain(&opts.time) {
        one_line("the option", l)?;
    }
    // The array runs (and is sized for) the cells encircle trains.
    let indices = array_indices(cells)?;
    let own: Vec<Cell> = cells.iter().filter(|c| c.trained_here()).cloned().collect();
    let (time, why) = match &opts.time {
        Some(t) => (t.clone(), format!("--time {t}")),
        None => {
            let rates = opts.rates_from.clone().unwrap_or_else(|| default_rates_dir(&study));
            let (minutes, why) = time_limit(&own, &rates)?;
            (slurm_time(minutes), format!("{why}, x 1.5 + 10 min"))
        }
    };
    let logs = out.join("logs");
    let (array_log, aggregate_log) = (sbatch_quote(&logs.join("slurm-%A_%a.log"))?, sbatch_quote(&logs.join("slurm-aggregate-%j.log"))?);
    std::fs::create_dir_all(&logs).map_err(StudyError::io("create", &logs))?;
    let parallel = opts.max_parallel.map(|k| format!("%{k}")).unwrap_or_default();
    let sbatch_lines = |lines: &[String]| -> String { lines.iter().map(|l| format!("#SBATCH {l}\n")).collect() };
    let q = shell_quote;
    let report_dir = out.join("report");
    let (exe, study, out) = (q(&exe), q(&study), q(&out));
    let scale = if opts.paper_scale { " --paper-scale" } else { "" };
    let dirty = if opts.allow_dirty { " --allow-dirty" } else { "" };
    let array = format!(
        "#!/bin/bash\n\
         # encircle study {study_name}: {n} cells, one array task each (written by `encircle study --emit-slurm`){elsewhere}.\n\
         # Time limit from {why}; a cell that needs longer goes on in the next allocation.\n\
         # Memory: the largest cell's replay buffers twice (the checkpoint is encoded beside them) + 128 MiB, x 1.5.\n\
         # Running the submit script again is safe: finished cells are skipped.\n\
         #SBATCH --job-name=encircle-{study_name}\n\
         #SBATCH --array={indices}{parallel}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --time={time}\n\
         #SBATCH --mem={mem}M\n\
         #SBATCH --requeue\n\
         #SBATCH --signal=B:TERM@{signal}\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={array_log}\n\
         {extra}\
         # encircle runs in the background so that this shell can pass on the SIGTERM\n\
         # Slurm sends it {signal} s before the time limit or on preemption (by hand:\n\
         # scancel --batch --signal=TERM JOB_TASK). encircle then checkpoints and exits 3,\n\
         # and the task requeues itself: its next allocation resumes the cell.\n\
         {exe} study {study}{scale} --out {out}{dirty} --cell \"$SLURM_ARRAY_TASK_ID\" &\n\
         pid=$!\n\
         signalled=0\n\
         trap 'signalled=1; kill -TERM \"$pid\" 2>/dev/null' TERM INT HUP\n\
         wait \"$pid\"; status=$?\n\
         # A trapped signal ends a wait early: wait again for encircle's own status.\n\
         while [ \"$signalled\" = 1 ]; do signalled=0; wait \"$pid\"; status=$?; done\n\
         if [ \"$status\" = 3 ]; then\n\
         \x20 task=\"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
         \x20 echo \"cell $SLURM_ARRAY_TASK_ID checkpointed (exit 3): requeueing $task\"\n\
         \x20 scontrol requeue \"$task\"\n\
         fi\n\
         exit \"$status\"\n",
        n = cells.iter().filter(|c| c.trained_here()).count(),
        elsewhere = match cells.iter().filter(|c| !c.trained_here()).count() {
            0 => String::new(),
            k => format!("; {k} cells trained outside encircle are not in the array"),
        },
        mem = mem_mib(&own),
        signal = opts.signal_before,
        extra = sbatch_lines(&opts.extra),
    );
    let aggregate_cmd = format!("{exe} study {study}{scale} --out {out} --aggregate");
    let commands = match &opts.report {
        None => format!("exec {aggregate_cmd}\n"),
        Some(claims) => {
            // The caller has checked the claims file (study does not read
            // claims: the report builds on the study, not the other way).
            format!(
                "set -e\n{aggregate_cmd}\n# The claims decided over the cells' seeds (encircle report).\nexec {exe} report {out} --claims {claims} --study {study}{scale} --out {report}\n",
                claims = q(&absolute(claims)?),
                report = q(&report_dir),
            )
        }
    };
    let aggregate = format!(
        "#!/bin/bash\n\
         # encircle study {study_name}: the aggregate, once every array task has ended\n\
         # (afterany); it checks that every cell is finished and lists any that is not.\n\
         #SBATCH --job-name=encircle-{study_name}-aggregate\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --time=00:30:00\n\
         #SBATCH --output={aggregate_log}\n\
         {extra}\
         {commands}",
        extra = sbatch_lines(&opts.extra_aggregate),
    );
    let agg_file = with_suffix(file, ".aggregate");
    let submit_file = with_suffix(file, ".submit");
    let submit = format!(
        "#!/bin/bash\n# Submits the study's array, then its aggregate once every task has ended.\n# Safe to run again: finished cells are skipped, interrupted ones resume.\nset -euo pipefail\narray=$(sbatch --parsable {})\nsbatch --parsable --dependency=afterany:\"${{array%%;*}}\" {}\necho \"array job $array\"\n",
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
    let mut perm = std::fs::metadata(p).map_err(StudyError::io("make executable", p))?.permissions();
    perm.set_mode(0o755);
    std::fs::set_permissions(p, perm).map_err(StudyError::io("make executable", p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(episodes: usize) -> Cell {
        let mut spec = crate::spec::Spec::default();
        spec.episode.episodes = episodes;
        Cell { index: 0, name: "a-x-s1".into(), spec_file: PathBuf::from("a.ron"), variant: "x".into(), seed: 1, spec, overrides: Vec::new(), trained_by: None }
    }

    #[test]
    fn the_array_leaves_out_the_cells_trained_elsewhere() {
        let cells: Vec<Cell> = (0..7)
            .map(|i| {
                let mut c = cell(10);
                c.index = i;
                c.trained_by = [2, 3, 6].contains(&i).then(|| "a script".to_string());
                c
            })
            .collect();
        assert_eq!(array_indices(&cells).unwrap(), "0-1,4-5");
        assert_eq!(array_indices(&cells[..1]).unwrap(), "0");
        assert!(array_indices(&cells[2..4]).is_err(), "nothing to run is refused");
    }

    #[test]
    fn the_time_limit_grows_with_the_training_and_never_wraps() {
        let none = Path::new("/nonexistent");
        let (small, _) = time_limit(&[cell(1000)], none).unwrap();
        let (large, why) = time_limit(&[cell(1_000_000_000)], none).unwrap();
        assert!(large > small, "{large} vs {small}");
        // 1e9 episodes x 60 steps + 3 controllers x 20 x 60 eval steps at half of 500 env-steps/s, x 1.5, + 10 min.
        assert_eq!(large, ((1e9 * 60.0 + 3600.0) / 250.0 * 1.5 / 60.0f64).ceil() as u64 + 10, "{why}");
        assert!(why.contains("at 250 env-steps/s, half of the default 500 env-steps/s (/nonexistent does not exist: give --rates-from)"), "{why}");
        // usize::MAX episodes wrapped to an 11-minute limit; now the limit is refused, naming the cell.
        let e = time_limit(&[cell(usize::MAX)], none).unwrap_err().to_string();
        assert!(e.contains("cell 0 (a-x-s1)") && e.contains("episode.episodes x episode.steps"), "{e}");
    }

    #[test]
    fn the_memory_request_grows_with_the_replay_buffers() {
        let mut small = cell(10);
        small.spec.learner.buffer_capacity = 1;
        assert_eq!(mem_mib(&[small.clone()]), 193, "the 128 MiB base x 1.5, rounded up");
        let mut big = small.clone();
        big.spec.learner.buffer_capacity = 1_000_000;
        let (n, m) = (big.spec.world.robots, big.spec.world.obstacles.count);
        let row = crate::formation::robot_obs_dim(m).max(crate::formation::target_obs_dim(n, m)) + 2 + 2 * (n - 1);
        let bytes = n as f64 * 1e6 * (8.0 * row as f64 + 6.0);
        assert_eq!(mem_mib(&[small, big]), (1.5 * (2.0 * bytes / 1048576.0 + 128.0)).ceil() as u64, "the largest cell decides");
    }

    #[test]
    fn slurm_time_format() {
        assert_eq!(slurm_time(75), "0-01:15:00");
        assert_eq!(slurm_time(1500), "1-01:00:00");
    }
}
