//! Command-line interface. Exit codes: 0 success (warnings included), 1 a
//! run failed, 2 the spec, study or claims file or the arguments are
//! invalid, 3 training was interrupted by a signal (SIGINT, SIGTERM, SIGHUP)
//! after writing a checkpoint, so `train --resume` continues it. A library
//! error brings its own code ([`encircle::error::ExitCode`]); this file only
//! decides the codes of its own checks (usage errors).

use encircle::check::{feasibility, refusal, summary};
use encircle::experiment::run_baseline;
use encircle::error::ExitCode;
use encircle::spec::{load_file, load_file_with, to_ron_string, Override, Spec, TargetMotion};
use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "encircle", version, about = "Deterministic reproduction harness for multi-robot target encirclement with DDPG")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Field overrides applied to the resolved spec before its one validation.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SpecOverrides {
    /// Replace one field of the spec: a dotted path and a RON value, e.g.
    /// --set learner.batch_size=128 --set reward.rho_gate_scope=Episode
    /// (repeatable, applied in order).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// The seed every random stream derives from (same as --set seed=N).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Validate a spec, print it with every default filled in, and report
    /// whether its objectives are feasible under its own dynamics: warnings
    /// for objectives it cannot meet, exit code 2 for a spec no run can
    /// honour (more robots than fit on the rho* ring, a training length
    /// that overflows the step counter).
    ///
    /// Example: encircle check reproductions/sim1_priority.ron
    Check {
        /// The RON spec file.
        spec: PathBuf,
        #[command(flatten)]
        overrides: SpecOverrides,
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
        #[command(flatten)]
        overrides: SpecOverrides,
    },
    /// Train the DDPG learners of a spec; writes OUT/spec.ron (resolved),
    /// OUT/episodes.csv (per episode and learner), OUT/policies/ and
    /// OUT/manifest.json. A checkpoint is written every
    /// episode.checkpoint_every episodes and on Ctrl-C; --resume OUT
    /// continues an interrupted run with byte-identical results.
    ///
    /// Example: encircle train reproductions/sim1_priority.ron --out runs/s1 --episodes 200 --threads 2
    ///
    /// Example: encircle train reproductions/sim1_priority.ron --out runs/s1-seed7 --seed 7 --set reward.rho_gate_scope=Episode
    ///
    /// Example: encircle train --resume runs/s1
    Train {
        /// The RON spec file.
        #[arg(required_unless_present = "resume")]
        spec: Option<PathBuf>,
        /// Output directory (created if missing; refused if it holds a run).
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Number of episodes (same as --set episode.episodes=N).
        #[arg(long, conflicts_with = "resume")]
        episodes: Option<usize>,
        /// Threads for the learner updates (results do not depend on it).
        #[arg(long, default_value_t = 1, value_parser = at_least_one)]
        threads: usize,
        /// Replay warm-up, transitions before updates start (same as --set
        /// learner.warmup=Some(N)).
        #[arg(long, conflicts_with = "resume")]
        warmup: Option<usize>,
        #[command(flatten)]
        overrides: SpecOverrides,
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
        #[arg(long, default_value_t = 2, value_parser = at_least_one)]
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
    /// Many seeds and variants from one study file (see README, "Studies
    /// and clusters"): list its cells, run one, run them all here, write a
    /// Slurm job array for them, or aggregate their outputs.
    ///
    /// Example: encircle study reproductions/studies/smoke.ron --list
    ///
    /// Example: encircle study reproductions/studies/smoke.ron --out runs/smoke --jobs 2
    ///
    /// Example: encircle study reproductions/studies/smoke.ron --out runs/smoke --aggregate
    #[command(group(clap::ArgGroup::new("action").required(true).args(["list", "cell", "jobs", "aggregate", "emit_slurm"])))]
    Study {
        /// The RON study file.
        study: PathBuf,
        /// Print one line per cell: index, name, spec, variant, seed.
        #[arg(long)]
        list: bool,
        /// Study output directory (cells in OUT/cells/<name>/).
        #[arg(long, required_unless_present = "list")]
        out: Option<PathBuf>,
        /// Run cell K (skipped if finished, resumed if interrupted).
        #[arg(long, value_name = "K")]
        cell: Option<usize>,
        /// Run every cell here, J at a time, one thread each.
        #[arg(long, value_name = "J", value_parser = at_least_one)]
        jobs: Option<usize>,
        /// Merge the finished cells into OUT/aggregate/.
        #[arg(long)]
        aggregate: bool,
        /// Write a Slurm array script for the cells to FILE (and
        /// FILE.aggregate, FILE.submit).
        #[arg(long, value_name = "FILE")]
        emit_slurm: Option<PathBuf>,
        /// With --emit-slurm: at most K array tasks at once.
        #[arg(long, value_name = "K", requires = "emit_slurm", value_parser = at_least_one)]
        max_parallel: Option<usize>,
        /// With --emit-slurm: where run manifests give each experiment's
        /// env-steps/s for the time limit (default: results/ of the
        /// repository holding the study file, whatever the current
        /// directory; a DIR given is taken as given).
        #[arg(long, value_name = "DIR", requires = "emit_slurm")]
        rates_from: Option<PathBuf>,
        /// With --emit-slurm: an extra #SBATCH line of the array (repeatable), e.g. --sbatch=--partition=debug.
        #[arg(long, value_name = "OPTION", requires = "emit_slurm")]
        sbatch: Vec<String>,
        /// With --emit-slurm: an extra #SBATCH line of the aggregate job (repeatable).
        #[arg(long, value_name = "OPTION", requires = "emit_slurm")]
        sbatch_aggregate: Vec<String>,
        /// With --emit-slurm: the encircle binary the jobs run (default: this
        /// one); it must answer `--version` as encircle does, and be
        /// reachable under this path on the compute nodes.
        #[arg(long, value_name = "PATH", requires = "emit_slurm")]
        exe: Option<PathBuf>,
        /// With --emit-slurm: the array's time limit in one of Slurm's
        /// formats (minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS, e.g.
        /// 0-04:00:00) instead of the estimate from recorded rates.
        #[arg(long, value_name = "TIME", requires = "emit_slurm")]
        time: Option<String>,
        /// With --emit-slurm: seconds before the time limit Slurm signals a
        /// task to checkpoint and requeue itself: at most 65535, and less
        /// than the time limit.
        #[arg(long, value_name = "SECONDS", requires = "emit_slurm", default_value_t = encircle::study::DEFAULT_SIGNAL_BEFORE)]
        signal_before: u64,
        /// With --emit-slurm: the aggregate job also decides the claims of
        /// CLAIMS over the cells (`encircle report OUT --out OUT/report`).
        #[arg(long, value_name = "CLAIMS", requires = "emit_slurm", num_args = 0..=1, default_missing_value = "reproductions/claims.ron")]
        with_report: Option<PathBuf>,
        /// Ignore the study's `scale`: every cell trains as long as its spec
        /// says (the paper's 40,000-60,000 episodes), with the spec's warm-up
        /// and noise schedule. Use a separate --out directory.
        #[arg(long)]
        paper_scale: bool,
        /// Run cells (--cell, --jobs, --emit-slurm) with a binary built from
        /// a tree with uncommitted changes; refused without it, because
        /// such a cell cannot be re-run from the same code. The cells'
        /// manifests record the `-dirty` commit.
        #[arg(long)]
        allow_dirty: bool,
    },
    /// Decide the paper's claims (a claims file, default
    /// reproductions/claims.ron) over the seeds of a study: compacts every
    /// finished cell of STUDY_DIR into OUT/cells/, then writes OUT/REPORT.md
    /// (verdict table, sensitivity, per-seed values, contacts), verdicts.csv,
    /// summary.md (the README's table), compute.md and the figures. Cells
    /// already in OUT/cells/ are used as they are: `encircle report
    /// results/claims` regenerates the committed report from its cells.
    ///
    /// Example: encircle report runs/claims --out results/claims
    Report {
        /// The study's output directory (encircle study --out), or OUT itself.
        study_dir: PathBuf,
        /// The claims file.
        #[arg(long, default_value = "reproductions/claims.ron")]
        claims: PathBuf,
        /// Use this study file instead of the one the claims file names
        /// (e.g. reproductions/studies/claims_smoke.ron).
        #[arg(long, value_name = "FILE")]
        study: Option<PathBuf>,
        /// Where the report and the compact cells go.
        #[arg(long, default_value = "results/claims")]
        out: PathBuf,
        /// The cells ran with `encircle study --paper-scale`.
        #[arg(long)]
        paper_scale: bool,
        /// The output directory of the claims file's paper-scale study
        /// (`paper_scale.study`): its finished cells are compacted into
        /// `paper_scale.cells` before the report reads them.
        #[arg(long, value_name = "DIR")]
        paper_runs: Option<PathBuf>,
    },
    /// Count learner collapses over a study's cells (PAPER.md, "Learner
    /// collapse"): compacts every finished cell of STUDY_DIR into
    /// OUT/cells/ and writes OUT/COLLAPSE.md (rate per group with a Wilson
    /// 95 % interval, every collapsed robot with its onset and saturation)
    /// and OUT/collapse_cells.csv.
    ///
    /// Example: encircle collapse runs/remedies --study reproductions/studies/remedies.ron --out results/remedies
    Collapse {
        /// The study's output directory (encircle study --out), or OUT itself.
        study_dir: PathBuf,
        /// The study file.
        #[arg(long, value_name = "FILE")]
        study: PathBuf,
        /// Where the tables and the compact cells go.
        #[arg(long)]
        out: PathBuf,
        /// A robot has collapsed above this many |e_rho| thresholds.
        #[arg(long, default_value_t = 10.0)]
        factor: f64,
        /// over this final share of training.
        #[arg(long, default_value_t = 0.1)]
        window: f64,
    },
    /// Check a reproduced run against a committed one: every file listed in
    /// REFERENCE/manifest.json must be in RUN with the same sha256 (spec.ron
    /// may differ in bytes if it resolves to the same spec). Prints one
    /// VERIFIED or DIFFERS line per run; exit code 1 if any differs.
    ///
    /// Example: encircle verify runs/reproduce/sim1_priority --against results/sim1_priority
    Verify {
        /// Run directories to check.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// The committed run to compare with, or a directory holding one
        /// reference run per RUN under the same name (e.g. results).
        #[arg(long)]
        against: PathBuf,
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

impl Command {
    /// Whether the command has points to stop at on a signal (checkpoint,
    /// or drop an unfinished evaluation, and exit 3): training, evaluation
    /// and the cells of a study. The others die of the signal.
    fn stops_cleanly(&self) -> bool {
        match self {
            Command::Train { .. } | Command::Eval { .. } => true,
            Command::Study { cell, jobs, .. } => cell.is_some() || jobs.is_some(),
            _ => false,
        }
    }
}

/// A count that must be at least 1 (`--threads 0` would run nothing).
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{e}")),
    }
}

/// A failure with its exit code.
pub struct Failure {
    pub code: i32,
    pub error: anyhow::Error,
}

/// A library error exits with the status its type gives it.
impl<E: ExitCode + std::error::Error + Send + Sync + 'static> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure { code: e.exit_code(), error: e.into() }
    }
}

/// A failure of the CLI's own making (not a usage error).
fn failed(error: anyhow::Error) -> Failure {
    Failure { code: encircle::error::FAILED, error }
}

pub fn run(cli: Cli) -> Result<(), Failure> {
    if !cli.command.stops_cleanly() {
        encircle::stop::restore_default();
    }
    match cli.command {
        Command::Check { spec, overrides } => check(&spec, &overrides.list(None, None)?),
        Command::Baseline { spec, out, episodes, path, overrides } => baseline(&spec, &overrides.list(None, None)?, &out, episodes, path.as_deref()),
        Command::Train { spec, out, episodes, threads, warmup, overrides, resume, force } => match resume {
            Some(run) => {
                if !overrides.set.is_empty() || overrides.seed.is_some() {
                    return Err(usage("--resume continues a run under its own spec.ron; --set and --seed cannot change it"));
                }
                let spec = run_spec(&run)?;
                train(&spec, &run, threads, true, false)
            }
            None => {
                let (file, out) = (spec.expect("clap requires SPEC"), out.expect("clap requires --out"));
                let spec = load_file_with(&file, &overrides.list(episodes, warmup)?)?;
                train(&spec, &out, threads, false, force)
            }
        },
        Command::Plot { runs, compare } => plot(&runs, compare.as_deref()),
        Command::Verify { runs, against } => verify(&runs, &against),
        Command::Collapse { study_dir, study, out, factor, window } => {
            collapse(encircle::report::collapse::CollapseOptions { study_dir, study, out, rule: encircle::report::collapse::CollapseRule { factor, window } })
        }
        Command::Report { study_dir, claims, study, out, paper_scale, paper_runs } => report(encircle::report::ReportOptions { study_dir, claims, study, out, paper_scale, paper_runs }),
        Command::Study { study, list, out, cell, jobs, aggregate, emit_slurm, max_parallel, rates_from, sbatch, sbatch_aggregate, exe, time, signal_before, with_report, paper_scale, allow_dirty } => {
            let action = match (list, cell, jobs, aggregate, emit_slurm) {
                (true, ..) => StudyAction::List,
                (_, Some(k), ..) => StudyAction::Cell(k),
                (_, _, Some(j), ..) => StudyAction::Jobs(j),
                (_, _, _, true, _) => StudyAction::Aggregate,
                (.., Some(file)) => {
                    // Refuse a bad claims file now, not hours later in the last job.
                    if let Some(claims) = &with_report {
                        encircle::report::claims::load_claims(claims)?;
                    }
                    StudyAction::Slurm(
                    file,
                        encircle::study::SlurmOptions { max_parallel, rates_from, paper_scale, allow_dirty, extra: sbatch, extra_aggregate: sbatch_aggregate, exe, time, signal_before, report: with_report },
                    )
                }
                _ => unreachable!("clap requires one action"),
            };
            study_command(&study, out.as_deref(), action, paper_scale, allow_dirty)
        }
        Command::Eval { run, path, episodes } => eval(&run, path.as_deref(), episodes),
        Command::Replay { run, path, episode, out, fps, stride, with_baseline } => {
            replay(&run, path.as_deref(), &encircle::replay::ReplayOptions { episode, out, fps, stride, with_baseline })
        }
        Command::Bench { robots, batch, threads, seconds, ghz, no_baseline } => {
            print!("{}", encircle::bench::tables(robots, batch, threads, seconds, ghz, !no_baseline));
            Ok(())
        }
    }
}

impl SpecOverrides {
    /// Every override in the order it applies: `--seed`, the shorthand flags
    /// `--episodes` and `--warmup`, then each `--set`.
    pub fn list(&self, episodes: Option<usize>, warmup: Option<usize>) -> Result<Vec<Override>, Failure> {
        let mut v = Vec::new();
        if let Some(seed) = self.seed {
            v.push(Override::flag("--seed", "seed", seed.to_string()));
        }
        if let Some(e) = episodes {
            v.push(Override::flag("--episodes", "episode.episodes", e.to_string()));
        }
        if let Some(w) = warmup {
            let mut o = Override::flag("--warmup", "learner.warmup", format!("Some({w})"));
            o.origin = format!("--warmup {w}");
            v.push(o);
        }
        for s in &self.set {
            v.push(Override::parse_set(s).map_err(usage)?);
        }
        Ok(v)
    }
}

/// A usage error (exit code 2).
fn usage(message: impl Into<String>) -> Failure {
    Failure { code: encircle::error::BAD_INPUT, error: anyhow::anyhow!(message.into()) }
}

/// The resolved spec a run directory was trained under, with an error in the
/// user's terms when the directory holds no run.
pub fn run_spec(run: &Path) -> Result<Spec, Failure> {
    let file = run.join("spec.ron");
    if !run.is_dir() {
        return Err(usage(format!("{} is not a directory (expected a run directory written by `encircle train`)", run.display())));
    }
    if !file.is_file() {
        return Err(usage(format!("{} is not a run directory (no spec.ron written by `encircle train`)", run.display())));
    }
    Ok(load_file(&file)?)
}

fn eval(run: &Path, path: Option<&str>, episodes: Option<usize>) -> Result<(), Failure> {
    let spec_file = run.join("spec.ron");
    let spec = run_spec(run)?;
    if !run.join("policies").is_dir() {
        return Err(usage(format!("{} holds no trained policies (policies/ is written when `encircle train` finishes{})", run.display(), if run.join("checkpoints").is_dir() { "; this run was interrupted: continue it with `encircle train --resume`" } else { "" })));
    }
    let motion = resolve_path(&spec, &spec_file, path)?;
    let label = path.unwrap_or("train");
    if episodes == Some(0) {
        return Err(usage("--episodes 0: an evaluation needs at least 1 episode per controller"));
    }
    let rows = encircle::experiment::evaluate(run, &spec, motion, label, episodes.unwrap_or(spec.eval.episodes))?;
    for r in &rows {
        println!(
            "{:<10} |e_rho| {:.4} m  |e_phi| {:.4} rad  |e_omega| {:.4} rad/s  success {:.0}%  enclosed {:.0}%  collisions/episode {:.2}  min separation {:.4} m",
            r.driver.name(), r.abs_e_rho, r.abs_e_phi, r.abs_e_omega, 100.0 * r.success_rate, 100.0 * r.enclosure_rate, r.collisions_per_episode, r.min_separation
        );
    }
    println!("wrote {}", run.join(format!("eval_{label}.md")).display());
    Ok(())
}

enum StudyAction {
    List,
    Cell(usize),
    Jobs(usize),
    Aggregate,
    Slurm(PathBuf, encircle::study::SlurmOptions),
}

fn study_command(file: &Path, out: Option<&Path>, action: StudyAction, paper_scale: bool, allow_dirty: bool) -> Result<(), Failure> {
    let (study, cells) = encircle::study::load_study_at(file, paper_scale)?;
    if matches!(action, StudyAction::Cell(_) | StudyAction::Jobs(_) | StudyAction::Slurm(..)) {
        encircle::study::provenance::ensure_clean_build(allow_dirty)?;
    }
    let out = || out.expect("clap requires --out unless --list");
    match action {
        StudyAction::List => {
            for c in &cells {
                let by = c.trained_by.as_ref().map(|t| format!("  trained by {t}")).unwrap_or_default();
                println!("{:>4}  {:<40} spec {}  variant {}  seed {}{by}", c.index, c.name, c.spec_file.display(), c.variant, c.seed);
            }
        }
        StudyAction::Cell(k) => {
            let cell = cells.get(k).ok_or_else(|| usage(format!("{}: no cell {k}; the study has cells 0..{} (see --list)", file.display(), cells.len().saturating_sub(1))))?;
            let resume = encircle::study::study_command_line(file, out(), paper_scale, allow_dirty, &format!("--cell {k}"));
            let outcome = encircle::study::run_cell(cell, out(), &study.eval, 1, &resume)?;
            match outcome {
                encircle::study::CellOutcome::Skipped => println!("cell {k} ({}) already finished in {}", cell.name, cell.dir(out()).display()),
                encircle::study::CellOutcome::Ran { resumed } => {
                    println!("cell {k} ({}) {} in {}", cell.name, if resumed { "resumed and finished" } else { "finished" }, cell.dir(out()).display())
                }
            }
        }
        StudyAction::Jobs(j) => encircle::study::run_all(file, &cells, out(), &study.eval, j, paper_scale, allow_dirty)?,
        StudyAction::Aggregate => {
            let r = encircle::report::aggregate(&study, &cells, out())?;
            for f in r.files {
                println!("wrote {}", f.display());
            }
            if !r.left_out.is_empty() {
                println!("left out {} cells trained outside encircle (no training log; `encircle report` decides claims on their evaluations): {}", r.left_out.len(), r.left_out.join(", "));
            }
        }
        StudyAction::Slurm(script, opts) => {
            let (files, why) = encircle::study::emit_slurm(file, &study.name, &cells, out(), &script, &opts)?;
            println!("time limit per task from {why}");
            for f in &files {
                println!("wrote {}", f.display());
            }
            println!("submit with: {}", files[2].display());
        }
    }
    Ok(())
}

fn collapse(opts: encircle::report::collapse::CollapseOptions) -> Result<(), Failure> {
    if !(opts.rule.factor.is_finite() && opts.rule.factor > 0.0) {
        return Err(usage(format!("--factor must be a finite number > 0, got {}", opts.rule.factor)));
    }
    if !(opts.rule.window > 0.0 && opts.rule.window <= 1.0) {
        return Err(usage(format!("--window must lie in (0, 1], got {}", opts.rule.window)));
    }
    if !opts.study_dir.is_dir() {
        return Err(usage(format!("{} is not a directory (expected a study output directory, encircle study --out)", opts.study_dir.display())));
    }
    let (compacted, groups, files) = encircle::report::collapse::collapse_report(&opts)?;
    let (cells, collapsed): (usize, usize) = groups.iter().fold((0, 0), |(n, k), g| (n + g.cells.len(), k + g.collapsed()));
    println!("{cells} cells with data ({compacted} compacted or copied from {}), {collapsed} collapsed", opts.study_dir.display());
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn report(opts: encircle::report::ReportOptions) -> Result<(), Failure> {
    if !opts.study_dir.is_dir() {
        return Err(usage(format!("{} is not a directory (expected a study output directory, encircle study --out)", opts.study_dir.display())));
    }
    // Bad input (the claims or the study file) is a ClaimsError or a
    // StudyError, which exits with 2 (see encircle::error::ExitCode).
    let r = encircle::report::report(&opts)?;
    println!("{} of {} cells have data ({} compacted or copied from {})", r.cells_with_data, r.cells, r.compacted, opts.study_dir.display());
    let count = |w: &str| r.rows.iter().filter(|row| encircle::report::verdict_word(row) == w).count();
    println!(
        "{} rows: {} hold, {} fail, {} inconclusive, {} pending, {} undecided",
        r.rows.len(),
        count("holds"),
        count("fails"),
        count("inconclusive"),
        count("pending"),
        count("undecided")
    );
    for f in r.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn verify(runs: &[PathBuf], against: &Path) -> Result<(), Failure> {
    let mut differs = 0;
    for run in runs {
        run_spec(run)?;
        // A reference run itself, or a directory of them named like the runs.
        let reference = if against.join("manifest.json").is_file() { against.to_path_buf() } else { against.join(run.file_name().unwrap_or_default()) };
        let v = encircle::experiment::verify::verify(run, &reference)?;
        println!("{}", v.line());
        differs += !v.identical() as usize;
    }
    if differs > 0 {
        return Err(failed(anyhow::anyhow!("{differs} of {} runs differ from the committed results", runs.len())));
    }
    Ok(())
}

/// `encircle replay`: arguments the run cannot honour exit with code 2.
fn replay(run: &Path, path: Option<&str>, opts: &encircle::replay::ReplayOptions) -> Result<(), Failure> {
    encircle::replay::check_run_dir(run)?;
    let spec_file = run.join("spec.ron");
    let spec = load_file(&spec_file)?;
    let motion = resolve_path(&spec, &spec_file, path)?;
    let r = encircle::replay::replay(run, &spec, motion, path.unwrap_or("train"), opts)?;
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

fn plot(runs: &[PathBuf], compare: Option<&Path>) -> Result<(), Failure> {
    let mut series = Vec::new();
    for run in runs {
        let spec = run_spec(run)?;
        let figures = encircle::run_figures::plot_run(run, &spec)?;
        for f in &figures.files {
            println!("wrote {}", f.display());
        }
        series.push((figures.name, figures.series));
    }
    if let Some(out) = compare {
        encircle::run_figures::plot_runs_compared(&series, out)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn train(spec: &Spec, out: &Path, threads: usize, resume: bool, force: bool) -> Result<(), Failure> {
    let opts = encircle::experiment::TrainOptions { out: out.to_path_buf(), threads, progress: true, resume, force, resume_with: None };
    let r = encircle::experiment::train(spec, &opts)?;
    if let Some(w) = &r.warning {
        eprintln!("warning: {w}");
    }
    let last = match r.last.as_ref().and_then(|s| s.robots.first()) {
        Some(l) => format!("; last episode robot 0: |e_rho| {:.4} m, |e_phi| {:.4} rad, |e_omega| {:.4} rad/s, reward {:.1}", l.final_abs_e_rho, l.final_abs_e_phi, l.final_abs_e_omega, l.cumulative_reward),
        None => "; every episode had run before: this command wrote the final outputs".to_string(),
    };
    let rate = r.env_steps as f64 / r.seconds.max(1e-9);
    println!("trained {} for {} episodes ({} env steps) in {:.1} s = {rate:.0} env-steps/s{last}; wrote {}", spec.name, r.episodes, r.env_steps, r.seconds, out.display());
    Ok(())
}

fn check(path: &Path, overrides: &[Override]) -> Result<(), Failure> {
    let spec = load_file_with(path, overrides)?;
    print!("{}", to_ron_string(&spec));
    println!();
    println!("// feasibility of {}", path.display());
    let findings = feasibility(&spec);
    for f in &findings {
        println!("// {f}");
    }
    println!("// {}", summary(&findings));
    match refusal(path, &findings) {
        Some(message) => Err(usage(message)),
        None => Ok(()),
    }
}

/// The target motion named by `--path`, or the training motion.
pub fn resolve_path<'a>(spec: &'a Spec, file: &Path, name: Option<&str>) -> Result<&'a TargetMotion, Failure> {
    match name {
        None => Ok(&spec.target_motion),
        Some(n) => spec.eval.path_motion(n).map_err(|why| Failure { code: encircle::error::BAD_INPUT, error: anyhow::anyhow!("{}: {why}", file.display()) }),
    }
}

fn baseline(path: &Path, overrides: &[Override], out: &Path, episodes: Option<usize>, name: Option<&str>) -> Result<(), Failure> {
    let spec = load_file_with(path, overrides)?;
    let motion = resolve_path(&spec, path, name)?;
    let episodes = episodes.unwrap_or(spec.eval.episodes);
    let summaries = run_baseline(&spec, motion, episodes, out)?;
    let n = summaries.len() as f64;
    let mean = |f: &dyn Fn(&encircle::experiment::EpisodeSummary) -> f64| summaries.iter().map(f).sum::<f64>() / n;
    let per_robot = |f: fn(&encircle::experiment::RobotSummary) -> f64| {
        move |s: &encircle::experiment::EpisodeSummary| s.robots.iter().map(f).sum::<f64>() / s.robots.len() as f64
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
