//! What every error of the library shares: the exit status it stands for,
//! and the one-line rendering of its chain of causes. The CLI turns an
//! error into an exit status through [`ExitCode`], never by downcasting
//! or by loading an input a second time to see whether it was bad.

use std::fmt;

/// A run or command failed (the default).
pub const FAILED: i32 = 1;
/// The input is invalid: a malformed spec, study or claims file, or
/// arguments the command cannot honour. Running it again will not help.
pub const BAD_INPUT: i32 = 2;
/// A signal stopped the run after a checkpoint: it resumes where it
/// stopped (a scheduler may requeue it).
pub const INTERRUPTED: i32 = 3;

/// The process exit status an error stands for.
pub trait ExitCode {
    /// [`FAILED`], [`BAD_INPUT`] or [`INTERRUPTED`].
    fn exit_code(&self) -> i32;
}

/// An error and its causes on one line, `outer: cause: root cause`, the
/// text the CLI prints (`{:#}` of its error chain). For messages that end
/// up in a file, such as a report's note on a failed measure.
pub struct Chain<'a>(pub &'a (dyn std::error::Error + 'static));

impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(c) = cause {
            write!(f, ": {c}")?;
            cause = c.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read {path}")]
    struct Read {
        path: String,
        source: std::io::Error,
    }

    #[test]
    fn a_chain_names_every_cause_once() {
        let e = Read { path: "a.csv".into(), source: std::io::Error::other("disk on fire") };
        assert_eq!(Chain(&e).to_string(), "cannot read a.csv: disk on fire");
    }
}
