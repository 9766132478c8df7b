//! The `encircle` command: [`cli`] parses the arguments and runs the
//! library's commands; only this binary uses `anyhow`, the library returns
//! typed errors.

mod cli;

use clap::Parser;
use std::io::Write;

fn main() {
    // First of all: a signal from here on (Ctrl-C, scancel, a Slurm
    // time-limit warning) asks the command to stop at its next safe point,
    // in whatever stage it arrives (see encircle::stop).
    encircle::stop::install();
    // Rust starts every program with SIGPIPE ignored, so a write to a pipe
    // whose reader has gone (`encircle study S --list | head -2`) fails
    // with EPIPE, and `println!` panics on it (exit 101, a panic message).
    // A command-line tool dies of SIGPIPE quietly instead, as Unix tools
    // do: the default action ends the process as soon as the reader has
    // closed, and the shell sees a death by signal, not a failure.
    // SAFETY: signal(2) with SIG_DFL, before any other thread exists.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli = cli::Cli::parse();
    if let Err(f) = cli::run(cli) {
        // A closed or full stderr must not turn the real exit code into a
        // panic's 101: the report is best effort, the code is not.
        let _ = writeln!(std::io::stderr(), "error: {:#}", f.error);
        std::process::exit(f.code);
    }
}
