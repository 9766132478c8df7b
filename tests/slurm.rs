//! The study as a Slurm job array on a real single-node Slurm (Debian's
//! slurm-wlm 22.05, no munge: `tests/slurm/single-node.conf.template`),
//! started here as root and stopped by PID when the test ends:
//! - the emitted scripts run the smoke study's 8 cells as an array and the
//!   aggregate as a dependent job, and the aggregate is byte-identical to
//!   the one `--jobs 2` writes on this machine;
//! - a running task sent SIGTERM (`scancel --batch --signal=TERM`, as a preempting
//!   scheduler or the time-limit warning does) checkpoints, exits 3 and
//!   requeues itself (`scontrol requeue`); it resumes, the cell is
//!   byte-identical to an uninterrupted one, and the aggregate job, which
//!   waited for it (`afterany`), runs once the cell is finished;
//! - both output directories hold a space, which the `#SBATCH` lines quote.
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

    /// Waits until no job of the cluster is pending or running.
    fn wait_idle(&self, limit: Duration) {
        self.wait_until(limit, "the queue to drain", || {
            let o = self.cmd("squeue").args(["-h", "-o", "%i %T"]).output().ok()?;
            String::from_utf8_lossy(&o.stdout).trim().is_empty().then_some(())
        });
    }

    /// The state of job `id` (e.g. `123_0`) as scontrol reports it.
    fn job_state(&self, id: &str) -> String {
        let o = self.cmd("scontrol").args(["show", "job", id]).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("UNKNOWN").to_string()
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

#[test]
fn a_slurm_array_runs_the_study_to_the_local_bytes_and_survives_preemption() {
    if !require_tool("Slurm array test (tests/slurm.rs)", "slurmctld", "apt-get install --no-install-recommends slurm-wlm", "ENCIRCLE_SKIP_SLURM") {
        return;
    }
    let d = tmp("slurm");
    let started = Instant::now();
    let cluster = Cluster::start(&d.join("cluster"));
    eprintln!("slurm up after {:.1} s", started.elapsed().as_secs_f64());

    // The whole smoke study through the emitted scripts.
    let out = d.join("array dir");
    let script = d.join("smoke.sbatch");
    emit(&smoke(), &out, &script, &["--max-parallel", "2"]);
    let text = std::fs::read_to_string(&script).unwrap();
    for line in ["#SBATCH --array=0-7%2", "#SBATCH --cpus-per-task=1", "#SBATCH --requeue", "#SBATCH --time="] {
        assert!(text.contains(line), "script lacks {line:?}:\n{text}");
    }
    let submit = cluster.cmd("bash").arg(d.join("smoke.sbatch.submit")).output().unwrap();
    assert!(submit.status.success(), "submit: {}", stderr(&submit));
    cluster.wait_idle(Duration::from_secs(300));
    assert!(out.join("aggregate/variants.csv").is_file(), "the dependent aggregate job ran: logs in {}", out.join("logs").display());
    let local = d.join("local");
    ok(bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&local).args(["--jobs", "2"]).output().unwrap());
    ok(bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&local).arg("--aggregate").output().unwrap());
    common::assert_identical(&local.join("aggregate"), &out.join("aggregate"), "Slurm array aggregate vs --jobs 2");
    eprintln!("array and aggregate done after {:.1} s", started.elapsed().as_secs_f64());

    // Preemption: SIGTERM to a running task, requeue, resume.
    let long = common::long_study(&d);
    let pre = d.join("preempted dir");
    let script = d.join("long.sbatch");
    emit(&long, &pre, &script, &[]);
    let o = cluster.cmd("bash").arg(d.join("long.sbatch.submit")).output().unwrap();
    assert!(o.status.success(), "submit: {}", stderr(&o));
    let submitted = String::from_utf8_lossy(&o.stdout).into_owned();
    let array = submitted.lines().find_map(|l| l.strip_prefix("array job ")).unwrap_or_else(|| panic!("no array job id: {submitted}"));
    let job = format!("{}_0", array.trim().split(';').next().unwrap());
    let log = pre.join("cells/sim1_priority-printed-s4/episodes.csv.partial");
    cluster.wait_until(Duration::from_secs(120), "the task to log a few episodes", || std::fs::metadata(&log).ok().filter(|m| m.len() >= 2_000).map(|_| ()));
    let o = cluster.cmd("scancel").args(["--batch", "--signal=TERM", &job]).output().unwrap();
    assert!(o.status.success(), "scancel: {}", stderr(&o));
    // The task checkpoints, exits 3 and requeues itself.
    cluster.wait_until(Duration::from_secs(60), "the signalled task to requeue itself", || (cluster.job_state(&job) == "PENDING").then_some(()));
    assert!(pre.join("cells/sim1_priority-printed-s4/checkpoints/latest.ckpt").is_file(), "the task checkpointed on SIGTERM (state {})", cluster.job_state(&job));
    // Slurm holds a requeued job for a while (BeginTime); release it now.
    let o = cluster.cmd("scontrol").args(["update", &format!("JobId={job}"), "StartTime=now"]).output().unwrap();
    assert!(o.status.success(), "scontrol update StartTime=now: {}", stderr(&o));
    cluster.wait_idle(Duration::from_secs(300));
    let logs = std::fs::read_dir(pre.join("logs")).unwrap().flatten().map(|e| std::fs::read_to_string(e.path()).unwrap_or_default()).collect::<String>();
    assert!(logs.contains("interrupted after episode") && logs.contains("requeueing") && logs.contains("resumed and finished"), "task logs:\n{logs}");
    assert!(pre.join("aggregate/variants.csv").is_file(), "the aggregate ran after the requeued task finished: logs in {}", pre.join("logs").display());
    let reference = d.join("uninterrupted");
    ok(bin().args(["study", "--allow-dirty"]).arg(&long).arg("--out").arg(&reference).args(["--cell", "0"]).output().unwrap());
    common::assert_identical(&reference.join("cells/sim1_priority-printed-s4"), &pre.join("cells/sim1_priority-printed-s4"), "cell preempted under Slurm and requeued");
    eprintln!("slurm test done after {:.1} s", started.elapsed().as_secs_f64());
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
    ok(bin().args(["study", "--allow-dirty"]).arg(&study).arg("--out").arg(&out).args(["--jobs", "2"]).output().unwrap());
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
/// `$FAKE_DIR` (`dir/record`): the fake encircle records its arguments and
/// exits `$FAKE_EXIT`, or with `FAKE_MODE=wait` waits for SIGTERM and exits
/// 3, as a checkpointing cell does; the fake `scontrol` records its arguments.
fn fakes(dir: &Path) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let bin_dir = dir.join("bin");
    std::fs::create_dir_all(&bin_dir).unwrap();
    std::fs::create_dir_all(dir.join("record")).unwrap();
    let scripts = [
        ("fake-encircle", "#!/bin/bash\nprintf '%s\\n' \"$@\" > \"$FAKE_DIR/args\"\nif [ \"$FAKE_MODE\" = wait ]; then\n  sleep 60 & s=$!\n  trap 'kill $s; exit 3' TERM\n  touch \"$FAKE_DIR/started\"\n  wait $s\nfi\nexit \"${FAKE_EXIT:-0}\"\n"),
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
    for line in [quoted.as_str(), "#SBATCH --signal=B:TERM@120", "#SBATCH --requeue", "#SBATCH --partition=debug", "env-steps/s, half of "] {
        assert!(text.contains(line), "array script lacks {line:?}:\n{text}");
    }
    let mem: u64 = text.lines().find_map(|l| l.strip_prefix("#SBATCH --mem=")).and_then(|m| m.strip_suffix('M')).unwrap().parse().unwrap();
    assert!(mem >= 192, "at least the 128 MiB base x 1.5: {mem}");
    assert!(!aggregate.contains("--partition=debug") && aggregate.contains("#SBATCH --time=01:00:00") && aggregate.contains("--output=\""), "{aggregate}");
    assert!(submit.contains("--dependency=afterany:"), "{submit}");

    // A cell that stopped with a checkpoint (exit 3) requeues its own task.
    let o = run_task(&script, &fakes, &[("FAKE_EXIT", "3")]).wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(3));
    assert_eq!(std::fs::read_to_string(record.join("scontrol")).unwrap(), "requeue 77_5\n");
    let args = std::fs::read_to_string(record.join("args")).unwrap();
    let args: Vec<&str> = args.lines().collect();
    assert!(args.contains(&out.display().to_string().as_str()) && args.ends_with(&["--cell", "5"]), "the path with a space is one argument: {args:?}");
    // A finished or failed cell does not.
    for code in ["0", "1"] {
        std::fs::remove_file(record.join("scontrol")).unwrap_or(());
        let o = run_task(&script, &fakes, &[("FAKE_EXIT", code)]).wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code.parse().unwrap()));
        assert!(!record.join("scontrol").exists(), "exit {code}: no requeue");
    }
    // SIGTERM to the batch shell (--signal=B:TERM, scancel --batch) reaches the cell.
    let child = run_task(&script, &fakes, &[("FAKE_MODE", "wait")]);
    let t0 = Instant::now();
    std::fs::remove_file(record.join("scontrol")).unwrap_or(());
    while !record.join("started").exists() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(std::fs::read_to_string(record.join("scontrol")).unwrap(), "requeue 77_5\n");
}

#[test]
fn paths_that_would_break_a_script_and_a_missing_exe_are_refused_before_writing() {
    let d = tmp("slurm-refusals");
    let script = d.join("s.sbatch");
    let cases: [(PathBuf, Vec<String>, &str); 3] = [
        (d.join("a\nb"), vec![], "holds a line break"),
        (d.join("out"), vec!["--exe".into(), "/no/such/encircle".into()], "--exe /no/such/encircle: no such file"),
        (d.join("out"), vec!["--sbatch=--comment=x\n#SBATCH --array=0-99".into()], "holds a line break"),
    ];
    for (out, extra, why) in cases {
        let o = bin().args(["study", "--allow-dirty"]).arg(smoke()).arg("--out").arg(&out).arg("--emit-slurm").arg(&script).args(&extra).output().unwrap();
        assert!(!o.status.success() && stderr(&o).contains(why), "{why}: {}", stderr(&o));
        assert!(!script.exists(), "{why}: nothing written");
    }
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
