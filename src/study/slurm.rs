//! `--emit-slurm`: the study as a Slurm job array (one task per cell, one CPU
//! each, requeueable) and a dependent aggregate job. A task runs the same
//! `encircle study STUDY --out DIR --cell K` as `--jobs` does, so the cells,
//! and the aggregate, are the same bytes either way.
//!
//! A study finishes without anyone watching it: a task ends with its cell
//! complete, or requeues itself. Slurm sends the batch shell SIGUSR1 some
//! time before the time limit (`--signal=B:USR1@S`), a signal of its own;
//! the shell passes it on, encircle checkpoints and exits 3 (in whatever
//! stage it was: start-up, training or evaluation), and the shell runs
//! `scontrol requeue` on its own array task, whose next allocation resumes
//! the cell. SIGTERM (`scancel`) also reaches encircle, which checkpoints
//! and exits 3 the same way, but the task then ends without a requeue: one
//! `scancel` stops the study, and running the submit script again resumes
//! it. The aggregate job waits for every task to end (`afterany`, which a
//! requeued task does not satisfy) and checks that every cell is finished
//! itself, listing the missing ones otherwise.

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
/// (`--signal=B:USR1@S`) unless `--signal-before` says otherwise: a
/// checkpoint of the largest spec's replay buffers takes seconds.
pub const DEFAULT_SIGNAL_BEFORE: u64 = 300;

/// The largest `sig_time` of `--signal=B:USR1@S` Slurm takes (sbatch(1):
/// "an integer value between 0 and 65535").
pub const MAX_SIGNAL_BEFORE: u64 = 65535;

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
    /// Seconds before the time limit Slurm sends the task SIGUSR1.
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

/// Seconds of a time limit in one of Slurm's formats (sbatch(1), `--time`):
/// `minutes`, `minutes:seconds`, `hours:minutes:seconds`, `days-hours`,
/// `days-hours:minutes`, `days-hours:minutes:seconds`. The first field may
/// be any number; a later one is at most 59 (hours after days: 23). `0` is
/// Slurm's "no time limit". Anything else is refused, naming `--time`.
pub fn parse_slurm_time(t: &str) -> Result<u64> {
    let bad = |why: &str| {
        StudyError::Option(format!(
            "--time {t:?}: {why}; Slurm takes minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS (e.g. 90, 0-04:00:00)"
        ))
    };
    let number = |f: &str| -> Result<u64> {
        if f.is_empty() || !f.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad(&format!("{f:?} is not a number")));
        }
        f.parse::<u64>().map_err(|_| bad(&format!("{f} is too large")))
    };
    let (days, rest) = match t.split_once('-') {
        Some((d, rest)) => (Some(number(d)?), rest),
        None => (None, t),
    };
    let fields: Vec<u64> = rest.split(':').map(number).collect::<Result<_>>()?;
    // Each field's share in seconds and its largest value after the first.
    let units: &[(u64, u64)] = match (days.is_some(), fields.len()) {
        (false, 1) => &[(60, u64::MAX)],
        (false, 2) => &[(60, u64::MAX), (1, 59)],
        (false, 3) => &[(3600, u64::MAX), (60, 59), (1, 59)],
        (true, 1) => &[(3600, 23)],
        (true, 2) => &[(3600, 23), (60, 59)],
        (true, 3) => &[(3600, 23), (60, 59), (1, 59)],
        _ => return Err(bad("too many fields")),
    };
    let mut secs = days.map_or(Some(0), |d| d.checked_mul(86_400)).ok_or_else(|| bad("too long"))?;
    for (i, (&v, &(unit, max))) in fields.iter().zip(units).enumerate() {
        if (i > 0 || days.is_some()) && v > max {
            return Err(bad(&format!("{v} is more than {max}")));
        }
        secs = v.checked_mul(unit).and_then(|s| s.checked_add(secs)).ok_or_else(|| bad("too long"))?;
    }
    Ok(secs)
}

/// Refuses a `--signal-before` Slurm cannot take, or one that would warn
/// the task as soon as it starts: it would checkpoint, requeue and start
/// again forever without progress. `limit` is the array's time limit in
/// seconds (0: none) and `from` says where it came from.
fn check_signal_before(signal_before: u64, limit: u64, from: &str) -> Result<()> {
    if signal_before > MAX_SIGNAL_BEFORE {
        return Err(StudyError::Option(format!("--signal-before {signal_before}: Slurm's --signal takes at most {MAX_SIGNAL_BEFORE} seconds")));
    }
    if signal_before == 0 {
        return Err(StudyError::Option("--signal-before 0: Slurm would give no warning before the time limit, so a task reaching it would be killed without a checkpoint; give at least the seconds a checkpoint takes (default 300)".into()));
    }
    // Slurm counts time limits in minutes, rounding seconds up.
    let limit = limit.div_ceil(60) * 60;
    if limit > 0 && signal_before >= limit {
        return Err(StudyError::Option(format!(
            "--signal-before {signal_before} is not shorter than the time limit {from} ({limit} s): every task would be told to checkpoint as soon as it starts and requeue itself forever without progress; give a longer --time or a smaller --signal-before"
        )));
    }
    Ok(())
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
    let capacity: usize = (0..spec.learner_count()).map(|i| spec.learner_of(i).buffer_capacity).sum();
    capacity as f64 * (8.0 * row as f64 + 6.0)
}

/// `p` quoted for bash (single quotes).
fn shell_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// The log file `name` (a Slurm filename pattern such as `slurm-%j.log`)
/// in directory `dir`, for an `#SBATCH --output` line: in double quotes,
/// which sbatch strips, with every `%` of `dir` written `%%`, which sbatch
/// reads as a literal `%` (sbatch(1), "filename pattern"), so that a
/// directory named e.g. `run%j` is not expanded. A backslash, which makes
/// sbatch expand no pattern at all, and a double quote are refused.
fn sbatch_log_path(dir: &Path, name: &str) -> Result<String> {
    let s = dir.display().to_string();
    for (c, why) in [('"', "a double quote"), ('\\', "a backslash (sbatch then expands no %A, %a or %j in the log name)")] {
        if s.contains(c) {
            return Err(StudyError::Option(format!("{s}: a path in an #SBATCH line cannot hold {why}")));
        }
    }
    Ok(format!("\"{}/{name}\"", s.replace('%', "%%")))
}

/// Refuses a path or option with a line break: it would end its script line
/// and inject the rest as a line of its own.
fn one_line(what: &str, s: &str) -> Result<()> {
    if s.contains('\n') || s.contains('\r') {
        return Err(StudyError::Option(format!("{what} {s:?} holds a line break, which would inject a line into the Slurm script")));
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
        Err(e) => return Err(StudyError::Exe { exe, reason: "no such file".into(), source: Some(e) }),
    };
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(StudyError::Exe { exe, reason: "not an executable file".into(), source: None });
    }
    match version_line(&exe) {
        Ok(v) if v.starts_with("encircle ") => Ok(exe),
        Ok(v) => Err(StudyError::Exe { reason: format!("not an encircle binary: `{} --version` printed {v:?}, not \"encircle VERSION\"", exe.display()), exe, source: None }),
        Err((why, source)) => Err(StudyError::Exe { reason: format!("not an encircle binary: `{} --version` {why}", exe.display()), exe, source }),
    }
}

/// How long `EXE --version` may take before the binary is refused.
const VERSION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// The first line `exe --version` prints on stdout (at most 4 KiB are
/// read), or why there is none: it could not start, failed, or did not
/// answer within [`VERSION_TIMEOUT`] (it is then killed).
fn version_line(exe: &Path) -> Result<String, (String, Option<std::io::Error>)> {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(exe).arg("--version").stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::null()).spawn().map_err(|e| ("could not be started".to_string(), Some(e)))?;
    let mut stdout = child.stdout.take().expect("piped");
    // Read on a thread: a binary that never ends its output cannot hold this up.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        let _ = (&mut stdout).take(4096).read_to_end(&mut buf);
        let _ = tx.send(buf);
    });
    let t0 = std::time::Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if t0.elapsed() < VERSION_TIMEOUT => std::thread::sleep(std::time::Duration::from_millis(10)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err((format!("did not end within {} s", VERSION_TIMEOUT.as_secs()), None));
            }
            Err(e) => return Err(("could not be waited for".to_string(), Some(e))),
        }
    };
    let out = rx.recv_timeout(std::time::Duration::from_secs(1)).unwrap_or_default();
    let line = String::from_utf8_lossy(&out).lines().next().unwrap_or("").to_string();
    if !status.success() {
        return Err((format!("failed ({}) after printing {line:?}", crate::study::exit_description(status)), None));
    }
    Ok(line)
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
    for (flag, values) in [("--sbatch", &opts.extra[..]), ("--sbatch-aggregate", &opts.extra_aggregate[..]), ("--time", opts.time.as_slice())] {
        for v in values {
            one_line(flag, v)?;
        }
    }
    // The array runs (and is sized for) the cells encircle trains.
    let indices = array_indices(cells)?;
    let own: Vec<Cell> = cells.iter().filter(|c| c.trained_here()).cloned().collect();
    let (time, why) = match &opts.time {
        Some(t) => {
            check_signal_before(opts.signal_before, parse_slurm_time(t)?, &format!("--time {t}"))?;
            (t.clone(), format!("--time {t}"))
        }
        None => {
            let rates = opts.rates_from.clone().unwrap_or_else(|| default_rates_dir(&study));
            let (minutes, why) = time_limit(&own, &rates)?;
            let time = slurm_time(minutes);
            check_signal_before(opts.signal_before, minutes * 60, &format!("{time} estimated"))?;
            (time, format!("{why}, x 1.5 + 10 min"))
        }
    };
    let logs = out.join("logs");
    let (array_log, aggregate_log) = (sbatch_log_path(&logs, "slurm-%A_%a.log")?, sbatch_log_path(&logs, "slurm-aggregate-%j.log")?);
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
         #SBATCH --signal=B:USR1@{signal}\n\
         #SBATCH --open-mode=append\n\
         #SBATCH --output={array_log}\n\
         {extra}\
         # encircle runs in the background so that this shell can pass signals on.\n\
         # SIGUSR1, Slurm's warning {signal} s before the time limit (by hand: scancel\n\
         # --batch --signal=USR1 JOB_TASK): encircle checkpoints and exits 3, and the\n\
         # task requeues itself, so its next allocation resumes the cell.\n\
         # SIGTERM (scancel JOB, or a preemption that cancels): encircle checkpoints and\n\
         # exits 3, and the task ends without a requeue; the submit script resumes it.\n\
         signalled=0; warned=0; cancelled=0; pid=\n\
         trap 'signalled=1; warned=1; [ -n \"$pid\" ] && kill -USR1 \"$pid\" 2>/dev/null' USR1\n\
         trap 'signalled=1; cancelled=1; [ -n \"$pid\" ] && kill -TERM \"$pid\" 2>/dev/null' TERM INT HUP\n\
         {exe} study {study}{scale} --out {out}{dirty} --cell \"$SLURM_ARRAY_TASK_ID\" &\n\
         pid=$!\n\
         # A signal that came before encircle had a pid is passed on now.\n\
         if [ \"$cancelled\" = 1 ]; then kill -TERM \"$pid\"; elif [ \"$warned\" = 1 ]; then kill -USR1 \"$pid\"; fi\n\
         wait \"$pid\"; status=$?\n\
         # A trapped signal ends a wait early: wait again for encircle's own status.\n\
         while [ \"$signalled\" = 1 ]; do signalled=0; wait \"$pid\"; status=$?; done\n\
         task=\"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n\
         # encircle handles signals from the first line of its main; one that came in\n\
         # the instant before (exit 128 + its number) found nothing started, and counts\n\
         # as a checkpoint too.\n\
         case \"$status\" in $((128 + $(kill -l USR1))) | $((128 + $(kill -l TERM)))) status=3 ;; esac\n\
         if [ \"$status\" = 3 ] && [ \"$warned\" = 1 ] && [ \"$cancelled\" = 0 ]; then\n\
         \x20 echo \"cell $SLURM_ARRAY_TASK_ID checkpointed (exit 3) on the time-limit warning: requeueing $task\"\n\
         \x20 scontrol requeue \"$task\"\n\
         elif [ \"$status\" = 3 ]; then\n\
         \x20 echo \"cell $SLURM_ARRAY_TASK_ID checkpointed (exit 3) and stopped: not requeued; run the submit script again to resume the study\"\n\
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
        "#!/bin/bash\n# Submits the study's array, then its aggregate once every task has ended.\n# Safe to run again: finished cells are skipped, interrupted ones resume.\nset -euo pipefail\narray=$(sbatch --parsable {})\naggregate=$(sbatch --parsable --dependency=afterany:\"${{array%%;*}}\" {})\necho \"$aggregate\"\necho \"array job $array\"\necho \"stop the study (every running cell checkpoints; run this script again to resume): scancel ${{array%%;*}} ${{aggregate%%;*}}\"\n",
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
        assert_eq!(mem_mib(&[small.clone(), big]), (1.5 * (2.0 * bytes / 1048576.0 + 128.0)).ceil() as u64, "the largest cell decides");
        // A learned target with a learner of its own counts its own buffer.
        let mut sim3 = small;
        sim3.spec.target_motion = crate::spec::TargetMotion::Learned;
        sim3.spec.target_learner = Some(crate::spec::LearnerSpec { buffer_capacity: 1_000_000, ..sim3.spec.learner.clone() });
        let bytes = (1e6 + n as f64) * (8.0 * row as f64 + 6.0);
        assert_eq!(mem_mib(&[sim3]), (1.5 * (2.0 * bytes / 1048576.0 + 128.0)).ceil() as u64, "the target's buffer, not the robots'");
    }

    #[test]
    fn slurm_time_formats_parse_to_seconds_and_others_are_refused_naming_time() {
        for (t, secs) in [("90", 5400), ("0", 0), ("10:30", 630), ("01:15:00", 4500), ("2-3", 2 * 86400 + 3 * 3600), ("1-02:30", 86400 + 9000), ("0-00:01:00", 60), ("1-01:00:00", 90000)] {
            assert_eq!(parse_slurm_time(t).unwrap(), secs, "{t}");
        }
        for t in ["banana", "", "1:2:3:4", "-5", "1-", "1-2:3:4:5", "10:60", "1:75:00", "1-24", "1.5", " 10", "99999999999999999999", "999999999999999999-0"] {
            let e = parse_slurm_time(t).unwrap_err();
            assert!(matches!(e, StudyError::Option(_)) && e.to_string().starts_with(&format!("--time {t:?}: ")), "{t}: {e}");
        }
    }

    #[test]
    fn a_signal_slurm_cannot_send_or_that_comes_at_once_is_refused_naming_both_values() {
        assert!(check_signal_before(300, 660, "x").is_ok());
        assert!(check_signal_before(20, 60, "x").is_ok());
        assert!(check_signal_before(300, 0, "--time 0").is_ok(), "no time limit: nothing to be early for");
        assert!(check_signal_before(280, 270, "--time 4:30").is_ok(), "Slurm rounds 4:30 up to 5 minutes");
        let e = check_signal_before(65536, 1_000_000, "x").unwrap_err().to_string();
        assert!(e.contains("--signal-before 65536") && e.contains("65535"), "{e}");
        let e = check_signal_before(3000, 660, "0-00:11:00 estimated").unwrap_err().to_string();
        assert!(e.contains("--signal-before 3000 is not shorter than the time limit 0-00:11:00 estimated (660 s)"), "{e}");
        let e = check_signal_before(300, 60, "--time 00:01:00").unwrap_err().to_string();
        assert!(e.contains("--signal-before 300") && e.contains("--time 00:01:00 (60 s)"), "{e}");
        assert!(check_signal_before(60, 60, "x").is_err(), "equal is not shorter");
        let e = check_signal_before(0, 660, "x").unwrap_err().to_string();
        assert!(e.contains("--signal-before 0") && e.contains("without a checkpoint"), "{e}");
    }

    #[test]
    fn a_percent_in_a_log_directory_is_a_literal_percent_for_sbatch() {
        assert_eq!(sbatch_log_path(Path::new("/s/run%j 50%/logs"), "slurm-%A_%a.log").unwrap(), "\"/s/run%%j 50%%/logs/slurm-%A_%a.log\"");
        assert_eq!(sbatch_log_path(Path::new("/s/plain"), "slurm-aggregate-%j.log").unwrap(), "\"/s/plain/slurm-aggregate-%j.log\"");
        for bad in ["/s/a\"b", "/s/a\\b"] {
            assert!(matches!(sbatch_log_path(Path::new(bad), "x.log"), Err(StudyError::Option(_))), "{bad}");
        }
    }

    #[test]
    fn an_exe_that_is_not_encircle_is_refused_naming_what_it_printed() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("encircle-exe-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let script = |name: &str, body: &str| {
            let p = dir.join(name);
            std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
            p
        };
        let silent = script("silent", "exit 0");
        let e = job_exe(Some(&silent)).unwrap_err().to_string();
        assert_eq!(e, format!("--exe {0}: not an encircle binary: `{0} --version` printed \"\", not \"encircle VERSION\"", silent.display()));
        let failing = script("failing", "echo 'encircle 0.1.0'; exit 4");
        let e = job_exe(Some(&failing)).unwrap_err().to_string();
        assert!(e.contains("not an encircle binary") && e.contains("failed (exit 4) after printing \"encircle 0.1.0\""), "{e}");
        let other = script("other", "echo 'encircler 2'");
        assert!(job_exe(Some(&other)).unwrap_err().to_string().contains("printed \"encircler 2\""));
        let fine = script("fine", "echo 'encircle 0.1.0 (a wrapper)'");
        assert_eq!(job_exe(Some(&fine)).unwrap(), fine);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn slurm_time_format() {
        assert_eq!(slurm_time(75), "0-01:15:00");
        assert_eq!(slurm_time(1500), "1-01:00:00");
    }
}
