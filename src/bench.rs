//! `encircle bench`: the DDPG update's throughput per robot count and
//! kernel path ([`crate::rl::bench`]) beside the environment stepped alone
//! ([`crate::experiment::throughput`]), and the dense kernels of one update,
//! as markdown tables (the command prints them; the README quotes them).

use crate::spec::Spec;
use std::fmt::Write as _;

/// `writeln!` into a `String`, which cannot fail.
macro_rules! row {
    ($out:expr) => {
        let _ = writeln!($out);
    };
    ($out:expr, $($arg:tt)*) => {
        let _ = writeln!($out, $($arg)*);
    };
}

/// `encircle bench`'s tables, in markdown: per robot count and kernel
/// path, env-steps/s with every learner updating, updates/s, GFLOP/s and
/// the share of the no-FMA peak, beside the environment alone; then the
/// dense kernels of one update. `baseline` adds the SSE2 rows each ratio
/// is taken against.
pub fn tables(robots: Option<usize>, batch: usize, threads: usize, seconds: f64, ghz: f64, baseline: bool) -> String {
    use crate::nn::KernelPath;
    let obs_dim = crate::formation::robot_obs_dim(4);
    let counts = robots.map(|n| vec![n]).unwrap_or_else(|| vec![3, 4, 5, 8, 16]);
    let cores = threads.min(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)) as f64;
    let mut out = String::new();
    let widest = KernelPath::current();
    let mut paths = vec![widest];
    if baseline && widest != KernelPath::Sse2 {
        paths.insert(0, KernelPath::Sse2);
    }
    row!(out, "learners: obs {obs_dim} -> 64 -> 64 -> 64 -> 2 (actor), critic (obs + action) -> 64 -> 64 -> 64 -> 1, batch {batch}, {threads} threads");
    row!(out, "peak = {ghz} GHz x flops/cycle without FMA x {cores} cores; the sse2 rows are the baseline build of the same kernels");
    row!(out, "env alone: the default spec's task with that many robots, random actions, one core (crate::experiment::throughput)");
    row!(out, "| robots | kernels | env-steps/s | updates/s per learner | GFLOP/s | share of no-FMA peak | vs sse2 | env alone, env-steps/s |");
    row!(out, "|---|---|---|---|---|---|---|---|");
    for n in counts {
        let mut task = Spec::default();
        task.world.robots = n;
        let alone = crate::experiment::throughput::env_steps_per_sec(&task, seconds.min(1.0)).map(|r| format!("{r:.0}")).unwrap_or_else(|| "spawn fails".into());
        let mut base = None;
        for &path in &paths {
            KernelPath::force(path);
            let r = crate::rl::bench::bench_updates(n, obs_dim, 2, 0, batch, threads, seconds);
            let peak = ghz * path.flops_per_cycle() * cores;
            let sps = r.env_steps_per_sec;
            let ratio = base.map(|b: f64| format!("{:.2}x", sps / b)).unwrap_or_else(|| if path == KernelPath::Sse2 { "1.00x".into() } else { "-".into() });
            if path == KernelPath::Sse2 {
                base = Some(sps);
            }
            row!(
                out,
                "| {n} | {} | {sps:.0} | {:.0} | {:.1} | {:.0} % of {peak:.0} | {ratio} | {alone} |",
                path.name(),
                r.updates_per_sec_per_learner,
                r.gflops,
                100.0 * r.gflops / peak
            );
        }
    }
    KernelPath::force(widest);
    out.push_str(&kernel_breakdown(obs_dim, batch, seconds, ghz, widest));
    out
}

/// The dense kernels of one update, each timed alone on one core: the share
/// of the core's no-FMA peak *inside* the kernels, next to the whole-update
/// share of the table above.
fn kernel_breakdown(obs_dim: usize, batch: usize, seconds: f64, ghz: f64, path: crate::nn::KernelPath) -> String {
    let mut out = String::new();
    let rows = crate::rl::bench::kernel_table(obs_dim, 2, 0, batch, (seconds / 2.0).max(0.05));
    let peak = ghz * path.flops_per_cycle();
    row!(out);
    row!(out, "dense kernels of one update ({} path, 1 learner, each call timed alone on one core; peak {peak:.1} GFLOP/s):", path.name());
    row!(out, "| rows x cols x k | left operand | start, store | calls per update | µs per call | GFLOP/s | share of peak |");
    row!(out, "|---|---|---|---|---|---|---|");
    let (mut micros, mut flops) = (0.0, 0.0);
    for r in &rows {
        let s = r.shape;
        let g = r.flops() / r.micros * 1e-3;
        let store = if s.init { format!("bias, {}", s.epilogue) } else { s.epilogue.to_string() };
        row!(
            out,
            "| {} x {} x {} | {:?} | {store} | {} | {:.2} | {g:.1} | {:.0} % |",
            s.rows, s.cols, s.kdim, s.a_layout, r.calls, r.micros, 100.0 * g / peak
        );
        micros += r.calls as f64 * r.micros;
        flops += r.calls as f64 * r.flops();
    }
    let g = flops / micros * 1e-3;
    row!(out, "| all kernels | | | {} | {micros:.1} per update | {g:.1} | {:.0} % |", rows.iter().map(|r| r.calls).sum::<usize>(), 100.0 * g / peak);
    out
}
