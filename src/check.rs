//! Feasibility of a spec under its own dynamics: can the objectives of
//! Definition 1 be met at all with these speed and acceleration limits, in
//! this many steps? Reported by `encircle check`: mostly warnings (a run is
//! still possible, some objective is not), and errors for a spec no run can
//! honour at all (more robots than fit on the ring; a training length that
//! overflows the step counter is refused by validation, for every command).

use crate::math::{sin, PI};
use crate::spec::{Spec, TargetMotion};
use std::fmt;
use std::path::Path;

/// How bad a finding is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Ok,
    /// Some objective cannot be met; training still runs.
    Warn,
    /// No run of this spec can do what it asks: `encircle check` fails.
    Error,
}

/// One line of the feasibility report.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub level: Level,
    pub topic: &'static str,
    pub detail: String,
}

impl Finding {
    /// `ok`, else a warning.
    fn warn_unless(ok: bool, topic: &'static str, detail: String) -> Self {
        Finding { level: if ok { Level::Ok } else { Level::Warn }, topic, detail }
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let level = match self.level {
            Level::Ok => "ok  ",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
        };
        write!(f, "{level} {:<22} {}", self.topic, self.detail)
    }
}

/// `N checks, W warnings` (and `, E errors` if there are any).
pub fn summary(findings: &[Finding]) -> String {
    let count = |l: Level| findings.iter().filter(|f| f.level == l).count();
    let errors = count(Level::Error);
    let errors = if errors > 0 { format!(", {errors} errors") } else { String::new() };
    format!("{} checks, {} warnings{errors}", findings.len(), count(Level::Warn))
}

/// The error findings as one message naming the spec file, `None` when
/// there is none.
pub fn refusal(file: &Path, findings: &[Finding]) -> Option<String> {
    let errors: Vec<String> = findings.iter().filter(|f| f.level == Level::Error).map(|f| format!("{}: {}", f.topic, f.detail)).collect();
    (!errors.is_empty()).then(|| format!("{}: no run can honour this spec: {}", file.display(), errors.join("; ")))
}

/// Neighbouring robots' centres on the rho* ring when `n` robots are evenly
/// spaced on it: the chord 2 rho* sin(pi / n), m.
pub fn ring_spacing(rho_star: f64, n: usize) -> f64 {
    2.0 * rho_star * sin(PI / n as f64)
}

/// Whether `n` robots of safe radius `safe` fit evenly on the rho* ring
/// without their safe radii overlapping (neighbours at least 2 `safe`
/// apart; exactly touching fits, up to rounding).
fn fits_on_ring(rho_star: f64, safe: f64, n: usize) -> bool {
    ring_spacing(rho_star, n) >= 2.0 * safe * (1.0 - 1e-12)
}

/// The most robots of safe radius `safe` that fit on the rho* ring (up to
/// `limit`; 0 if not even two do).
pub fn robots_on_ring(rho_star: f64, safe: f64, limit: usize) -> usize {
    (2..=limit).take_while(|&n| fits_on_ring(rho_star, safe, n)).last().unwrap_or(0)
}

/// Positions are observed as fractions of half the arena side (f32): an
/// arena side above this many ring diameters (2 rho*) leaves the formation
/// a vanishing part of that scale.
pub const MAX_ARENA_PER_RING_DIAMETER: f64 = 1000.0;

/// The fastest the target moves under this spec (training motion and every
/// evaluation path), m/s.
pub fn target_top_speed(spec: &Spec) -> f64 {
    std::iter::once(&spec.target_motion)
        .chain(spec.eval.paths.iter().map(|p| &p.motion))
        .map(|m| crate::sim::top_speed(m, spec.world.target.max_speed))
        .fold(0.0, f64::max)
}

/// Distance a robot starting at rest covers in `steps` steps at full
/// acceleration along a line, with damping and the speed limit, m.
pub fn reach(spec: &Spec, steps: usize) -> f64 {
    let r = &spec.world.robot;
    let (mut v, mut x) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        v = (v + (r.max_accel - r.damping / r.mass * v) * spec.world.dt).min(r.max_speed);
        x += v * spec.world.dt;
    }
    x
}

/// The fastest a robot on the rho* ring can orbit, rad/s, with the target
/// moving at up to `target_speed` m/s: the speed limit left over by the
/// target's motion, and the centripetal acceleration the robot can give.
pub fn fastest_orbit(spec: &Spec, target_speed: f64) -> f64 {
    let r = &spec.world.robot;
    let rho = spec.formation.rho_star;
    (((r.max_speed - target_speed).max(0.0)) / rho).min((r.max_accel / rho).sqrt())
}

/// The smallest |e_omega| = |omega - omega*| a robot held on the ring can
/// keep, rad/s (0 when omega* is within [`fastest_orbit`]).
pub fn omega_error_floor(spec: &Spec, target_speed: f64) -> f64 {
    (spec.formation.omega_star - fastest_orbit(spec, target_speed)).max(0.0)
}

/// Every feasibility finding for `spec`.
pub fn feasibility(spec: &Spec) -> Vec<Finding> {
    let mut out = vec![robot_count(spec), arena_size(spec)];
    let r = &spec.world.robot;
    let (rho, w) = (spec.formation.rho_star, spec.formation.omega_star);
    let vt = target_top_speed(spec);
    let dt = spec.world.dt;
    let steps = spec.episode.steps;

    let tangential = w * rho;
    out.push(Finding::warn_unless(
        tangential + vt <= r.max_speed,
        "orbit speed",
        format!(
            "omega* x rho* = {w} x {rho} = {tangential:.3} m/s (+ target up to {vt:.3} m/s) vs robot max speed {} m/s{}",
            r.max_speed,
            if tangential + vt <= r.max_speed {
                String::new()
            } else {
                format!(": e_omega cannot reach 0; the fastest orbit on the ring is {:.3} rad/s", ((r.max_speed - vt).max(0.0)) / rho)
            }
        ),
    ));

    let c = r.damping / r.mass;
    let centripetal = w * w * rho;
    let needed = (centripetal * centripetal + (c * tangential) * (c * tangential)).sqrt();
    out.push(Finding::warn_unless(
        needed <= r.max_accel,
        "orbit acceleration",
        format!(
            "holding the ring at omega* needs omega*^2 rho* = {centripetal:.3} m/s^2 centripetal (+ damping {:.3}) = {needed:.3} m/s^2 vs robot max acceleration {} m/s^2{}",
            c * tangential,
            r.max_accel,
            if needed <= r.max_accel {
                String::new()
            } else {
                format!(": the fastest circular orbit of radius rho* is about {:.3} rad/s", (r.max_accel / rho).sqrt())
            }
        ),
    ));

    let sp = &spec.world.spawn;
    let worst = (sp.robot_distance_max - rho).max(rho - sp.robot_distance_min).max(0.0);
    let reachable = reach(spec, steps);
    out.push(Finding::warn_unless(
        worst <= reachable,
        "reach the ring",
        format!("robots start up to {worst:.3} m from the rho* ring; in {steps} steps x {dt} s = {:.1} s a robot covers at most {reachable:.3} m", steps as f64 * dt),
    ));

    let moving = !matches!(spec.target_motion, TargetMotion::Stationary) || !spec.eval.paths.is_empty();
    if moving {
        out.push(Finding::warn_unless(
            vt < r.max_speed,
            "target vs robot speed",
            format!("target top speed {vt:.3} m/s vs robot max speed {} m/s{}", r.max_speed, if vt < r.max_speed { "" } else { ": the target can outrun the robots" }),
        ));
    }

    let t = &spec.episode.terminate;
    if t.enabled {
        let floor = omega_error_floor(spec, vt);
        let can = floor <= t.omega;
        out.push(Finding::warn_unless(
            can,
            "early termination",
            if can {
                format!("|e_omega| < {} rad/s is reachable", t.omega)
            } else {
                format!("|e_omega| >= {floor:.3} rad/s at best, above the threshold {} rad/s: episodes never end early", t.omega)
            },
        ));
    }

    let laps = w * steps as f64 * dt / (2.0 * PI);
    out.push(Finding::warn_unless(laps >= 0.25, "episode length", format!("an episode lasts {:.1} s = {laps:.2} laps at omega*", steps as f64 * dt)));

    out.push(warm_up(spec));

    if matches!(spec.target_motion, TargetMotion::Stationary) && spec.world.target.max_speed > 0.0 {
        out.push(Finding { level: Level::Ok, topic: "target limits", detail: "the target is stationary: its max speed and acceleration are unused".into() });
    }
    out
}

/// Enclosure needs 3 robots (a warning below), and the robots must fit on
/// the ring: n robots of safe radius D evenly on the rho* ring keep their
/// neighbours 2 rho* sin(pi / n) apart, at least 2 D (an error below).
fn robot_count(spec: &Spec) -> Finding {
    let n = spec.world.robots;
    let (rho, safe) = (spec.formation.rho_star, spec.world.robot.safe_radius);
    if !fits_on_ring(rho, safe, n) {
        return Finding {
            level: Level::Error,
            topic: "robot count",
            detail: format!(
                "world.robots = {n} robots of world.robot.safe_radius {safe} m do not fit on the formation.rho_star = {rho} m ring: neighbours would be 2 rho* sin(pi/n) = {:.4} m apart, less than 2 safe radii = {} m; at most {} robots fit",
                ring_spacing(rho, n),
                2.0 * safe,
                robots_on_ring(rho, safe, n)
            ),
        };
    }
    Finding::warn_unless(
        n >= 3,
        "robot count",
        if n >= 3 {
            format!("{n} robots can enclose the target")
        } else {
            format!("{n} robots cannot enclose the target: enclosure (the target inside the robots' convex hull) needs at least 3")
        },
    )
}

/// The arena against the formation: observations scale positions by half
/// the arena side, so an arena far larger than the ring hides the ring.
fn arena_size(spec: &Spec) -> Finding {
    let (size, ring) = (spec.world.arena_size, 2.0 * spec.formation.rho_star);
    let ratio = size / ring;
    let ok = ratio <= MAX_ARENA_PER_RING_DIAMETER;
    Finding::warn_unless(
        ok,
        "arena size",
        if ok {
            format!("world.arena_size {size} m = {ratio:.1} ring diameters (2 rho* = {ring} m), at most {MAX_ARENA_PER_RING_DIAMETER}")
        } else {
            format!(
                "world.arena_size {size} m = {ratio:.3e} ring diameters (2 rho* = {ring} m), more than {MAX_ARENA_PER_RING_DIAMETER}: observations scale positions by half the arena side, so the formation is a vanishing part of what the robots see"
            )
        },
    )
}

/// Whether learning starts before training ends, for the robots and for a
/// learned target with a learner of its own; the training length
/// `episodes x steps` must fit the u64 step counter.
fn warm_up(spec: &Spec) -> Finding {
    let (episodes, steps) = (spec.episode.episodes, spec.episode.steps);
    let warmup_of = |i: usize| {
        let l = spec.learner_of(i);
        l.warmup.unwrap_or(l.buffer_capacity) as u64
    };
    let (robots, target) = (warmup_of(0), warmup_of(spec.learner_count() - 1));
    // Validation refuses a length that overflows; saturate rather than wrap
    // for a spec built in code.
    let total = (episodes as u64).saturating_mul(steps as u64);
    let ok = robots.max(target) < total;
    let starts = if target == robots { format!("{robots} transitions per learner") } else { format!("{robots} transitions per robot, {target} for the target") };
    let why = if ok { "" } else if robots >= total { ": no update would ever run" } else { ": the target would never update" };
    Finding::warn_unless(ok, "learner warm-up", format!("updates start after {starts}; training collects at most {total}{why}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_fit_on_the_ring_up_to_touching_neighbours() {
        // rho* = 0.2, D = 0.1: a hexagon of side 0.2 touches exactly and fits.
        assert_eq!(robots_on_ring(0.2, 0.1, 64), 6);
        // The Sim specs' ring (rho* 0.25, D 0.10) takes 7 robots.
        assert_eq!(robots_on_ring(0.25, 0.1, 64), 7);
        assert!((ring_spacing(0.25, 4) - 0.5 * core::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        // Not even two robots fit on a ring smaller than their safe radius.
        assert_eq!(robots_on_ring(0.05, 0.1, 64), 0);
    }

    /// A target learner of its own is checked for its own warm-up, and
    /// named where it alone would never update.
    #[test]
    fn the_warm_up_check_names_a_target_that_would_never_update() {
        let mut s = Spec { target_motion: TargetMotion::Learned, ..Default::default() };
        (s.episode.episodes, s.episode.steps, s.learner.warmup) = (10, 10, Some(64));
        let shared = warm_up(&s);
        assert!(shared.level == Level::Ok && shared.detail.contains("after 64 transitions per learner;"), "{shared}");
        s.target_learner = Some(crate::spec::LearnerSpec { warmup: Some(200), ..s.learner.clone() });
        let own = warm_up(&s);
        assert!(own.level == Level::Warn && own.detail.contains("64 transitions per robot, 200 for the target") && own.detail.ends_with("the target would never update"), "{own}");
    }
}
