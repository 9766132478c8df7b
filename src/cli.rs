//! Command-line interface. Exit codes are decided here: 0 success (warnings
//! included), 1 a run failed, 2 the spec or the arguments are invalid.

use crate::check::feasibility;
use crate::experiment::run_baseline;
use crate::spec::{load_file, to_ron_string, Spec, SpecError, TargetMotion};
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "encircle", version, about = "Deterministic reproduction harness for multi-robot target encirclement with DDPG")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Validate a spec, print it with every default filled in, and report
    /// whether its objectives are feasible under its own dynamics.
    ///
    /// Example: encircle check reproductions/sim1_priority.ron
    Check {
        /// The RON spec file.
        spec: PathBuf,
    },
    /// Run the classical distributed controller on seeded episodes and write
    /// OUT/steps.csv and OUT/episodes.csv.
    ///
    /// Example: encircle baseline reproductions/sim2_moving.ron --out runs/base --path circle --episodes 5
    Baseline {
        /// The RON spec file.
        spec: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Number of episodes (default: the spec's eval.episodes).
        #[arg(long)]
        episodes: Option<usize>,
        /// Name of an eval path of the spec (default: the training motion).
        #[arg(long)]
        path: Option<String>,
    },
    /// Train the DDPG learners of a spec; writes OUT/spec.ron (resolved),
    /// OUT/episodes.csv (per episode and learner), OUT/policies/ and
    /// OUT/manifest.json. A checkpoint is written every
    /// episode.checkpoint_every episodes and on Ctrl-C; --resume OUT
    /// continues an interrupted run with byte-identical results.
    ///
    /// Example: encircle train reproductions/sim1_priority.ron --out runs/s1 --episodes 200 --threads 2
    ///
    /// Example: encircle train --resume runs/s1
    Train {
        /// The RON spec file.
        #[arg(required_unless_present = "resume")]
        spec: Option<PathBuf>,
        /// Output directory (created if missing; refused if it holds a run).
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Number of episodes (default: the spec's episode.episodes).
        #[arg(long, conflicts_with = "resume")]
        episodes: Option<usize>,
        /// Threads for the learner updates (results do not depend on it).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Override the replay warm-up (transitions before updates start).
        #[arg(long, conflicts_with = "resume")]
        warmup: Option<usize>,
        /// Continue the interrupted run in this directory from its latest
        /// checkpoint (its spec.ron is the spec).
        #[arg(long, value_name = "RUN", conflicts_with_all = ["spec", "out", "force"])]
        resume: Option<PathBuf>,
        /// Delete an existing run in OUT and start over.
        #[arg(long)]
        force: bool,
    },
    /// Run a trained run's policies, the baseline and a do-nothing policy on
    /// the same seeded evaluation episodes; writes RUN/eval_<path>.csv and .md.
    ///
    /// Example: encircle eval results/sim2_moving --path figure_eight --episodes 20
    Eval {
        /// A run directory written by `encircle train`.
        run: PathBuf,
        /// Name of an eval path of the spec (default: the training motion).
        #[arg(long)]
        path: Option<String>,
        /// Number of episodes (default: the spec's eval.episodes).
        #[arg(long)]
        episodes: Option<usize>,
    },
    /// Write an animated GIF of seeded evaluation episode K of a run's
    /// learned policies: exactly the episode `encircle eval` scores. Each
    /// frame shows the arena, obstacles, the target and its velocity, the
    /// robots with fading trails, the rho* ring, contacts within safe radii
    /// in red, and t, mean errors, contacts so far and enclosure.
    ///
    /// Example: encircle replay results/sim2_moving --path figure_eight --episode 0 --with-baseline
    Replay {
        /// A run directory written by `encircle train`.
        run: PathBuf,
        /// Name of an eval path of the spec (default: the training motion).
        #[arg(long)]
        path: Option<String>,
        /// Evaluation episode index, 0 to eval.episodes - 1.
        #[arg(long, default_value_t = 0)]
        episode: usize,
        /// Output file (default: RUN/replay_<path>_<K>.gif).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Frames per second (default: real time, 1 / (stride x world.dt)).
        #[arg(long)]
        fps: Option<f64>,
        /// Steps per frame (trails and contacts still use every step).
        #[arg(long, default_value_t = 1)]
        stride: usize,
        /// Draw the classical controller on the same episode beside the learned one.
        #[arg(long)]
        with_baseline: bool,
    },
    /// Measure learner update throughput on random data: env-steps/s (one
    /// DDPG update of every learner per step), updates/s per learner, GFLOP/s
    /// in the update and its share of the fp32 no-FMA peak. Without --robots,
    /// rows for 3, 4, 5 robots and a scaling row up to 16.
    ///
    /// Example: encircle bench --robots 4 --batch 64 --threads 2 --seconds 5
    Bench {
        /// Number of learners (default: 3, 4, 5, 8, 16).
        #[arg(long)]
        robots: Option<usize>,
        /// Minibatch size.
        #[arg(long, default_value_t = 64)]
        batch: usize,
        /// Threads for the updates.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Timed seconds per row.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Core clock in GHz for the peak column: peak = clock x flops per
        /// cycle without FMA (16 for SSE2, 32 for AVX2 and AVX-512) x threads.
        #[arg(long, default_value_t = 2.6)]
        ghz: f64,
        /// Skip the SSE2 baseline rows.
        #[arg(long)]
        no_baseline: bool,
    },
    /// Regenerate the figures of training runs from their CSV files alone:
    /// RUN/training.png for each run (robot 1, Figs. 7, 8, 10, 13), and with
    /// --compare a figure overlaying all runs on the same axes.
    ///
    /// Example: encircle plot results/sim1_no_priority results/sim1_priority --compare results/sim1_comparison.png
    Plot {
        /// Run directories written by `encircle train`.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Also write one figure with every run overlaid.
        #[arg(long)]
        compare: Option<PathBuf>,
    },
}

/// A failure with its exit code.
pub struct Failure {
    pub code: i32,
    pub error: anyhow::Error,
}

impl From<SpecError> for Failure {
    fn from(e: SpecError) -> Self {
        Failure { code: 2, error: e.into() }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure { code: 1, error: e }
    }
}

pub fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Check { spec } => check(&spec),
        Command::Baseline { spec, out, episodes, path } => baseline(&spec, &out, episodes, path.as_deref()),
        Command::Train { spec, out, episodes, threads, warmup, resume, force } => match resume {
            Some(run) => train(&run.join("spec.ron"), &run, None, threads, None, true, false),
            None => {
                let (spec, out) = (spec.expect("clap requires SPEC"), out.expect("clap requires --out"));
                train(&spec, &out, episodes, threads, warmup, false, force)
            }
        },
        Command::Plot { runs, compare } => plot(&runs, compare.as_deref()),
        Command::Eval { run, path, episodes } => eval(&run, path.as_deref(), episodes),
        Command::Replay { run, path, episode, out, fps, stride, with_baseline } => {
            replay(&run, path.as_deref(), &crate::plot::ReplayOptions { episode, out, fps, stride, with_baseline })
        }
        Command::Bench { robots, batch, threads, seconds, ghz, no_baseline } => {
            bench(robots, batch, threads, seconds, ghz, !no_baseline);
            Ok(())
        }
    }
}

fn eval(run: &Path, path: Option<&str>, episodes: Option<usize>) -> Result<(), Failure> {
    let spec_file = run.join("spec.ron");
    let spec = load_file(&spec_file)?;
    let motion = resolve_path(&spec, &spec_file, path)?;
    let label = path.unwrap_or("train");
    let rows = crate::experiment::evaluate(run, &spec, motion, label, episodes.unwrap_or(spec.eval.episodes))?;
    for r in &rows {
        println!(
            "{:<10} |e_rho| {:.4} m  |e_phi| {:.4} rad  |e_omega| {:.4} rad/s  success {:.0}%  enclosed {:.0}%  collisions/episode {:.2}  min separation {:.4} m",
            r.driver.name(), r.abs_e_rho, r.abs_e_phi, r.abs_e_omega, 100.0 * r.success_rate, 100.0 * r.enclosure_rate, r.collisions_per_episode, r.min_separation
        );
    }
    println!("wrote {}", run.join(format!("eval_{label}.md")).display());
    Ok(())
}

/// `encircle replay`: arguments the run cannot honour exit with code 2.
fn replay(run: &Path, path: Option<&str>, opts: &crate::plot::ReplayOptions) -> Result<(), Failure> {
    let code = |e: anyhow::Error| Failure { code: if e.is::<crate::plot::BadArgument>() { 2 } else { 1 }, error: e };
    crate::plot::check_run_dir(run).map_err(code)?;
    let spec_file = run.join("spec.ron");
    let spec = load_file(&spec_file)?;
    let motion = resolve_path(&spec, &spec_file, path)?;
    let r = crate::plot::replay(run, &spec, motion, path.unwrap_or("train"), opts).map_err(code)?;
    for e in &r.episodes {
        let last = e.steps.last().expect("an episode has its reset state");
        let by_robot: Vec<String> = e.summary.robots.iter().map(|r| r.collisions.to_string()).collect();
        println!(
            "{:<8} episode {}: {} steps, final mean |e_rho| {:.4} m  |e_phi| {:.4} rad  |e_omega| {:.4} rad/s  contacts {} (robots 1..n: {})  enclosed {}",
            e.driver.name(), e.episode, e.summary.steps, last.mean_abs_e_rho, last.mean_abs_e_phi, last.mean_abs_e_omega, last.contacts_so_far, by_robot.join(" "), if e.summary.enclosed { "yes" } else { "no" }
        );
    }
    println!("wrote {} ({} frames of {}x{} px at {} ms, {} bytes)", r.out.display(), r.frames, r.size.0, r.size.1, 10 * r.delay_cs as u32, r.bytes);
    Ok(())
}

fn bench(robots: Option<usize>, batch: usize, threads: usize, seconds: f64, ghz: f64, baseline: bool) {
    use crate::nn::KernelPath;
    let obs_dim = crate::formation::robot_obs_dim(4);
    let counts = robots.map(|n| vec![n]).unwrap_or_else(|| vec![3, 4, 5, 8, 16]);
    let cores = threads.min(std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)) as f64;
    let widest = KernelPath::current();
    let mut paths = vec![widest];
    if baseline && widest != KernelPath::Sse2 {
        paths.insert(0, KernelPath::Sse2);
    }
    println!("learners: obs {obs_dim} -> 64 -> 64 -> 64 -> 2 (actor), critic (obs + action) -> 64 -> 64 -> 64 -> 1, batch {batch}, {threads} threads");
    println!("peak = {ghz} GHz x flops/cycle without FMA x {cores} cores; the sse2 rows are the baseline build of the same kernels");
    println!("| robots | kernels | env-steps/s | updates/s per learner | GFLOP/s | share of no-FMA peak | vs sse2 |");
    println!("|---|---|---|---|---|---|---|");
    for n in counts {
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
            println!(
                "| {n} | {} | {sps:.0} | {:.0} | {:.1} | {:.0} % of {peak:.0} | {ratio} |",
                path.name(),
                r.updates_per_sec_per_learner,
                r.gflops,
                100.0 * r.gflops / peak
            );
        }
    }
    KernelPath::force(widest);
    kernel_breakdown(obs_dim, batch, seconds, ghz, widest);
}

/// The dense kernels of one update, each timed alone on one core: the share
/// of the core's no-FMA peak *inside* the kernels, next to the whole-update
/// share of the table above.
fn kernel_breakdown(obs_dim: usize, batch: usize, seconds: f64, ghz: f64, path: crate::nn::KernelPath) {
    let rows = crate::rl::bench::kernel_table(obs_dim, 2, 0, batch, (seconds / 2.0).max(0.05));
    let peak = ghz * path.flops_per_cycle();
    println!();
    println!("dense kernels of one update ({} path, 1 learner, each call timed alone on one core; peak {peak:.1} GFLOP/s):", path.name());
    println!("| rows x cols x k | left operand | start, store | calls per update | µs per call | GFLOP/s | share of peak |");
    println!("|---|---|---|---|---|---|---|");
    let (mut micros, mut flops) = (0.0, 0.0);
    for r in &rows {
        let s = r.shape;
        let g = r.flops() / r.micros * 1e-3;
        let store = if s.init { format!("bias, {}", s.epilogue) } else { s.epilogue.to_string() };
        println!(
            "| {} x {} x {} | {:?} | {store} | {} | {:.2} | {g:.1} | {:.0} % |",
            s.rows, s.cols, s.kdim, s.a_layout, r.calls, r.micros, 100.0 * g / peak
        );
        micros += r.calls as f64 * r.micros;
        flops += r.calls as f64 * r.flops();
    }
    let g = flops / micros * 1e-3;
    println!("| all kernels | | | {} | {micros:.1} per update | {g:.1} | {:.0} % |", rows.iter().map(|r| r.calls).sum::<usize>(), 100.0 * g / peak);
}

/// For every `trajectory_<label>.csv` of the run: the snapshot sequence
/// (`snapshots_<label>.png`) and whole paths (`paths_<label>.png`).
fn plot_scenes(run: &Path, name: &str) -> Result<(), Failure> {
    let spec = load_file(&run.join("spec.ron"))?;
    let g = crate::plot::SceneGeometry { half: spec.world.arena_size / 2.0, rho_star: spec.formation.rho_star };
    let mut labels: Vec<String> = std::fs::read_dir(run)
        .map_err(|e| anyhow::anyhow!("cannot list {}: {e}", run.display()))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            f.strip_prefix("trajectory_").and_then(|l| l.strip_suffix(".csv")).map(str::to_string)
        })
        .collect();
    labels.sort();
    for label in labels {
        let tracks = crate::plot::read_trajectory_csv(&run.join(format!("trajectory_{label}.csv")))?;
        let out = run.join(format!("snapshots_{label}.png"));
        crate::plot::plot_snapshots(&tracks, g, &format!("{name}: learned policies enclosing the target ({label} motion)"), &out)?;
        println!("wrote {}", out.display());
        let out = run.join(format!("paths_{label}.png"));
        crate::plot::plot_paths(&tracks, g, &format!("{name}: trajectories of robots and target ({label} motion)"), &out)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// The experiment name recorded in a run's resolved spec.
fn run_name(run: &Path) -> Result<String, Failure> {
    Ok(load_file(&run.join("spec.ron"))?.name)
}

fn plot(runs: &[PathBuf], compare: Option<&Path>) -> Result<(), Failure> {
    let mut series = Vec::new();
    for run in runs {
        let start = std::time::Instant::now();
        let name = run_name(run)?;
        let s = crate::plot::read_training_csv(&run.join("episodes.csv"), "0")?;
        let out = run.join("training.png");
        crate::plot::plot_training(&s, &format!("{name}: training errors, collisions and reward of robot 1"), &out)?;
        println!("wrote {}", out.display());
        plot_scenes(run, &name)?;
        let stage = crate::experiment::manifest::stage(start.elapsed().as_secs_f64(), 1, None);
        crate::experiment::manifest::record_stage(run, "plot", stage)?;
        series.push((name, s));
    }
    if let Some(out) = compare {
        let refs: Vec<(&str, &crate::plot::TrainingSeries)> = series.iter().map(|(n, s)| (n.as_str(), s)).collect();
        let names: Vec<&str> = refs.iter().map(|r| r.0).collect();
        crate::plot::plot_comparison(&refs, &format!("robot 1 in training: {}", names.join(" vs ")), out)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn train(path: &Path, out: &Path, episodes: Option<usize>, threads: usize, warmup: Option<usize>, resume: bool, force: bool) -> Result<(), Failure> {
    let mut spec = load_file(path)?;
    if let Some(w) = warmup {
        spec.learner.warmup = Some(w);
        crate::spec::validate(&spec).map_err(|e| SpecError::from(e).in_file(&format!("{} (with --warmup {w})", path.display())))?;
    }
    let opts = crate::experiment::TrainOptions { out: out.to_path_buf(), episodes, threads, progress: true, resume, force };
    let r = crate::experiment::train(&spec, &opts)?;
    let last = &r.last.robots[0];
    println!(
        "trained {} for {} episodes ({} env steps) in {:.1} s = {:.0} env-steps/s; last episode robot 0: |e_rho| {:.4} m, |e_phi| {:.4} rad, |e_omega| {:.4} rad/s, reward {:.1}; wrote {}",
        spec.name,
        r.episodes,
        r.env_steps,
        r.seconds,
        r.env_steps as f64 / r.seconds.max(1e-9),
        last.final_abs_e_rho,
        last.final_abs_e_phi,
        last.final_abs_e_omega,
        last.cumulative_reward,
        out.display()
    );
    Ok(())
}

fn check(path: &Path) -> Result<(), Failure> {
    let spec = load_file(path)?;
    print!("{}", to_ron_string(&spec));
    println!();
    println!("// feasibility of {}", path.display());
    let findings = feasibility(&spec);
    for f in &findings {
        println!("// {f}");
    }
    let warnings = findings.iter().filter(|f| !f.ok).count();
    println!("// {} checks, {} warnings", findings.len(), warnings);
    Ok(())
}

/// The target motion named by `--path`, or the training motion.
pub fn resolve_path<'a>(spec: &'a Spec, file: &Path, name: Option<&str>) -> Result<&'a TargetMotion, Failure> {
    match name {
        None => Ok(&spec.target_motion),
        Some(n) => spec.eval.paths.iter().find(|p| p.name == n).map(|p| &p.motion).ok_or_else(|| {
            let known: Vec<&str> = spec.eval.paths.iter().map(|p| p.name.as_str()).collect();
            Failure {
                code: 2,
                error: anyhow::anyhow!("{}: field `eval.paths`: no path named {n:?}; the spec has {known:?}", file.display()),
            }
        }),
    }
}

fn baseline(path: &Path, out: &Path, episodes: Option<usize>, name: Option<&str>) -> Result<(), Failure> {
    let spec = load_file(path)?;
    let motion = resolve_path(&spec, path, name)?;
    let episodes = episodes.unwrap_or(spec.eval.episodes);
    let summaries = run_baseline(&spec, motion, episodes, out)?;
    let n = summaries.len() as f64;
    let mean = |f: &dyn Fn(&crate::experiment::EpisodeSummary) -> f64| summaries.iter().map(f).sum::<f64>() / n;
    let per_robot = |f: fn(&crate::experiment::RobotSummary) -> f64| {
        move |s: &crate::experiment::EpisodeSummary| s.robots.iter().map(f).sum::<f64>() / s.robots.len() as f64
    };
    println!(
        "baseline {} over {} episodes: final |e_rho| {:.4} m, |e_phi| {:.4} rad, |e_omega| {:.4} rad/s, enclosed {:.0}%, collisions/episode {:.2}; wrote {}",
        spec.name,
        summaries.len(),
        mean(&per_robot(|r| r.final_abs_e_rho)),
        mean(&per_robot(|r| r.final_abs_e_phi)),
        mean(&per_robot(|r| r.final_abs_e_omega)),
        100.0 * mean(&|s| s.enclosed as u8 as f64),
        mean(&|s| s.robots.iter().map(|r| r.collisions as f64).sum::<f64>()),
        out.display()
    );
    Ok(())
}
