//! The study as a Slurm job array on a real single-node Slurm (Debian's
//! slurm-wlm 22.05, no munge: `tests/slurm/single-node.conf.template`),
//! started here as root and stopped by PID when the test ends:
//! - the emitted scripts run the smoke study's 8 cells as an array and the
//!   aggregate as a dependent job. One task fails once (its evaluation, as
//!   on a full disk, exit 1); the aggregate job still runs (`afterany`) and
//!   refuses, naming that cell. Once the fault is gone, running
//!   `FILE.submit` again skips the 7 finished cells and evaluates the failed
//!   one without training it again, and the aggregate is byte-identical to
//!   the one `--jobs 2` writes on this machine;
//! - a task warned (SIGUSR1 to its batch shell, `scancel --batch
//!   --signal=USR1`, as Slurm's time-limit warning comes) at pseudo-random
//!   moments of its start-up, its training and its evaluation, over 20 and
//!   more allocations, checkpoints, exits 3 and requeues itself every time;
//!   no allocation is lost, and the cell is byte-identical to an
//!   uninterrupted one;
//! - one plain `scancel` of a running array stops it in one call: every
//!   running task checkpoints and ends, none requeues itself; running the
//!   submit script again resumes the cells to the bytes of a local run;
//! - a task under a one-minute `--time` gets Slurm's own time-limit warning
//!   (`#SBATCH --signal=B:USR1@S`) before the limit, checkpoints, exits 3,
//!   requeues itself and finishes in a later allocation, byte-identical to
//!   an uninterrupted cell;
//! - every output directory holds a space, which the `#SBATCH` lines quote.
//!
//! Without Slurm installed (or with ENCIRCLE_SKIP_SLURM=1) the test is
//! skipped with one loud line; `.ci/run` installs it, and in CI a missing
//! Slurm fails the test.

mod common;

use common::{bin, ok, require_tool, stderr, tmp};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running slurmctld + slurmd pair, stopped (by PID) when dropped.
struct Cluster {
    conf: PathBuf,
    daemons: Vec<Child>,
}

/// The job ids `FILE.submit` printed: the array and its aggregate job.
struct Submitted {
    array: String,
    aggregate: String,
}

/// States in which a job, or an array task, no longer runs: it was requeued
/// (PENDING) or it ended.
const NOT_RUNNING: [&str; 8] = ["PENDING", "COMPLETED", "FAILED", "TIMEOUT", "CANCELLED", "OUT_OF_MEMORY", "NODE_FAIL", "PREEMPTED"];

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let host = String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
        for sub in ["state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        let template = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/slurm/single-node.conf.template")).unwrap();
        let conf_text: String = template.lines().filter(|l| !l.starts_with('#')).map(|l| format!("{}\n", l.replace("$T", &dir.display().to_string()).replace("HOST", &host))).collect();
        let conf = dir.join("slurm.conf");
        std::fs::write(&conf, conf_text).unwrap();
        let daemon = |name: &str, args: &[&str]| {
            let log = std::fs::File::create(dir.join("log").join(format!("{name}.out"))).unwrap();
            Command::new(name).args(args).env("SLURM_CONF", &conf).stdout(log.try_clone().unwrap()).stderr(log).spawn().unwrap_or_else(|e| panic!("cannot start {name}: {e}"))
        };
        let daemons = vec![daemon("slurmctld", &["-D", "-i"]), daemon("slurmd", &["-D"])];
        let c = Cluster { conf, daemons };
        c.wait_until(Duration::from_secs(60), "the node to become idle", || {
            let o = c.cmd("sinfo").args(["-h", "-o", "%t"]).output().ok()?;
            String::from_utf8_lossy(&o.stdout).trim().starts_with("idle").then_some(())
        });
        c
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn wait_until<T>(&self, limit: Duration, what: &str, mut f: impl FnMut() -> Option<T>) -> T {
        let t0 = Instant::now();
        loop {
            if let Some(v) = f() {
                return v;
            }
            assert!(t0.elapsed() < limit, "timed out after {limit:?} waiting for {what}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Runs a `FILE.submit` script and returns the job ids it printed (the
    /// aggregate's from its `sbatch --parsable`, then `array job ID`).
    fn submit(&self, script: &Path) -> Submitted {
        let o = self.cmd("bash").arg(script).output().unwrap();
        assert!(o.status.success(), "{}: {}", script.display(), stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let id = |s: &str| s.trim().split(';').next().unwrap().to_string();
        let array = text.lines().find_map(|l| l.strip_prefix("array job ")).unwrap_or_else(|| panic!("no array job id: {text}"));
        Submitted { array: id(array), aggregate: id(text.lines().next().unwrap()) }
    }

    /// Waits until no task of the array and not the aggregate job of `jobs`
    /// is pending or running (other jobs of the cluster may go on); fails
    /// at once if the aggregate job can never start.
    fn wait_done(&self, jobs: &Submitted, limit: Duration) {
        self.wait_until(limit, &format!("jobs {} and {} to end", jobs.array, jobs.aggregate), || {
            let o = self.cmd("squeue").args(["-h", "-o", "%F %r"]).output().ok().filter(|o| o.status.success())?;
            let text = String::from_utf8_lossy(&o.stdout).into_owned();
            assert!(!text.lines().any(|l| l == format!("{} DependencyNeverSatisfied", jobs.aggregate)), "the aggregate job {} waits for a dependency that can never be satisfied", jobs.aggregate);
            text.lines().filter_map(|l| l.split_whitespace().next()).all(|id| id != jobs.array && id != jobs.aggregate).then_some(())
        });
    }

    /// Field `field` of job `id` (e.g. `123_0`) as `scontrol show job` reports it.
    fn job_field(&self, id: &str, field: &str) -> String {
        let o = self.cmd("scontrol").args(["show", "job", id]).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let key = format!("{field}=");
        text.split_whitespace().find_map(|w| w.strip_prefix(key.as_str())).unwrap_or("UNKNOWN").to_string()
    }

    fn job_state(&self, id: &str) -> String {
        self.job_field(id, "JobState")
    }

    /// Slurm holds a requeued job for its credential lifetime (BeginTime,
    /// 121 s whatever `AuthInfo=cred_expire` says); a real study just waits
    /// that long, the test releases the job after 2 s: released at once,
    /// the task failed ("Job N already killed, do not launch batch job").
    fn release(&self, job: &str) {
        std::thread::sleep(Duration::from_secs(2));
        let o = self.cmd("scontrol").args(["update", &format!("JobId={job}"), "StartTime=now"]).output().unwrap();
        assert!(o.status.success(), "scontrol update JobId={job} StartTime=now: {}", stderr(&o));
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in &mut self.daemons {
            let _ = Command::new("kill").arg(d.id().to_string()).status();
            let t0 = Instant::now();
            while d.try_wait().ok().flatten().is_none() && t0.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = d.kill();
            let _ = d.wait();
        }
    }
}

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/smoke.ron")
}

fn emit(study: &Path, out: &Path, script: &Path, extra: &[&str]) {
    let o = bin().args(["study", "--allow-dirty"]).arg(study).arg("--out").arg(out).arg("--emit-slurm").arg(script).args(extra).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Every task log of array job `array` under `out/logs`, by task index.
fn task_logs(out: &Path, array: &str) -> Vec<(usize, String)> {
    let prefix = format!("slurm-{array}_");
    let mut logs: Vec<(usize, String)> = std::fs::read_dir(out.join("logs"))
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let task = name.strip_prefix(&prefix)?.strip_suffix(".log")?.parse().ok()?;
            Some((task, std::fs::read_to_string(e.path()).unwrap_or_default()))
        })
        .collect();
    logs.sort();
    logs
}

/// The cell of the smoke study whose first run fails.
const FAILING_TASK: usize = 5;

/// `dir/encircle-faulty`, given as `--exe`: runs this encircle, but array
/// task [`FAILING_TASK`] fails its evaluation as on a full disk
/// (`ENCIRCLE_FAULT=fail-eval:1`, exit 1) while the file `fault` exists.
fn faulty_exe(dir: &Path, fault: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("encircle-faulty");
    let text = format!(
        "#!/bin/bash\nif [ \"${{SLURM_ARRAY_TASK_ID:-}}\" = {FAILING_TASK} ] && [ -e '{}' ]; then export ENCIRCLE_FAULT=fail-eval:1; fi\nexec '{}' \"$@\"\n",
        fault.display(),
        env!("CARGO_BIN_EXE_encircle")
    );
    std::fs::write(&p, text).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// The smoke study as an array with one task failing once: the aggregate job
/// runs anyway and refuses, naming the cell; after the fix, `FILE.submit`
/// again finishes the study, to the bytes of `--jobs 2`.
fn an_array_with_a_failed_task(cluster: &Cluster, d: &Path) {
    let out = d.join("array dir");
    let script = d.join("smoke.sbatch");
    let fault = d.join("disk full");
    std::fs::write(&fault, "").unwrap();
    emit(&smoke(), &out, &script, &["--max-parallel", "2", "--exe", &faulty_exe(d, &fault).display().to_string()]);
    let text = std::fs::read_to_string(&script).unwrap();
    for line in ["#SBATCH --array=0-7%2", "#SBATCH --cpus-per-task=1", "#SBATCH --requeue", "#SBATCH --time="] {
        assert!(text.contains(line), "script lacks {line:?}:\n{text}");
    }
    let submit = d.join("smoke.sbatch.submit");
    let first = cluster.submit(&submit);
    cluster.wait_done(&first, Duration::from_secs(300));
    let failed = format!("{}_{FAILING_TASK}", first.array);
    assert_eq!((cluster.job_state(&failed), cluster.job_field(&failed, "ExitCode")), ("FAILED".into(), "1:0".into()), "task {failed} failed its evaluation once");
    for k in (0..8).filter(|k| *k != FAILING_TASK) {
        assert_eq!(cluster.job_state(&format!("{}_{k}", first.array)), "COMPLETED", "task {k}");
    }
    assert_eq!(cluster.job_state(&first.aggregate), "FAILED", "the aggregate job ran after the failed task (afterany) and refused");
    let refusal = std::fs::read_to_string(out.join("logs").join(format!("slurm-aggregate-{}.log", first.aggregate))).unwrap();
    let named = format!("cell {FAILING_TASK} (sim1_no_priority-step_gate-s2): trained, evaluation missing");
    assert!(refusal.contains("1 of 8 cells are not finished") && refusal.contains(&named), "aggregate log:\n{refusal}");
    assert!(!out.join("aggregate").exists(), "a refused aggregate writes nothing");
    let log = out.join("cells/sim1_no_priority-step_gate-s2/episodes.csv");
    let trained = std::fs::metadata(&log).unwrap().modified().unwrap();

    // The disk has room again: the same submit script finishes the study.
    std::fs::remove_file(&fault).unwrap();
    let second = cluster.submit(&submit);
    cluster.wait_done(&second, Duration::from_secs(300));
    assert_eq!(cluster.job_state(&second.aggregate), "COMPLETED");
    let logs = task_logs(&out, &second.array);
    assert_eq!(logs.len(), 8, "one log per task of the second array");
    for (k, log) in &logs {
        let skipped = log.contains("already finished");
        assert!(skipped == (*k != FAILING_TASK) && log.contains(&format!("cell {k} (")), "task {k} of the second array:\n{log}");
    }
    assert_eq!(std::fs::metadata(&log).unwrap().modified().unwrap(), trained, "the failed cell was evaluated, not trained again");
    let local = d.join("local");
    ok(bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&local).args(["--jobs", "2"]).output().unwrap());
    ok(bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&local).arg("--aggregate").output().unwrap());
    common::assert_identical(&local.join("aggregate"), &out.join("aggregate"), "Slurm array aggregate vs --jobs 2");
}

/// The cell of [`common::long_study`], under a study output directory.
const LONG_CELL: &str = "cells/sim1_priority-printed-s4";

/// Waits until the long study's cell under `out` has logged a few episodes.
fn wait_for_episodes(cluster: &Cluster, out: &Path) {
    let log = out.join(LONG_CELL).join("episodes.csv.partial");
    cluster.wait_until(Duration::from_secs(120), "the task to log a few episodes", || std::fs::metadata(&log).ok().filter(|m| m.len() >= 2_000).map(|_| ()));
}

/// A one-cell study whose cell trains 150 short episodes and then
/// evaluates long enough (150 episodes of 600 steps per controller) for a
/// warning to land inside its evaluation.
fn warned_study(dir: &Path) -> PathBuf {
    let spec = common::repro("sim1_priority.ron");
    let text = format!(
        r#"(name: "warned", specs: [{spec:?}], seeds: [7], variants: [(name: "warned")],
            set: ["episode.steps=30", "episode.checkpoint_every=0", "learner.batch_size=32", "learner.buffer_capacity=500", "eval.episodes=2", "eval.steps=Some(600)"],
            eval: (episodes: Some(150)),
            scale: Some((episodes: Some(150), warmup: Some(64))))"#,
    );
    let p = dir.join("warned.ron");
    std::fs::write(&p, text).unwrap();
    p
}

const WARNED_CELL: &str = "cells/sim1_priority-warned-s7";

/// Warnings the test sends at the least (one per allocation but the last).
const WARNINGS: usize = 20;

/// Where in its cell an allocation is when the warning comes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Moment {
    StartUp,
    Training,
    Evaluation,
}

/// Whether the cell in `cell` is evaluating (an evaluation output staged).
fn evaluating(cell: &Path) -> bool {
    std::fs::read_dir(cell).map(|d| d.flatten().any(|e| e.file_name().to_string_lossy().starts_with("eval_") && e.file_name().to_string_lossy().ends_with(".partial"))).unwrap_or(false)
}

/// The time-limit warning by hand (`scancel --batch --signal=USR1`) at
/// pseudo-random moments of start-up, training and evaluation, one per
/// allocation, at least [`WARNINGS`] of them: each allocation checkpoints
/// and requeues itself, none is lost, and a last unwarned allocation
/// finishes the cell. Returns the study output directory.
fn a_warned_task(cluster: &Cluster, d: &Path) -> PathBuf {
    let file = warned_study(d);
    let out = d.join("warned dir");
    emit(&file, &out, &d.join("warned.sbatch"), &[]);
    let jobs = cluster.submit(&d.join("warned.sbatch.submit"));
    let task = format!("{}_0", jobs.array);
    let cell = out.join(WARNED_CELL);
    let log = cell.join("episodes.csv.partial");
    // xorshift64: the same moments on every run of the test.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut random_ms = |below: u64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        Duration::from_millis(state % below)
    };
    let mut hit: Vec<Moment> = Vec::new();
    loop {
        let pid = cluster.wait_until(Duration::from_secs(120), "the task's encircle to start", || {
            let state = cluster.job_state(&task);
            assert!(state == "RUNNING" || state == "PENDING" || state == "CONFIGURING", "task {task} is {state} after {} warnings", hit.len());
            cell_pid(&out)
        });
        let trained = cell.join("policies").is_dir();
        let evaluations = hit.iter().filter(|m| **m == Moment::Evaluation).count();
        if hit.len() >= WARNINGS && trained && evaluations >= 2 {
            break;
        }
        let moment = if hit.len() % 3 == 0 {
            std::thread::sleep(random_ms(40));
            Moment::StartUp
        } else if !trained && !evaluating(&cell) {
            let size = |p: &Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
            let before = size(&log);
            cluster.wait_until(Duration::from_secs(60), "the cell to log an episode", || (size(&log) > before || evaluating(&cell) || cell_pid(&out) != Some(pid)).then_some(()));
            std::thread::sleep(random_ms(300));
            Moment::Training
        } else {
            cluster.wait_until(Duration::from_secs(60), "the cell to evaluate", || (evaluating(&cell) || cell_pid(&out) != Some(pid)).then_some(()));
            std::thread::sleep(random_ms(300));
            Moment::Evaluation
        };
        let o = cluster.cmd("scancel").args(["--batch", "--signal=USR1", &task]).output().unwrap();
        assert!(o.status.success(), "scancel: {}", stderr(&o));
        hit.push(moment);
        let state = cluster.wait_until(Duration::from_secs(60), "the warned task to end its allocation", || Some(cluster.job_state(&task)).filter(|s| NOT_RUNNING.contains(&s.as_str())));
        let logs: String = task_logs(&out, &jobs.array).into_iter().map(|(_, l)| l).collect();
        assert_eq!(state, "PENDING", "warning {} ({moment:?}) did not requeue the task; its log:\n{logs}", hit.len());
        cluster.release(&task);
    }
    cluster.wait_done(&jobs, Duration::from_secs(300));
    let logs: String = task_logs(&out, &jobs.array).into_iter().map(|(_, l)| l).collect();
    assert_eq!(cluster.job_state(&task), "COMPLETED", "task log:\n{logs}");
    assert_eq!(cluster.job_field(&task, "Restarts"), hit.len().to_string(), "one allocation per warning, none lost");
    assert_eq!(logs.matches("requeueing").count(), hit.len(), "every warning requeued the task:\n{logs}");
    assert!(logs.contains("interrupted after episode") && logs.contains("evaluation train of") && logs.contains("finished in"), "task log:\n{logs}");
    assert!(!logs.contains("FAILED") && !logs.contains("panicked"), "task log:\n{logs}");
    assert!(out.join("aggregate/variants.csv").is_file(), "the aggregate ran once the cell was finished: logs in {}", out.join("logs").display());
    eprintln!("warned cell finished after {} warnings: {hit:?}", hit.len());
    out
}

/// Two cells, 400 episodes each: long enough to be running when cancelled.
fn two_cells(dir: &Path) -> PathBuf {
    let file = common::long_study(dir);
    let text = std::fs::read_to_string(&file).unwrap().replace("seeds: [4]", "seeds: [4, 5]").replace("episodes: Some(150)", "episodes: Some(400)");
    let p = dir.join("two.ron");
    std::fs::write(&p, text).unwrap();
    p
}

const TWO_CELLS: [&str; 2] = ["cells/sim1_priority-printed-s4", "cells/sim1_priority-printed-s5"];

/// One plain `scancel` of the running array stops it: both tasks
/// checkpoint and end, neither requeues itself. The submit script run again
/// resumes both to the bytes of a local run. Returns the study directory.
fn a_cancelled_array(cluster: &Cluster, d: &Path) -> PathBuf {
    let file = two_cells(d);
    let out = d.join("cancelled dir");
    emit(&file, &out, &d.join("two.sbatch"), &["--max-parallel", "2"]);
    let submit = d.join("two.sbatch.submit");
    let jobs = cluster.submit(&submit);
    for c in TWO_CELLS {
        let log = out.join(c).join("episodes.csv.partial");
        cluster.wait_until(Duration::from_secs(120), "both tasks to log a few episodes", || std::fs::metadata(&log).ok().filter(|m| m.len() >= 2_000).map(|_| ()));
    }
    let o = cluster.cmd("scancel").arg(&jobs.array).output().unwrap();
    assert!(o.status.success(), "scancel: {}", stderr(&o));
    let t0 = Instant::now();
    cluster.wait_done(&jobs, Duration::from_secs(120));
    let logs: String = task_logs(&out, &jobs.array).into_iter().map(|(_, l)| l).collect();
    for k in 0..2 {
        let t = format!("{}_{k}", jobs.array);
        assert_eq!((cluster.job_state(&t).as_str(), cluster.job_field(&t, "Restarts").as_str()), ("CANCELLED", "0"), "task {t} after one scancel; logs:\n{logs}");
    }
    assert!(!logs.contains("requeueing") && logs.matches("not requeued").count() == 2, "task logs:\n{logs}");
    for c in TWO_CELLS {
        assert!(out.join(c).join("checkpoints/latest.ckpt").is_file(), "{c} checkpointed on scancel; logs:\n{logs}");
    }
    assert!(!out.join("aggregate").exists(), "the aggregate found the cells unfinished");
    eprintln!("one scancel stopped the array in {:.1} s", t0.elapsed().as_secs_f64());
    let again = cluster.submit(&submit);
    cluster.wait_done(&again, Duration::from_secs(300));
    assert_eq!(cluster.job_state(&again.aggregate), "COMPLETED");
    let logs: String = task_logs(&out, &again.array).into_iter().map(|(_, l)| l).collect();
    assert_eq!(logs.matches("resumed and finished").count(), 2, "task logs:\n{logs}");
    out
}

/// The PID of the encircle process running a cell into study directory
/// `out` (the batch shell's child), if any.
fn cell_pid(out: &Path) -> Option<u32> {
    let want = out.display().to_string();
    std::fs::read_dir("/proc").ok()?.flatten().filter_map(|e| e.file_name().to_str()?.parse().ok()).find(|pid: &u32| {
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let args: Vec<String> = cmdline.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        args.first().is_some_and(|a| a.ends_with("encircle")) && args.iter().any(|a| *a == want) && args.iter().any(|a| a == "--cell")
    })
}

/// Whether SIGUSR1 (the time-limit warning, passed on by the batch shell)
/// waits, undelivered, for process `pid` (which is stopped).
fn warning_pending(pid: u32) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status.lines().filter_map(|l| l.strip_prefix("ShdPnd:").or_else(|| l.strip_prefix("SigPnd:"))).any(|m| u64::from_str_radix(m.trim(), 16).is_ok_and(|m| m & (1 << (libc::SIGUSR1 - 1)) != 0))
}

/// Seconds in Slurm's `[D-]HH:MM:SS` (as `RunTime=` shows it).
fn slurm_seconds(t: &str) -> u64 {
    let (days, hms) = t.split_once('-').map_or((0, t), |(d, rest)| (d.parse().unwrap(), rest));
    let f: Vec<u64> = hms.split(':').map(|x| x.parse().unwrap_or_else(|_| panic!("not a Slurm time: {t}"))).collect();
    assert_eq!(f.len(), 3, "not a Slurm time: {t}");
    days * 86_400 + f[0] * 3600 + f[1] * 60 + f[2]
}

/// A stopped process, continued when this is dropped (also on a failed
/// assertion, so that no stopped cell outlives the test).
struct Stopped(u32);

impl Stopped {
    fn new(pid: u32) -> Stopped {
        assert!(Command::new("kill").args(["-STOP", &pid.to_string()]).status().unwrap().success());
        Stopped(pid)
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        let _ = Command::new("kill").args(["-CONT", &self.0.to_string()]).status();
    }
}

/// At most this many allocations for the time-limited cell before the test
/// gives up (it needs two, three when the machine is slow).
const MAX_ALLOCATIONS: u32 = 6;

/// A cell under a one-minute time limit, warned 20 s before it. Slurm
/// checks its time limits every 30 s and warns at the first check within
/// 30 s of the warning time, so the warning reaches the batch shell 10-40 s
/// into each allocation (26-28 s in every run measured). The cell needs a
/// few seconds of CPU, fewer on a fast idle machine than on a loaded one, so
/// to end the first allocation before the cell on any machine the test
/// stops the cell (SIGSTOP, as a stalled node would hold it) once it has
/// logged a few episodes, until Slurm's warning is pending on it. The cell
/// then checkpoints, exits 3 and requeues itself, and a later allocation
/// finishes it. Returns the study output directory.
fn a_time_limited_task(cluster: &Cluster, d: &Path, long: &Path) -> PathBuf {
    let out = d.join("time-limited dir");
    let script = d.join("limited.sbatch");
    emit(long, &out, &script, &["--time", "0-00:01:00", "--signal-before", "20"]);
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --time=0-00:01:00\n") && text.contains("#SBATCH --signal=B:USR1@20\n"), "{text}");
    let jobs = cluster.submit(&d.join("limited.sbatch.submit"));
    let task = format!("{}_0", jobs.array);
    wait_for_episodes(cluster, &out);
    let stopped = Stopped::new(cell_pid(&out).expect("the task's encircle process"));
    cluster.wait_until(Duration::from_secs(90), "Slurm's time-limit warning to reach the cell", || warning_pending(stopped.0).then_some(()));
    let ran = cluster.job_field(&task, "RunTime");
    assert!(slurm_seconds(&ran) < 60, "the warning came {ran} into the allocation, not before its 1-minute limit");
    drop(stopped);
    let mut allocations = 1;
    let end = loop {
        let state = cluster.wait_until(Duration::from_secs(120), "the task to end its allocation", || Some(cluster.job_state(&task)).filter(|s| NOT_RUNNING.contains(&s.as_str())));
        if state != "PENDING" || allocations == MAX_ALLOCATIONS {
            break state;
        }
        cluster.release(&task);
        cluster.wait_until(Duration::from_secs(120), "the requeued task to start again", || (cluster.job_state(&task) != "PENDING").then_some(()));
        allocations += 1;
    };
    let log: String = task_logs(&out, &jobs.array).into_iter().map(|(_, l)| l).collect();
    assert_eq!(end, "COMPLETED", "after {allocations} allocations; task log:\n{log}");
    assert!(allocations >= 2 && cluster.job_field(&task, "Restarts") == (allocations - 1).to_string(), "{allocations} allocations, Restarts={}", cluster.job_field(&task, "Restarts"));
    assert!(log.contains("interrupted after episode") && log.contains("requeueing") && log.contains("resumed and finished"), "task log:\n{log}");
    cluster.wait_done(&jobs, Duration::from_secs(120));
    assert!(out.join("aggregate/variants.csv").is_file(), "the aggregate ran once the cell was finished: logs in {}", out.join("logs").display());
    eprintln!("time-limited cell finished in {allocations} allocations");
    out
}

#[test]
fn a_slurm_array_runs_the_study_to_the_local_bytes_through_failures_warnings_cancels_and_time_limits() {
    if !require_tool("Slurm array test (tests/slurm.rs)", "slurmctld", "apt-get install --no-install-recommends slurm-wlm", "ENCIRCLE_SKIP_SLURM") {
        return;
    }
    let d = tmp("slurm");
    let started = Instant::now();
    let cluster = Cluster::start(&d.join("cluster"));
    eprintln!("slurm up after {:.1} s", started.elapsed().as_secs_f64());
    let long = common::long_study(&d);
    // The cases run side by side (the node has 4 CPUs): the time-limited
    // task spends most of a minute waiting for Slurm's warning.
    let (limited, warned, cancelled) = std::thread::scope(|s| {
        let limited = s.spawn(|| a_time_limited_task(&cluster, &d, &long));
        let warned = s.spawn(|| a_warned_task(&cluster, &d));
        an_array_with_a_failed_task(&cluster, &d);
        eprintln!("array, failed task and aggregate done after {:.1} s", started.elapsed().as_secs_f64());
        let cancelled = a_cancelled_array(&cluster, &d);
        eprintln!("cancelled array done after {:.1} s", started.elapsed().as_secs_f64());
        let warned = warned.join().unwrap();
        eprintln!("warned task done after {:.1} s", started.elapsed().as_secs_f64());
        (limited.join().unwrap(), warned, cancelled)
    });
    eprintln!("time-limited task done after {:.1} s", started.elapsed().as_secs_f64());
    // The uninterrupted references, run here.
    let reference = |name: &str| {
        let out = d.join("uninterrupted").join(name);
        ok(bin().args(["study", "--allow-dirty"]).arg(d.join(format!("{name}.ron"))).arg("--out").arg(&out).args(["--jobs", "2"]).output().unwrap());
        out
    };
    common::assert_identical(&reference("long").join(LONG_CELL), &limited.join(LONG_CELL), "cell cut by a Slurm time limit and requeued");
    common::assert_identical(&reference("warned").join(WARNED_CELL), &warned.join(WARNED_CELL), "cell warned at random moments and requeued every time");
    let two = reference("two");
    for c in TWO_CELLS {
        common::assert_identical(&two.join(c), &cancelled.join(c), "cell of a cancelled array, resubmitted");
    }
    drop(cluster);
    let _ = Stdio::null();
}

#[test]
fn paper_scale_scripts_run_every_cell_without_the_study_scale() {
    // No Slurm needed: only the emitted text.
    let d = tmp("slurm-paper-scale");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/claims.ron");
    let (short, paper) = (d.join("short.sbatch"), d.join("paper.sbatch"));
    emit(&study, &d.join("short"), &short, &[]);
    emit(&study, &d.join("paper"), &paper, &["--paper-scale"]);
    let (s, p) = (std::fs::read_to_string(&short).unwrap(), std::fs::read_to_string(&paper).unwrap());
    assert!(!s.contains("--paper-scale"), "{s}");
    let run: Vec<&str> = p.lines().filter(|l| l.contains(" study ") && l.contains("--cell")).collect();
    assert!(run.len() == 1 && run[0].contains(" --paper-scale --out "), "{p}");
    assert!(std::fs::read_to_string(d.join("paper.sbatch.aggregate")).unwrap().contains(" --paper-scale --out "));
    let time = |t: &str| t.lines().find_map(|l| l.strip_prefix("#SBATCH --time=")).unwrap().to_string();
    assert!(time(&p) > time(&s), "a 60,000-episode cell needs longer than a 5,000-episode one: {} vs {}", time(&p), time(&s));
}

#[test]
fn a_bad_claims_file_for_the_aggregate_job_is_refused_before_any_script_is_written() {
    // No Slurm needed: the refusal comes before anything is emitted.
    let d = tmp("slurm-bad-claims");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/claims_smoke.ron");
    let claims = d.join("claims.ron");
    std::fs::write(&claims, "(study: \"studies/claims_smoke.ron\", nonsense: 1)").unwrap();
    let script = d.join("claims.sbatch");
    let o = bin().args(["study", "--allow-dirty"]).arg(&study).arg("--out").arg(d.join("study")).arg("--emit-slurm").arg(&script).arg("--with-report").arg(&claims).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "a bad claims file is bad input: {}", stderr(&o));
    assert!(stderr(&o).contains("claims.ron"), "the error names the file: {}", stderr(&o));
    assert!(!script.exists() && !d.join("study").exists(), "nothing is written");
}

#[test]
fn the_aggregate_job_with_report_decides_the_claims_as_the_local_report_does() {
    // No Slurm needed: the cells run locally, then the emitted aggregate
    // script runs under bash, as the dependent job would.
    let d = tmp("slurm-with-report");
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/studies/claims_smoke.ron");
    let claims = Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/claims.ron");
    let out = d.join("study");
    let script = d.join("claims.sbatch");
    emit(&study, &out, &script, &["--with-report", &claims.display().to_string()]);
    let agg = std::fs::read_to_string(d.join("claims.sbatch.aggregate")).unwrap();
    assert!(agg.contains(" --aggregate\n") && agg.contains("exec ") && agg.contains(" report "), "{agg}");
    // A fixed clean commit, as in tests/claims.rs: the report's provenance
    // section must not depend on whether the test binary's tree was clean.
    ok(bin().env("ENCIRCLE_FAKE_BUILD_COMMIT", "0000000000000000000000000000000000000000").args(["study", "--allow-dirty"]).arg(&study).arg("--out").arg(&out).args(["--jobs", "2"]).output().unwrap());
    let run = Command::new("bash").arg(d.join("claims.sbatch.aggregate")).current_dir(&d).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(out.join("aggregate/variants.csv").is_file());
    common::assert_same_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("results/quick/claims/REPORT.md"),
        &out.join("report/REPORT.md"),
        "the aggregate job's claims report vs results/quick/claims",
    );
    // A claims file that cannot be read is refused when the scripts are written.
    let o = bin().args(["study", "--allow-dirty"]).arg(&study).arg("--out").arg(&out).arg("--emit-slurm").arg(d.join("bad.sbatch")).args(["--with-report", "no/such/claims.ron"]).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("no/such/claims.ron"), "{}", stderr(&o));
    assert!(!d.join("bad.sbatch").exists(), "nothing written for a bad claims file");
}

/// A stand-in for encircle and `scontrol` under `dir/bin`, recording into
/// `$FAKE_DIR` (`dir/record`): the fake encircle answers `--version` as
/// encircle does (which `--exe` checks), records its arguments and
/// exits `$FAKE_EXIT`, or with `FAKE_MODE=wait` waits for SIGTERM or SIGUSR1
/// and exits 3, as a checkpointing cell does; the fake `scontrol` records its arguments.
fn fakes(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let bin_dir = dir.join("bin");
    std::fs::create_dir_all(&bin_dir).unwrap();
    std::fs::create_dir_all(dir.join("record")).unwrap();
    let scripts = [
        ("fake-encircle", "#!/bin/bash\nif [ \"$1\" = --version ]; then echo 'encircle 0.0.0 (a stand-in)'; exit 0; fi\nprintf '%s\\n' \"$@\" > \"$FAKE_DIR/args\"\nif [ \"$FAKE_MODE\" = wait ]; then\n  sleep 60 & s=$!\n  trap 'kill $s; exit 3' TERM USR1\n  touch \"$FAKE_DIR/started\"\n  wait $s\nfi\nexit \"${FAKE_EXIT:-0}\"\n"),
        ("scontrol", "#!/bin/bash\necho \"$@\" >> \"$FAKE_DIR/scontrol\"\n"),
    ];
    for (name, text) in scripts {
        let p = bin_dir.join(name);
        std::fs::write(&p, text).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    bin_dir
}

/// Runs the array script as task 5 of job 77 with the fakes first on PATH.
fn run_task(script: &Path, fakes: &Path, env: &[(&str, &str)]) -> std::process::Child {
    let path = format!("{}:{}", fakes.display(), std::env::var("PATH").unwrap_or_default());
    let mut c = Command::new("bash");
    let record = fakes.parent().unwrap().join("record");
    c.arg(script).env("PATH", path).env("FAKE_DIR", record).env("SLURM_ARRAY_TASK_ID", "5").env("SLURM_ARRAY_JOB_ID", "77");
    for (k, v) in env {
        c.env(k, v);
    }
    c.stdout(Stdio::piped()).spawn().unwrap()
}

#[test]
fn an_emitted_task_passes_signals_on_and_requeues_itself_when_its_cell_stopped() {
    // No Slurm needed: the array script runs under bash with fakes.
    let d = tmp("slurm-script");
    let fakes = fakes(&d);
    let record = d.join("record");
    let out = d.join("out dir");
    let script = d.join("s.sbatch");
    emit(&smoke(), &out, &script, &["--exe", &fakes.join("fake-encircle").display().to_string(), "--sbatch=--partition=debug", "--sbatch-aggregate=--time=01:00:00", "--signal-before", "120"]);
    let text = std::fs::read_to_string(&script).unwrap();
    let aggregate = std::fs::read_to_string(d.join("s.sbatch.aggregate")).unwrap();
    let submit = std::fs::read_to_string(d.join("s.sbatch.submit")).unwrap();
    let quoted = format!("#SBATCH --output=\"{}/logs/slurm-%A_%a.log\"", out.display());
    for line in [quoted.as_str(), "#SBATCH --signal=B:USR1@120", "#SBATCH --requeue", "#SBATCH --partition=debug", "env-steps/s, half of "] {
        assert!(text.contains(line), "array script lacks {line:?}:\n{text}");
    }
    let mem: u64 = text.lines().find_map(|l| l.strip_prefix("#SBATCH --mem=")).and_then(|m| m.strip_suffix('M')).unwrap().parse().unwrap();
    assert!(mem >= 192, "at least the 128 MiB base x 1.5: {mem}");
    assert!(!aggregate.contains("--partition=debug") && aggregate.contains("#SBATCH --time=01:00:00") && aggregate.contains("--output=\""), "{aggregate}");
    assert!(submit.contains("--dependency=afterany:"), "{submit}");

    // A cell that stopped with a checkpoint (exit 3) without a warning to
    // the task (a signal to encircle alone) is not requeued; the cell's
    // arguments hold the path with a space as one argument.
    let o = run_task(&script, &fakes, &[("FAKE_EXIT", "3")]).wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(3));
    assert!(!record.join("scontrol").exists(), "no warning: no requeue");
    let args = std::fs::read_to_string(record.join("args")).unwrap();
    let args: Vec<&str> = args.lines().collect();
    assert!(args.contains(&out.display().to_string().as_str()) && args.ends_with(&["--cell", "5"]), "the path with a space is one argument: {args:?}");
    // A finished or failed cell is not requeued either.
    for code in ["0", "1"] {
        let o = run_task(&script, &fakes, &[("FAKE_EXIT", code)]).wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code.parse().unwrap()));
        assert!(!record.join("scontrol").exists(), "exit {code}: no requeue");
    }
    // The time-limit warning (SIGUSR1 to the batch shell) reaches the cell,
    // which checkpoints, and the task requeues itself; SIGTERM (scancel)
    // reaches it too, and the task ends without a requeue.
    for (signal, requeued) in [("-USR1", true), ("-TERM", false)] {
        std::fs::remove_file(record.join("scontrol")).unwrap_or(());
        std::fs::remove_file(record.join("started")).unwrap_or(());
        let child = run_task(&script, &fakes, &[("FAKE_MODE", "wait")]);
        let t0 = Instant::now();
        while !record.join("started").exists() && t0.elapsed() < Duration::from_secs(30) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap().success());
        let o = child.wait_with_output().unwrap();
        let said = String::from_utf8_lossy(&o.stdout).into_owned();
        assert_eq!(o.status.code(), Some(3), "{signal}: {said}");
        assert_eq!(std::fs::read_to_string(record.join("scontrol")).ok(), requeued.then(|| "requeue 77_5\n".to_string()), "{signal}: {said}");
        assert!(said.contains(if requeued { "requeueing 77_5" } else { "not requeued" }), "{signal}: {said}");
    }
    // The submit script says how to stop the whole study in one call.
    assert!(submit.contains("scancel ${array%%;*} ${aggregate%%;*}"), "{submit}");
}

#[test]
fn paths_that_would_break_a_script_and_a_missing_exe_are_refused_before_writing() {
    let d = tmp("slurm-refusals");
    let script = d.join("s.sbatch");
    let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    let cases: Vec<(PathBuf, Vec<String>, &str)> = vec![
        (d.join("a\nb"), vec![], "--out \""),
        (d.join("out"), args(&["--exe", "/no/such/encircle"]), "--exe /no/such/encircle: no such file"),
        // An executable that is not encircle: the tasks would do nothing and the aggregate refuse.
        (d.join("out"), args(&["--exe", "/bin/true"]), "--exe /bin/true: not an encircle binary: `/bin/true --version` printed \"true"),
        (d.join("out"), args(&["--sbatch=--comment=x\n#SBATCH --array=0-99"]), "--sbatch \"--comment=x\\n#SBATCH --array=0-99\" holds a line break"),
        (d.join("out"), args(&["--sbatch-aggregate=--comment=x\ny"]), "--sbatch-aggregate \"--comment=x\\ny\" holds a line break"),
        (d.join("out"), args(&["--time", "01:00:00\n#SBATCH --array=0-99"]), "--time \"01:00:00\\n#SBATCH --array=0-99\" holds a line break"),
        // A time Slurm cannot read would be copied into the script.
        (d.join("out"), args(&["--time", "banana"]), "--time \"banana\": \"banana\" is not a number; Slurm takes minutes, MM:SS"),
        // Slurm's --signal takes at most 65535 seconds.
        (d.join("out"), args(&["--time", "30-00:00:00", "--signal-before", "70000"]), "--signal-before 70000: Slurm's --signal takes at most 65535 seconds"),
        // A warning at least as long as the limit: signalled at once, requeued forever.
        (d.join("out"), args(&["--time", "00:01:00"]), "--signal-before 300 is not shorter than the time limit --time 00:01:00 (60 s)"),
        (d.join("out"), args(&["--signal-before", "3000"]), "--signal-before 3000 is not shorter than the time limit 0-00:"),
    ];
    for (out, extra, why) in cases {
        let o = bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&out).arg("--emit-slurm").arg(&script).args(&extra).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{why}: bad input: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{why}: {}", stderr(&o));
        assert!(!script.exists() && !out.exists(), "{why}: nothing written");
    }
}

#[test]
fn a_percent_in_out_is_a_literal_percent_in_the_log_paths() {
    // No Slurm needed: only the emitted text. sbatch expands %j, %A, ... in
    // --output and reads %% as one %.
    let d = tmp("slurm-percent");
    let out = d.join("run%j 100%");
    let script = d.join("p.sbatch");
    emit(&smoke(), &out, &script, &[]);
    let logs = format!("{}/logs", out.display()).replace('%', "%%");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains(&format!("#SBATCH --output=\"{logs}/slurm-%A_%a.log\"\n")), "{text}");
    let aggregate = std::fs::read_to_string(d.join("p.sbatch.aggregate")).unwrap();
    assert!(aggregate.contains(&format!("#SBATCH --output=\"{logs}/slurm-aggregate-%j.log\"\n")), "{aggregate}");
    // The commands take the path as it is (in single quotes for bash).
    assert!(text.contains(&format!(" --out '{}' ", out.display())), "{text}");
}

/// The header line and the `#SBATCH --time=` line of an array script
/// emitted for `study` with the current directory `cwd`.
fn time_limit_from(cwd: &Path, study: &Path, extra: &[&str]) -> (String, String) {
    let script = cwd.join("t.sbatch");
    let o = bin().current_dir(cwd).args(["study", "--allow-dirty"]).arg(study).arg("--out").arg(cwd.join("out")).arg("--emit-slurm").arg(&script).args(extra).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&script).unwrap();
    let line = |prefix: &str| text.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no {prefix:?} line:\n{text}")).to_string();
    (line("# Time limit from "), line("#SBATCH --time="))
}

#[test]
fn the_time_limit_reads_the_rates_of_the_study_s_repository_from_any_directory() {
    // No Slurm needed: only the emitted text. A repository of its own (a
    // Cargo.toml, the committed Sim I manifest under results/, a study in
    // studies/) and a directory outside it.
    let d = tmp("slurm-rates");
    let (repo, elsewhere) = (d.join("repo"), d.join("elsewhere"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for sub in ["studies", "results/sim1_priority"] {
        std::fs::create_dir_all(repo.join(sub)).unwrap();
    }
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(repo.join("Cargo.toml"), "").unwrap();
    std::fs::copy(root.join("results/sim1_priority/manifest.json"), repo.join("results/sim1_priority/manifest.json")).unwrap();
    let spec = root.join("reproductions/sim1_priority.ron");
    let study = repo.join("studies/rates.ron");
    // 20,000 episodes of 60 steps: long enough that the rate decides the limit.
    std::fs::write(&study, format!("(name: \"rates\", specs: [{spec:?}], seeds: [1], variants: [(name: \"base\")], scale: Some((episodes: Some(20000))))")).unwrap();
    let inside = time_limit_from(&repo, Path::new("studies/rates.ron"), &[]);
    let outside = time_limit_from(&elsewhere, &study, &[]);
    assert_eq!(inside, outside, "the same rate source and time limit from any current directory");
    let results = std::fs::canonicalize(&repo).unwrap().join("results");
    assert!(inside.0.contains(&format!("env-steps/s recorded for sim1_priority in {}", results.display())), "{}", inside.0);
    // An explicit --rates-from is taken as given, relative to the current directory.
    let (why, time) = time_limit_from(&elsewhere, &study, &["--rates-from", "results"]);
    assert!(why.contains("the default 500 env-steps/s (results does not exist: give --rates-from)") && time != inside.1, "{why} / {time}");
    // And this repository's own studies read its committed results from anywhere.
    let (why, _) = time_limit_from(&elsewhere, &smoke(), &[]);
    assert!(why.contains(&format!("recorded for sim1_priority in {}", std::fs::canonicalize(root).unwrap().join("results").display())), "{why}");
}
