//! The study as a Slurm job array on a real single-node Slurm (Debian's
//! slurm-wlm 22.05, no munge: `tests/slurm/single-node.conf.template`),
//! started here as root and stopped by PID when the test ends:
//! - the emitted scripts run the smoke study's 8 cells as an array and the
//!   aggregate as a dependent job, and the aggregate is byte-identical to
//!   the one `--jobs 2` writes on this machine;
//! - a running task sent SIGTERM (`scancel --batch --signal=TERM`, as a preempting
//!   scheduler does) checkpoints and exits 3; requeued (`scontrol requeue`),
//!   it resumes, and the cell is byte-identical to an uninterrupted one.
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
    let out = d.join("array");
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
    let pre = d.join("preempted");
    let script = d.join("long.sbatch");
    emit(&long, &pre, &script, &[]);
    let o = cluster.cmd("sbatch").args(["--parsable"]).arg(&script).output().unwrap();
    assert!(o.status.success(), "sbatch: {}", stderr(&o));
    let job = format!("{}_0", String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap());
    let log = pre.join("cells/sim1_priority-printed-s4/episodes.csv.partial");
    cluster.wait_until(Duration::from_secs(120), "the task to log a few episodes", || std::fs::metadata(&log).ok().filter(|m| m.len() >= 2_000).map(|_| ()));
    let o = cluster.cmd("scancel").args(["--batch", "--signal=TERM", &job]).output().unwrap();
    assert!(o.status.success(), "scancel: {}", stderr(&o));
    cluster.wait_until(Duration::from_secs(60), "the signalled task to stop", || (!["RUNNING", "PENDING", "COMPLETING"].contains(&cluster.job_state(&job).as_str())).then_some(()));
    assert!(pre.join("cells/sim1_priority-printed-s4/checkpoints/latest.ckpt").is_file(), "the task checkpointed on SIGTERM (state {})", cluster.job_state(&job));
    let o = cluster.cmd("scontrol").args(["requeue", &job]).output().unwrap();
    assert!(o.status.success(), "scontrol requeue: {}", stderr(&o));
    // Slurm holds a requeued job for a while (BeginTime); release it now.
    let o = cluster.cmd("scontrol").args(["update", &format!("JobId={job}"), "StartTime=now"]).output().unwrap();
    assert!(o.status.success(), "scontrol update StartTime=now: {}", stderr(&o));
    cluster.wait_idle(Duration::from_secs(300));
    let logs = std::fs::read_dir(pre.join("logs")).unwrap().flatten().map(|e| std::fs::read_to_string(e.path()).unwrap_or_default()).collect::<String>();
    assert!(logs.contains("interrupted after episode") && logs.contains("resumed and finished"), "task logs:\n{logs}");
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
    let exec: Vec<&str> = p.lines().filter(|l| l.starts_with("exec ")).collect();
    assert!(exec.len() == 1 && exec[0].contains(" --paper-scale --out ") && exec[0].contains("--cell"), "{p}");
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
