//! `encircle eval`: learned policies, the classical baseline and a do-nothing
//! policy on the same seeded evaluation episodes (stream `Purpose::Eval`,
//! index = episode). With a learned target (Sim III) the target always runs
//! its trained policy, whoever drives the robots.

pub use super::driver::Driver;
use super::episode::{run_episode, Controller, EpisodeRecorder, EpisodeSummary};
use crate::env::StepMetrics;
use super::learners::Learners;
use super::recording::{RecordedEpisode, StepRecorder};
use super::faults::Faults;
use super::output::{CsvSink, Fixed, F6};
use super::staging::Staging;
use super::probe::{Both, EpisodeProbe};
use crate::baseline::{baseline_accels, BaselineGains};
use crate::formation::FormationState;
use crate::math::{Pos2, Vec2};
use crate::rng::eval_stream;
use crate::env::Env;
use crate::sim::World;
use crate::spec::{Spec, TargetMotion};
use super::error::{ExperimentError, Result};
use std::path::Path;

struct EvalController<'a> {
    driver: Driver,
    /// The learned policies (the run's learners, or any other controller,
    /// e.g. a Python policy): they drive the robots of the `learned` rows
    /// and a learned target in every row.
    policy: &'a mut dyn Controller,
    spec: &'a Spec,
    gains: BaselineGains,
}

impl Controller for EvalController<'_> {
    fn act(&mut self, env: &Env<'_>, robots: &mut [Vec2], target: &mut Vec2) {
        // The policy always acts: its target output drives a learned target.
        self.policy.act(env, robots, target);
        match self.driver {
            Driver::Learned => {}
            Driver::Baseline => baseline_accels(&env.world().state, env.formation(), self.spec, &self.gains, robots),
            Driver::DoNothing => robots.iter_mut().for_each(|a| *a = Vec2::zeros()),
        }
    }

    fn observe(&mut self, env: &Env<'_>, outcome: &crate::env::StepOutcome) -> Result<()> {
        self.policy.observe(env, outcome)
    }
}

/// Learned-policy episodes whose trajectories are kept for the snapshot and
/// path figures (Figs. 9, 11, 12, 14 show three initial target positions).
pub const TRAJECTORY_EPISODES: usize = 3;

/// One row of `trajectory_<label>.csv`: one per body and step; step 0 is
/// the state after reset. Obstacles do not move and appear at step 0 only.
#[derive(serde::Serialize)]
struct TrajectoryRow {
    episode: usize,
    step: usize,
    time: F6,
    body: String,
    x: F6,
    y: F6,
    radius: F6,
}

/// One row of `eval_<label>.csv`: one per controller.
#[derive(serde::Serialize)]
struct EvalCsvRow {
    controller: &'static str,
    episodes: usize,
    final_abs_e_rho: F6,
    final_abs_e_phi: F6,
    final_abs_e_omega: F6,
    success_rate: Fixed<4>,
    enclosure_rate: Fixed<4>,
    collisions_per_episode: Fixed<3>,
    min_separation: F6,
}

struct TrajectoryRows<'a> {
    sink: &'a mut CsvSink,
    episode: usize,
    err: Option<ExperimentError>,
}

impl TrajectoryRows<'_> {
    fn rows(&mut self, step: usize, world: &World, with_obstacles: bool) {
        let s = &world.state;
        let mut bodies: Vec<(String, Pos2, f64)> = vec![("target".into(), s.target.pos, s.target.radius)];
        bodies.extend(s.robots.iter().enumerate().map(|(i, b)| (format!("robot_{i}"), b.pos, b.radius)));
        if with_obstacles {
            bodies.extend(s.obstacles.iter().enumerate().map(|(i, o)| (format!("obstacle_{i}"), o.pos, o.radius)));
        }
        for (name, p, r) in bodies {
            if self.err.is_none() {
                let row = TrajectoryRow { episode: self.episode, step, time: Fixed(s.time), body: name, x: Fixed(p.x), y: Fixed(p.y), radius: Fixed(r) };
                self.err = self.sink.record(&row).err();
            }
        }
    }
}

impl EpisodeRecorder for TrajectoryRows<'_> {
    fn start(&mut self, world: &World, _f: &FormationState) {
        self.rows(0, world, true);
    }
    fn step(&mut self, step: usize, world: &World, _f: &FormationState, _m: &[StepMetrics]) {
        self.rows(step + 1, world, false);
    }
}

/// One row of `eval_<label>_episodes.csv`: one per controller and
/// evaluation episode. Every controller meets the same seeded episodes, so
/// rows with the same `episode` are paired. Errors are means over the robots.
#[derive(serde::Serialize)]
struct EpisodeRow {
    controller: &'static str,
    episode: usize,
    steps: usize,
    terminated: u8,
    enclosed: u8,
    success: u8,
    final_abs_e_rho: F6,
    final_abs_e_phi: F6,
    final_abs_e_omega: F6,
    mean_abs_e_rho: F6,
    mean_abs_e_phi: F6,
    mean_abs_e_omega: F6,
    /// Safe-distance violations summed over robots and steps.
    collisions: u32,
    min_separation: F6,
    /// Pairs of touching surfaces summed over steps 1.. (see [`super::probe`]).
    contacts: u32,
    /// Touching pairs at step 0, as spawned (not in `contacts`).
    spawn_contacts: u32,
    /// Mean angular gap the moving target heads into, rad (empty: it stood).
    gap_ahead: Option<F6>,
    /// Mean angular gap behind the moving target, rad.
    gap_behind: Option<F6>,
    /// Mean distance of the target to the nearest obstacle, m (empty: none).
    target_obstacle_distance: Option<F6>,
}

impl EpisodeRow {
    fn new(driver: Driver, episode: usize, s: &EpisodeSummary, probe: &EpisodeProbe) -> Self {
        let gaps = probe.mean_gaps();
        let n = s.robots.len() as f64;
        let mean = |f: fn(&super::RobotSummary) -> f64| Fixed(s.robots.iter().map(f).sum::<f64>() / n);
        EpisodeRow {
            controller: driver.name(),
            episode,
            steps: s.steps,
            terminated: s.terminated as u8,
            enclosed: s.enclosed as u8,
            success: s.success as u8,
            final_abs_e_rho: mean(|r| r.final_abs_e_rho),
            final_abs_e_phi: mean(|r| r.final_abs_e_phi),
            final_abs_e_omega: mean(|r| r.final_abs_e_omega),
            mean_abs_e_rho: mean(|r| r.mean_abs_e_rho),
            mean_abs_e_phi: mean(|r| r.mean_abs_e_phi),
            mean_abs_e_omega: mean(|r| r.mean_abs_e_omega),
            collisions: s.robots.iter().map(|r| r.collisions).sum(),
            min_separation: Fixed(s.robots.iter().map(|r| r.min_separation).fold(f64::INFINITY, f64::min)),
            contacts: probe.contacts,
            spawn_contacts: probe.spawn_contacts,
            gap_ahead: gaps.map(|g| Fixed(g.0)),
            gap_behind: gaps.map(|g| Fixed(g.1)),
            target_obstacle_distance: probe.mean_obstacle_distance().map(Fixed),
        }
    }
}

/// One row of `eval_<label>_contacts.csv`: one per controller and
/// evaluation episode, the episode's `contacts` split by which body moved
/// into which (see [`super::probe::ContactSplit`]): `by_robots` (a robot
/// moved into another body) and `target_into_robot` sum to `contacts` of
/// `eval_<label>_episodes.csv`.
#[derive(serde::Serialize)]
struct ContactRow {
    controller: &'static str,
    episode: usize,
    robot_robot: u32,
    robot_into_target: u32,
    robot_obstacle: u32,
    /// The three above: the contacts the robots brought about.
    by_robots: u32,
    target_into_robot: u32,
}

impl ContactRow {
    fn new(driver: Driver, episode: usize, probe: &EpisodeProbe) -> Self {
        let s = probe.split;
        ContactRow {
            controller: driver.name(),
            episode,
            robot_robot: s.robot_robot,
            robot_into_target: s.robot_into_target,
            robot_obstacle: s.robot_obstacle,
            by_robots: s.robot_robot + s.robot_into_target + s.robot_obstacle,
            target_into_robot: s.target_into_robot,
        }
    }
}

/// One row of `eval_<label>_robots.csv`: one per controller, evaluation
/// episode and robot (the per-robot evidence behind [`EpisodeRow`]'s means:
/// a robot that left the ring stands out here, not there).
#[derive(serde::Serialize)]
struct RobotRow {
    controller: &'static str,
    episode: usize,
    robot: usize,
    final_abs_e_rho: F6,
    final_abs_e_phi: F6,
    final_abs_e_omega: F6,
    mean_abs_e_rho: F6,
    collisions: u32,
    min_separation: F6,
}

fn record_robot_rows(sink: &mut CsvSink, driver: Driver, episode: usize, s: &EpisodeSummary) -> Result<()> {
    for (robot, r) in s.robots.iter().enumerate() {
        sink.record(&RobotRow {
            controller: driver.name(),
            episode,
            robot,
            final_abs_e_rho: Fixed(r.final_abs_e_rho),
            final_abs_e_phi: Fixed(r.final_abs_e_phi),
            final_abs_e_omega: Fixed(r.final_abs_e_omega),
            mean_abs_e_rho: Fixed(r.mean_abs_e_rho),
            collisions: r.collisions,
            min_separation: Fixed(r.min_separation),
        })?;
    }
    Ok(())
}

/// One controller's aggregate over the evaluation episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalRow {
    pub driver: Driver,
    pub episodes: usize,
    pub abs_e_rho: f64,
    pub abs_e_phi: f64,
    pub abs_e_omega: f64,
    pub success_rate: f64,
    pub enclosure_rate: f64,
    pub collisions_per_episode: f64,
    pub min_separation: f64,
}

fn aggregate(driver: Driver, eps: &[EpisodeSummary]) -> EvalRow {
    let k = eps.len() as f64;
    let per_robot = |s: &EpisodeSummary, f: fn(&super::RobotSummary) -> f64| s.robots.iter().map(f).sum::<f64>() / s.robots.len() as f64;
    EvalRow {
        driver,
        episodes: eps.len(),
        abs_e_rho: eps.iter().map(|s| per_robot(s, |r| r.final_abs_e_rho)).sum::<f64>() / k,
        abs_e_phi: eps.iter().map(|s| per_robot(s, |r| r.final_abs_e_phi)).sum::<f64>() / k,
        abs_e_omega: eps.iter().map(|s| per_robot(s, |r| r.final_abs_e_omega)).sum::<f64>() / k,
        success_rate: eps.iter().filter(|s| s.success).count() as f64 / k,
        enclosure_rate: eps.iter().filter(|s| s.enclosed).count() as f64 / k,
        collisions_per_episode: eps.iter().map(|s| s.robots.iter().map(|r| r.collisions as f64).sum::<f64>()).sum::<f64>() / k,
        min_separation: eps.iter().flat_map(|s| s.robots.iter().map(|r| r.min_separation)).fold(f64::INFINITY, f64::min),
    }
}

/// Steps of an evaluation episode: `eval.steps`, else `episode.steps`.
pub fn eval_steps(spec: &Spec) -> usize {
    spec.eval.steps.unwrap_or(spec.episode.steps)
}

/// An evaluation of 0 episodes would write tables of NaN: bad input, refused
/// before anything is written.
fn some_episodes(episodes: usize) -> Result<()> {
    if episodes == 0 {
        return Err(ExperimentError::NoEvalEpisodes);
    }
    Ok(())
}

/// A stop request (a signal) ends an evaluation between episodes: its
/// staged outputs go with it, nothing is recorded, and the same command
/// evaluates again from the start (exit status 3).
fn stop_if_requested(run: &Path, label: &str) -> Result<()> {
    if crate::stop::requested() {
        return Err(ExperimentError::EvalInterrupted { run: run.to_path_buf(), label: label.to_string() });
    }
    Ok(())
}

/// The run's trained policies, deterministic (no exploration noise), once
/// its spec and policies are checked against its manifest.
fn load_policies(run: &Path, spec: &Spec) -> Result<Learners> {
    super::intact::check_inputs(run, &["spec.ron", "policies"])?;
    let mut learners = Learners::for_spec(spec, 1);
    learners.load(&run.join("policies")).map_err(|source| ExperimentError::LoadPolicies { what: "the policies of", path: run.to_path_buf(), source })?;
    learners.set_training(false);
    Ok(learners)
}

/// Evaluation episode `ep` of `ctl`: its world from stream `Purpose::Eval`
/// (index = episode), run for [`eval_steps`]. The one episode that both
/// `evaluate` scores and `record_eval_episode` replays.
fn eval_episode(spec: &Spec, motion: &TargetMotion, ep: usize, ctl: &mut EvalController<'_>, rec: &mut dyn EpisodeRecorder) -> Result<EpisodeSummary> {
    let mut env = Env::new(spec, motion, eval_stream(spec.seed, ep as u32), eval_steps(spec));
    ctl.policy.start_episode();
    run_episode(&mut env, ctl, rec)
}

/// Records evaluation episode `episode` of the run in `run` on `motion`,
/// once per driver in `drivers`, step by step: the same episode, from the
/// same stream, that `evaluate` scores (`encircle replay` animates it).
pub fn record_eval_episode(run: &Path, spec: &Spec, motion: &TargetMotion, episode: usize, drivers: &[Driver]) -> Result<Vec<RecordedEpisode>> {
    let mut learners = load_policies(run, spec)?;
    let mut out = Vec::with_capacity(drivers.len());
    for &driver in drivers {
        let mut ctl = EvalController { driver, policy: &mut learners, spec, gains: BaselineGains::default() };
        let mut rec = StepRecorder::new(episode, driver);
        rec.episode.summary = eval_episode(spec, motion, episode, &mut ctl, &mut rec)?;
        out.push(rec.episode);
    }
    Ok(out)
}

/// Evaluates the run in `run` (its `spec.ron` and `policies/`) on `motion`
/// for `episodes` episodes; writes `run/eval_<label>.csv` and `.md`, and the
/// first [`TRAJECTORY_EPISODES`] learned episodes to `run/trajectory_<label>.csv`.
/// The files appear together once all are written, and the stage
/// `eval_<label>` in the manifest records them; a failed evaluation leaves
/// nothing (the earlier evaluation, if any, stays as it was).
pub fn evaluate(run: &Path, spec: &Spec, motion: &TargetMotion, label: &str, episodes: usize) -> Result<Vec<EvalRow>> {
    some_episodes(episodes)?;
    let _lock = super::lock::lock_run(run, "encircle eval")?;
    // The stage will vouch for every file of the run: all must be intact.
    super::intact::check_all(run, &[])?;
    let mut learners = load_policies(run, spec)?;
    evaluate_locked(run, spec, motion, label, episodes, &mut learners)
}

/// [`evaluate`] with `policy` in place of the run's trained policies: its
/// episodes fill the `learned` rows, and it drives a learned target in
/// every row. `run` needs only its `spec.ron`. The Python binding's
/// `encircle.evaluate` scores a Python policy this way.
pub fn evaluate_with(run: &Path, spec: &Spec, motion: &TargetMotion, label: &str, episodes: usize, policy: &mut dyn Controller) -> Result<Vec<EvalRow>> {
    some_episodes(episodes)?;
    let _lock = super::lock::lock_run(run, "encircle eval")?;
    evaluate_locked(run, spec, motion, label, episodes, policy)
}

fn evaluate_locked(run: &Path, spec: &Spec, motion: &TargetMotion, label: &str, episodes: usize, policy: &mut dyn Controller) -> Result<Vec<EvalRow>> {
    let start = std::time::Instant::now();
    let faults = Faults::from_env();
    let mut env_steps = 0u64;
    let steps = eval_steps(spec);
    let mut rows = Vec::new();
    let mut staged = Staging::new(run);
    let mut per_episode = staged.rows(&format!("eval_{label}_episodes.csv"))?;
    let mut per_robot = staged.rows(&format!("eval_{label}_robots.csv"))?;
    let mut contacts = staged.rows(&format!("eval_{label}_contacts.csv"))?;
    let mut trajectories = staged.rows(&format!("trajectory_{label}.csv"))?;
    let mut done = 0;
    for driver in [Driver::Learned, Driver::Baseline, Driver::DoNothing] {
        let mut ctl = EvalController { driver, policy: &mut *policy, spec, gains: BaselineGains::default() };
        let mut eps = Vec::with_capacity(episodes);
        let mut probes = Vec::with_capacity(episodes);
        for ep in 0..episodes {
            stop_if_requested(run, label)?;
            let mut probe = EpisodeProbe::default();
            let summary = if driver == Driver::Learned && ep < TRAJECTORY_EPISODES {
                let mut rec = TrajectoryRows { sink: &mut trajectories, episode: ep, err: None };
                let summary = eval_episode(spec, motion, ep, &mut ctl, &mut Both(&mut rec, &mut probe))?;
                if let Some(e) = rec.err {
                    return Err(e);
                }
                summary
            } else {
                eval_episode(spec, motion, ep, &mut ctl, &mut probe)?
            };
            env_steps += summary.steps as u64;
            eps.push(summary);
            probes.push(probe);
            done += 1;
            faults.in_eval(done)?;
        }
        for (ep, (summary, probe)) in eps.iter().zip(&probes).enumerate() {
            per_episode.record(&EpisodeRow::new(driver, ep, summary, probe))?;
            record_robot_rows(&mut per_robot, driver, ep, summary)?;
            contacts.record(&ContactRow::new(driver, ep, probe))?;
        }
        rows.push(aggregate(driver, &eps));
    }
    trajectories.close()?;
    per_episode.close()?;
    per_robot.close()?;
    contacts.close()?;
    write_tables(&mut staged, label, spec, steps, &rows)?;
    let files = staged.commit()?;
    let stage = super::manifest::stage(start.elapsed().as_secs_f64(), 1, Some(env_steps)).with_files(files).with_eval_episodes(episodes);
    super::manifest::record_stage(run, &format!("eval_{label}"), stage)?;
    Ok(rows)
}

/// One row of `eval_snapshots_episodes.csv`.
#[derive(serde::Serialize)]
struct SnapshotRow {
    /// Training episodes behind the robots' policies.
    robots_at: usize,
    /// Training episodes behind the target's policy (0: untrained).
    target_at: usize,
    episode: usize,
    enclosed: u8,
    final_abs_e_rho: F6,
    target_obstacle_distance: Option<F6>,
}

/// Sim III: what the learned target learned over training. Evaluates, on
/// the same seeded episodes as `evaluate` (learned robots only), every
/// policy snapshot of `episode.policy_snapshot_every` (robots and target of
/// the same point of training), and the final robots against the untrained
/// target (snapshot 0). Writes `run/eval_snapshots_episodes.csv`.
pub fn evaluate_snapshots(run: &Path, spec: &Spec, episodes: usize) -> Result<()> {
    some_episodes(episodes)?;
    let _lock = super::lock::lock_run(run, "encircle eval")?;
    let every = spec.episode.policy_snapshot_every;
    if every == 0 || !spec.target_motion.is_learned() {
        return Err(ExperimentError::NoSnapshots { run: run.to_path_buf() });
    }
    super::intact::check_all(run, &["spec.ron", super::snapshots::POLICY_SNAPSHOTS])?;
    let start = std::time::Instant::now();
    let total = spec.episode.episodes;
    let mut matchups: Vec<(usize, usize)> = (0..=total).step_by(every).map(|k| (k, k)).collect();
    let last = matchups.last().map(|m| m.0).unwrap_or(0);
    matchups.push((last, 0));
    let mut staged = Staging::new(run);
    let mut sink = staged.rows("eval_snapshots_episodes.csv")?;
    let mut env_steps = 0u64;
    for (robots_at, target_at) in matchups {
        let mut learners = Learners::for_spec(spec, 1);
        let robots_dir = super::snapshots::policy_snapshot_dir(run, robots_at);
        learners.load(&robots_dir).map_err(|source| ExperimentError::LoadPolicies { what: "the policy snapshot", path: robots_dir.clone(), source })?;
        learners.load_target(&super::snapshots::policy_snapshot_dir(run, target_at))?;
        learners.set_training(false);
        let mut ctl = EvalController { driver: Driver::Learned, policy: &mut learners, spec, gains: BaselineGains::default() };
        for ep in 0..episodes {
            stop_if_requested(run, "snapshots")?;
            let mut probe = EpisodeProbe::default();
            let s = eval_episode(spec, &spec.target_motion, ep, &mut ctl, &mut probe)?;
            env_steps += s.steps as u64;
            let n = s.robots.len() as f64;
            sink.record(&SnapshotRow {
                robots_at,
                target_at,
                episode: ep,
                enclosed: s.enclosed as u8,
                final_abs_e_rho: Fixed(s.robots.iter().map(|r| r.final_abs_e_rho).sum::<f64>() / n),
                target_obstacle_distance: probe.mean_obstacle_distance().map(Fixed),
            })?;
        }
    }
    sink.close()?;
    let files = staged.commit()?;
    let stage = super::manifest::stage(start.elapsed().as_secs_f64(), 1, Some(env_steps)).with_files(files).with_eval_episodes(episodes);
    super::manifest::record_stage(run, "eval_snapshots", stage)?;
    Ok(())
}

fn write_tables(staged: &mut Staging, label: &str, spec: &Spec, steps: usize, rows: &[EvalRow]) -> Result<()> {
    let mut csv = staged.rows(&format!("eval_{label}.csv"))?;
    let mut md = format!(
        "Evaluation of {} on `{label}`: {} seeded episodes of {steps} steps (success: all errors within the termination thresholds for the last {} steps).\n\n| controller | final abs e_rho (m) | final abs e_phi (rad) | final abs e_omega (rad/s) | success | enclosed | collisions / episode | min separation (m) |\n|---|---|---|---|---|---|---|---|\n",
        spec.name,
        rows.first().map(|r| r.episodes).unwrap_or(0),
        spec.eval.success_window
    );
    for r in rows {
        csv.record(&EvalCsvRow {
            controller: r.driver.name(),
            episodes: r.episodes,
            final_abs_e_rho: Fixed(r.abs_e_rho),
            final_abs_e_phi: Fixed(r.abs_e_phi),
            final_abs_e_omega: Fixed(r.abs_e_omega),
            success_rate: Fixed(r.success_rate),
            enclosure_rate: Fixed(r.enclosure_rate),
            collisions_per_episode: Fixed(r.collisions_per_episode),
            min_separation: Fixed(r.min_separation),
        })?;
        md.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.0} % | {:.0} % | {:.2} | {:.4} |\n",
            r.driver.name(),
            r.abs_e_rho,
            r.abs_e_phi,
            r.abs_e_omega,
            100.0 * r.success_rate,
            100.0 * r.enclosure_rate,
            r.collisions_per_episode,
            r.min_separation
        ));
    }
    csv.close()?;
    staged.write(&format!("eval_{label}.md"), md.as_bytes())
}
