//! Running every cell of a study on this machine, `jobs` at a time. Each cell
//! is a child process (`encircle study STUDY --out DIR --cell K`, one
//! thread), so cells share nothing but the disk, and its output goes to
//! `DIR/logs/<cell>.log`. The parent prints one line per finished cell with
//! an overall ETA.
//!
//! The parent owns its children: SIGINT, SIGTERM or SIGHUP to it is passed
//! on to every running cell (each checkpoints and exits 3), no new cell
//! starts, and once all have stopped the parent exits 3; if the parent is
//! killed outright, the kernel sends each child SIGTERM
//! (`PR_SET_PDEATHSIG`), so no cell trains on unwatched. One parent per
//! study directory: a second one is refused by the study's lock.

use super::cell::{cell_state, study_command_line, CellState};
use super::plan::{Cell, EvalPlan};
use crate::experiment::{clock, Interrupted};
use super::error::{Result, StudyError};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A study stopped by a signal after every running cell wrote its
/// checkpoint; the same command resumes it (exit status 3, like a cell's).
#[derive(Debug, thiserror::Error)]
#[error("study interrupted: {} cells stopped with a checkpoint ({}); run the same command again to resume them: {resume}", cells.len(), cells.join(", "))]
pub struct StudyInterrupted {
    pub cells: Vec<String>,
    pub resume: String,
}

/// A progress line on stderr: a closed or full stderr loses the line and
/// stops nothing (`eprintln!` would panic the parent mid-study).
macro_rules! note {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// How a child process ended, in a person's words: `exit 1`, or `killed by
/// signal 9 (SIGKILL)`.
pub fn exit_description(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit {code}"),
        (None, Some(sig)) => match signal_name(sig) {
            Some(name) => format!("killed by signal {sig} ({name})"),
            None => format!("killed by signal {sig}"),
        },
        (None, None) => format!("ended with wait status {}", status.into_raw()),
    }
}

/// The usual name of signal `sig`, for the common ones.
fn signal_name(sig: i32) -> Option<&'static str> {
    Some(match sig {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => return None,
    })
}

/// Sends SIGTERM to every running cell: each checkpoints after its
/// current episode and exits 3.
fn forward_stop(running: &[Running]) {
    for r in running {
        // SAFETY: kill(2) with a pid this process spawned and has not reaped.
        unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGTERM) };
    }
}

/// A child cell's command, set to receive SIGTERM when this process dies.
fn cell_command(exe: &Path) -> Command {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(exe);
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec only async-signal-safe calls (prctl,
    // getppid) run, and nothing is allocated.
    unsafe { c.pre_exec(move || die_with_parent(parent)) };
    c
}

/// In the child, before exec: the kernel sends it SIGTERM when the parent
/// dies; a parent already gone (died before this line) stops it at once.
fn die_with_parent(parent: libc::pid_t) -> std::io::Result<()> {
    // SAFETY: plain system calls on the calling process.
    if unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    if unsafe { libc::getppid() } != parent {
        // No message: building one would allocate between fork and exec.
        return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
    }
    Ok(())
}

struct Running {
    cell: usize,
    child: Child,
    started: Instant,
}

/// Runs every cell of the study at `study` (already expanded into `cells`)
/// into `out`, `jobs` child processes at a time (at most one per cell still
/// to run, said on stderr when `jobs` is more); fails after all cells
/// have run if any failed, naming them and their logs.
/// Cells already finished (by the state of their directories) are reported
/// and not started again.
pub fn run_all(study: &Path, cells: &[Cell], out: &Path, plan: &EvalPlan, jobs: usize, paper_scale: bool, allow_dirty: bool) -> Result<()> {
    let exe = std::env::current_exe().map_err(|source| StudyError::NoExecutable { what: " to run cells", source })?;
    let _lock = crate::experiment::lock::lock_study(out, "encircle study --jobs")?;
    crate::stop::install();
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(StudyError::io("create", &logs))?;
    let start = Instant::now();
    let (mut queue, mut finished, mut elsewhere) = (std::collections::VecDeque::new(), Vec::new(), Vec::new());
    for c in cells {
        if cell_state(c, out, plan)? == CellState::Finished {
            finished.push(c);
        } else if c.trained_here() {
            queue.push_back(c.index);
        } else {
            elsewhere.push(c);
        }
    }
    let (jobs, capped) = cap_jobs(jobs, queue.len());
    if let Some(note) = capped {
        note!("{note}");
    }
    let (mut done, mut ran_seconds, mut ran) = (0usize, 0.0f64, 0usize);
    note!("study {}: {} cells, {jobs} at a time, one thread each; logs in {}", study.display(), cells.len(), logs.display());
    for c in finished {
        done += 1;
        note!("[{done}/{}] cell {} {}: already finished", cells.len(), c.index, c.name);
    }
    for c in elsewhere {
        done += 1;
        note!("[{done}/{}] cell {} {}: trained outside encircle ({}), not evaluated yet: not run here", cells.len(), c.index, c.name, c.trained_by.as_deref().unwrap_or_default());
    }
    let mut running: Vec<Running> = Vec::new();
    let (mut failed, mut stopped, mut forwarded) = (Vec::new(), Vec::new(), false);
    while !queue.is_empty() || !running.is_empty() {
        if crate::stop::requested() && !forwarded {
            note!("stopping: every running cell writes a checkpoint and exits; no new cell starts");
            forward_stop(&running);
            queue.clear();
            forwarded = true;
        }
        while running.len() < jobs
            && let Some(k) = queue.pop_front()
        {
            let log = std::fs::File::create(logs.join(format!("{}.log", cells[k].name))).map_err(|source| StudyError::Child { action: "create the log of", cell: k, source })?;
            let child = cell_command(&exe)
                .arg("study")
                .arg(study)
                .arg("--out")
                .arg(out)
                .args(["--cell", &k.to_string()])
                .args(paper_scale.then_some("--paper-scale"))
                .args(allow_dirty.then_some("--allow-dirty"))
                .stdin(Stdio::null())
                .stdout(log.try_clone().map_err(|source| StudyError::Child { action: "create the log of", cell: k, source })?)
                .stderr(log)
                .spawn()
                .map_err(|source| StudyError::Child { action: "start", cell: k, source })?;
            running.push(Running { cell: k, child, started: Instant::now() });
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut i = 0;
        while i < running.len() {
            let cell = running[i].cell;
            let Some(status) = running[i].child.try_wait().map_err(|source| StudyError::Child { action: "wait for", cell, source })? else {
                i += 1;
                continue;
            };
            let r = running.swap_remove(i);
            let c = &cells[r.cell];
            let secs = r.started.elapsed().as_secs_f64();
            done += 1;
            let log = logs.join(format!("{}.log", c.name));
            ran += 1;
            ran_seconds += secs;
            let left = cells.len() - done;
            // Cells still to run take, on average, what the cells run so far took.
            let eta = if ran > 0 { ran_seconds / ran as f64 * left as f64 / jobs as f64 } else { 0.0 };
            let what = if status.code() == Some(Interrupted::EXIT_CODE) {
                stopped.push(format!("cell {} ({})", c.index, c.name));
                "interrupted, checkpoint written".to_string()
            } else if !status.success() {
                failed.push(format!("cell {} ({}): {}, see {}", c.index, c.name, exit_description(status), log.display()));
                "FAILED".to_string()
            } else {
                format!("done in {}", clock(secs))
            };
            note!("[{done}/{}] cell {} {}: {what}; elapsed {}, ETA {}", cells.len(), c.index, c.name, clock(start.elapsed().as_secs_f64()), clock(eta));
        }
    }
    if !failed.is_empty() {
        return Err(StudyError::CellsFailed { failed, cells: cells.len() });
    }
    if !stopped.is_empty() || forwarded {
        let resume = study_command_line(study, out, paper_scale, allow_dirty, &format!("--jobs {jobs}"));
        return Err(StudyInterrupted { cells: stopped, resume }.into());
    }
    Ok(())
}

/// `--jobs` capped at the number of cells still to run (at least 1), with
/// a note for stderr when it was capped.
fn cap_jobs(jobs: usize, to_run: usize) -> (usize, Option<String>) {
    let jobs = jobs.max(1);
    if to_run > 0 && jobs > to_run {
        (to_run, Some(format!("--jobs {jobs} capped at {to_run}, the cells to run")))
    } else {
        (jobs, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jobs_are_capped_at_the_cells_to_run() {
        assert_eq!(cap_jobs(1000, 8), (8, Some("--jobs 1000 capped at 8, the cells to run".to_string())));
        assert_eq!(cap_jobs(8, 8), (8, None));
        assert_eq!(cap_jobs(2, 8), (2, None));
        assert_eq!(cap_jobs(4, 0), (4, None), "nothing to run: nothing to cap");
    }

    #[test]
    fn a_failed_cell_is_described_by_its_exit_code_or_its_signal() {
        use std::os::unix::process::ExitStatusExt;
        use std::process::ExitStatus;
        // Wait statuses as waitpid(2) gives them: code << 8, or the signal.
        assert_eq!(exit_description(ExitStatus::from_raw(1 << 8)), "exit 1");
        assert_eq!(exit_description(ExitStatus::from_raw(101 << 8)), "exit 101");
        assert_eq!(exit_description(ExitStatus::from_raw(libc::SIGKILL)), "killed by signal 9 (SIGKILL)");
        assert_eq!(exit_description(ExitStatus::from_raw(libc::SIGUSR1)), format!("killed by signal {}", libc::SIGUSR1));
    }
}

