//! Stop requests: SIGINT (Ctrl-C), SIGTERM (`kill`, `scancel`), SIGHUP (a
//! closed session) and SIGUSR1 (the time-limit warning of a Slurm array
//! task, `#SBATCH --signal=B:USR1@S`) ask the running command to stop at
//! its next safe point instead of killing it: training checkpoints after
//! the current episode, an evaluation drops its unfinished outputs, and
//! either exits 3 so that the same command continues. `main` installs the
//! handler before anything else runs, so a signal during start-up, between
//! stages or in an evaluation-only stage is a request too, never a death.
//! What a request means for the job (requeued or ended) is the batch
//! script's business, not encircle's: every request is the same here.
//! Commands without such a point (see [`restore_default`]) die of the
//! signal as before, once their arguments are parsed.

use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received (0: none yet).
static REQUESTED: AtomicI32 = AtomicI32::new(0);

/// The signals that ask a command to stop.
pub const SIGNALS: [libc::c_int; 4] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGUSR1];

extern "C" fn on_signal(sig: libc::c_int) {
    // Async-signal-safe: one atomic operation.
    let _ = REQUESTED.compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst);
}

/// Installs the handler for [`SIGNALS`] (again is harmless). System calls
/// interrupted by a signal restart (`SA_RESTART`).
pub fn install() {
    for sig in SIGNALS {
        // SAFETY: a zeroed sigaction with a handler that only stores to an
        // atomic, installed for a catchable signal.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst) != 0
}

/// The signal that requested the stop, if any.
pub fn signal() -> Option<i32> {
    Some(REQUESTED.load(Ordering::SeqCst)).filter(|&s| s != 0)
}

/// For a command with no point to stop at cleanly (a report, a plot, a
/// benchmark: each writes its outputs whole or not at all, so a kill loses
/// nothing): the signals end it again as by default, and one that came
/// during start-up ends it now.
pub fn restore_default() {
    for sig in SIGNALS {
        // SAFETY: signal(2) with SIG_DFL for a catchable signal.
        unsafe { libc::signal(sig, libc::SIG_DFL) };
    }
    if let Some(sig) = signal() {
        // SAFETY: raise(3) of a signal whose action is now the default.
        unsafe { libc::raise(sig) };
    }
}
