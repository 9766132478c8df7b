//! Semantic checks of a parsed spec. No I/O; the first problem found is
//! returned, naming the field and what would be valid.

use super::{Algorithm, BodySpec, CriticInput, LearnerSpec, NoiseSpec, Spec, SpecError, TargetMotion};
use crate::math::PI;

type Check = Result<(), SpecError>;

fn ensure(ok: bool, field: &str, msg: impl FnOnce() -> String) -> Check {
    if ok { Ok(()) } else { Err(SpecError::invalid(field, msg())) }
}

fn positive(v: f64, field: &str) -> Check {
    ensure(v.is_finite() && v > 0.0, field, || format!("must be a finite number > 0, got {v}"))
}

fn non_negative(v: f64, field: &str) -> Check {
    ensure(v.is_finite() && v >= 0.0, field, || format!("must be a finite number >= 0, got {v}"))
}

/// `v` in `(0, hi]`.
fn in_unit(v: f64, hi: f64, field: &str) -> Check {
    ensure(v.is_finite() && v > 0.0 && v <= hi, field, || format!("must lie in (0, {hi}], got {v}"))
}


/// Checks every field and every relation between fields.
pub fn validate(s: &Spec) -> Check {
    validate_world(s)?;
    validate_formation(s)?;
    validate_motion(&s.target_motion, "target_motion", s)?;
    validate_reward(s)?;
    validate_episode(s)?;
    validate_learner(s)?;
    validate_eval(s)?;
    validate_substeps(s)
}

/// Most integration sub-steps per time step a spec may need.
pub const MAX_SUBSTEPS: usize = 1000;

/// The sub-step count the world picks (so nothing tunnels) must stay
/// bounded for the training motion and every eval path, or one step could
/// take hours.
fn validate_substeps(s: &Spec) -> Check {
    let motions = std::iter::once(&s.target_motion).chain(s.eval.paths.iter().map(|p| &p.motion));
    for m in motions {
        let n = crate::sim::substeps_for(&s.world, m);
        let field = if s.world.substeps > 0 { "world.substeps" } else { "world.robot.max_speed" };
        ensure(n <= MAX_SUBSTEPS, field, || {
            format!(
                "needs {n} integration sub-steps per step (fastest body x dt / smallest radius), at most {MAX_SUBSTEPS} are allowed: lower the speeds or dt, or enlarge the radii"
            )
        })?;
    }
    Ok(())
}

fn validate_body(b: &BodySpec, at: &str, must_move: bool) -> Check {
    positive(b.radius, &format!("{at}.radius"))?;
    ensure(b.safe_radius.is_finite() && b.safe_radius >= b.radius, &format!("{at}.safe_radius"), || {
        format!("must be >= radius ({}), got {}", b.radius, b.safe_radius)
    })?;
    positive(b.mass, &format!("{at}.mass"))?;
    non_negative(b.damping, &format!("{at}.damping"))?;
    if must_move {
        positive(b.max_speed, &format!("{at}.max_speed"))?;
        positive(b.max_accel, &format!("{at}.max_accel"))
    } else {
        non_negative(b.max_speed, &format!("{at}.max_speed"))?;
        non_negative(b.max_accel, &format!("{at}.max_accel"))
    }
}

fn validate_world(s: &Spec) -> Check {
    let w = &s.world;
    positive(w.arena_size, "world.arena_size")?;
    // Distances are computed through their squares; the longest in the
    // arena is its diagonal, whose square must be finite, or the first
    // observation of a far obstacle is infinite and training stops on a NaN.
    let diagonal_sq = 2.0 * w.arena_size * w.arena_size;
    ensure(diagonal_sq.is_finite(), "world.arena_size", || {
        format!(
            "{:e} m overflows the simulation's arithmetic: the squared diagonal 2 x arena_size^2 is {diagonal_sq}, not finite; it must stay below about {:.3e} m",
            w.arena_size,
            (f64::MAX / 2.0).sqrt()
        )
    })?;
    ensure(w.dt.is_finite() && w.dt > 0.0 && w.dt <= 1.0, "world.dt", || {
        format!("must lie in (0, 1] s, got {}", w.dt)
    })?;
    ensure(w.robots >= 2 && w.robots <= 64, "world.robots", || {
        format!("encirclement needs 2 to 64 robots (Definition 1: n >= 2), got {}", w.robots)
    })?;
    validate_body(&w.robot, "world.robot", true)?;
    let target_moves = !matches!(s.target_motion, TargetMotion::Stationary);
    validate_body(&w.target, "world.target", target_moves && !s.target_motion.is_scripted())?;
    let o = &w.obstacles;
    ensure(o.count <= 64, "world.obstacles.count", || format!("must be at most 64, got {}", o.count))?;
    positive(o.radius_min, "world.obstacles.radius_min")?;
    ensure(o.radius_max.is_finite() && o.radius_max >= o.radius_min, "world.obstacles.radius_max", || {
        format!("must be >= radius_min ({}), got {} (inverted radius range)", o.radius_min, o.radius_max)
    })?;
    non_negative(o.safe_margin, "world.obstacles.safe_margin")?;
    non_negative(o.min_distance_to_target, "world.obstacles.min_distance_to_target")?;
    let sp = &w.spawn;
    let half = w.arena_size / 2.0;
    ensure(
        sp.target_half_width.is_finite() && sp.target_half_width >= 0.0 && sp.target_half_width + w.target.radius < half,
        "world.spawn.target_half_width",
        || format!("must lie in [0, {}) so the target starts inside the arena, got {}", half - w.target.radius, sp.target_half_width),
    )?;
    ensure(
        sp.robot_distance_min.is_finite() && sp.robot_distance_min > w.robot.radius + w.target.radius,
        "world.spawn.robot_distance_min",
        || format!("must exceed robot + target radius ({}), got {}", w.robot.radius + w.target.radius, sp.robot_distance_min),
    )?;
    ensure(sp.robot_distance_max.is_finite() && sp.robot_distance_max >= sp.robot_distance_min, "world.spawn.robot_distance_max", || {
        format!("must be >= robot_distance_min ({}), got {}", sp.robot_distance_min, sp.robot_distance_max)
    })?;
    non_negative(sp.clearance, "world.spawn.clearance")?;
    // Random placement with rejection needs room: bodies (inflated by half the
    // clearance, obstacles by a robot diameter so robots fit between them) may
    // cover at most a third of the arena.
    let disc = |r: f64| PI * r * r;
    let c = sp.clearance / 2.0;
    let covered = w.robots as f64 * disc(w.robot.radius + c)
        + disc(w.target.radius + c)
        + o.count as f64 * disc(o.radius_max + w.robot.radius * 2.0 + c);
    let area = w.arena_size * w.arena_size;
    ensure(covered <= area / 3.0, "world.obstacles.count", || {
        format!(
            "{} robots, the target and {} obstacles cover {:.3} m^2 of the {:.3} m^2 arena; at most a third ({:.3} m^2) fits random placement: use fewer or smaller bodies or a larger world.arena_size",
            w.robots, o.count, covered, area, area / 3.0
        )
    })?;
    ensure(w.substeps <= 1000, "world.substeps", || format!("must be at most 1000 (0 = automatic), got {}", w.substeps))
}

fn validate_formation(s: &Spec) -> Check {
    let f = &s.formation;
    positive(f.rho_star, "formation.rho_star")?;
    ensure(f.rho_star < s.world.arena_size / 2.0, "formation.rho_star", || {
        format!("must be smaller than half the arena ({} m), got {}", s.world.arena_size / 2.0, f.rho_star)
    })?;
    positive(f.omega_star, "formation.omega_star")
}

fn validate_motion(m: &TargetMotion, at: &str, s: &Spec) -> Check {
    let half = s.world.arena_size / 2.0;
    let r = s.world.target.radius;
    let fits = |cx: f64, cy: f64, ex: f64, ey: f64, field: &str| {
        ensure(cx.abs() + ex + r <= half && cy.abs() + ey + r <= half, field, || {
            format!("the path leaves the arena ([-{half}, {half}] on both axes)")
        })
    };
    match *m {
        TargetMotion::Stationary => Ok(()),
        TargetMotion::RandomVelocity { resample_every } => {
            ensure(resample_every >= 1, &format!("{at}.resample_every"), || "must be at least 1 step".into())
        }
        TargetMotion::Circle { centre, radius, period } => {
            positive(radius, &format!("{at}.radius"))?;
            positive(period, &format!("{at}.period"))?;
            fits(centre.0, centre.1, radius, radius, &format!("{at}.centre"))
        }
        TargetMotion::FigureEight { centre, half_width, half_height, period } => {
            positive(half_width, &format!("{at}.half_width"))?;
            positive(half_height, &format!("{at}.half_height"))?;
            positive(period, &format!("{at}.period"))?;
            fits(centre.0, centre.1, half_width, half_height, &format!("{at}.centre"))
        }
        TargetMotion::Learned => Ok(()),
    }
}

fn validate_reward(s: &Spec) -> Check {
    let r = &s.reward;
    for (name, v) in [("k1", r.k1), ("k2", r.k2), ("k3", r.k3), ("k4", r.k4), ("k5", r.k5), ("k6", r.k6), ("k7", r.k7)] {
        non_negative(v, &format!("reward.{name}"))?;
    }
    for (i, a) in r.alpha.iter().enumerate() {
        non_negative(*a, &format!("reward.alpha[{i}]"))?;
    }
    positive(r.term_max, "reward.term_max")?;
    ensure(r.collision_min.is_finite() && r.collision_min <= 0.0, "reward.collision_min", || {
        format!("must be a finite number <= 0, got {}", r.collision_min)
    })?;
    positive(r.phi_gate_rho_error, "reward.phi_gate_rho_error")?;
    in_unit(r.omega_gate_phi_error, PI, "reward.omega_gate_phi_error")?;
    non_negative(r.escape_distance, "reward.escape_distance")
}

fn validate_episode(s: &Spec) -> Check {
    let e = &s.episode;
    ensure(e.episodes >= 1, "episode.episodes", || "must be at least 1".into())?;
    ensure(e.steps >= 1 && e.steps <= 100_000, "episode.steps", || format!("must lie in [1, 100000], got {}", e.steps))?;
    // Step counters (the noise decay, the replay, the time limits of a
    // cluster) are u64: a training length beyond them would wrap.
    ensure((e.episodes as u64).checked_mul(e.steps as u64).is_some(), "episode.episodes", || {
        format!("{} episodes x episode.steps {} env steps overflows u64 (at most {}): lower it", e.episodes, e.steps, u64::MAX)
    })?;
    let t = &e.terminate;
    in_unit(t.rho, s.formation.rho_star, "episode.terminate.rho")?;
    in_unit(t.phi, PI, "episode.terminate.phi")?;
    positive(t.omega, "episode.terminate.omega")
}

fn validate_learner(s: &Spec) -> Check {
    validate_learner_spec(&s.learner, "learner")?;
    let Some(t) = &s.target_learner else { return Ok(()) };
    ensure(s.target_motion.is_learned(), "target_learner", || {
        format!(
            "is set, but the target does not learn: {}, so no learner would ever use it; leave it out, or set target_motion: Learned",
            how_the_target_moves(&s.target_motion)
        )
    })?;
    validate_learner_spec(t, "target_learner")?;
    // Only robots read robots (PAPER.md, "The centralised critic"): the
    // target's critic is independent whatever a learner's `critic_input`.
    // `AllActions` on the target alone would promise otherwise and is
    // refused; beside a centralised `learner` it is what a copy of that
    // learner carries (an override into `target_learner` starts from one),
    // and means what it means on a shared learner: the robots' critics.
    ensure(t.critic_input == CriticInput::OwnAction || s.learner.critic_input == CriticInput::AllActions, "target_learner.critic_input", || {
        "AllActions while learner.critic_input is OwnAction: the target's critic is independent (only the robots' critics see the robots' actions, PAPER.md, \"The centralised critic\"), so it would change nothing; use OwnAction".into()
    })
}

/// How a target that does not learn moves, for messages.
fn how_the_target_moves(m: &TargetMotion) -> &'static str {
    match m {
        TargetMotion::Stationary => "it is stationary (target_motion: Stationary)",
        TargetMotion::RandomVelocity { .. } => "it moves by a rule, at random velocities (target_motion: RandomVelocity)",
        TargetMotion::Circle { .. } | TargetMotion::FigureEight { .. } => "it is scripted, on a path (target_motion: Circle or FigureEight)",
        TargetMotion::Learned => "it learns",
    }
}

/// One learner's fields, named under `at` (`learner` or `target_learner`):
/// every check is on the learner alone, so the target's learner gets the
/// robots' checks and nothing relates the two.
fn validate_learner_spec(l: &LearnerSpec, at: &str) -> Check {
    let f = |name: &str| format!("{at}.{name}");
    ensure(!l.hidden.is_empty() && l.hidden.iter().all(|&h| (1..=4096).contains(&h)), &f("hidden"), || {
        format!("must list 1 or more layer widths in [1, 4096], got {:?}", l.hidden)
    })?;
    in_unit(l.actor_lr, 1.0, &f("actor_lr"))?;
    in_unit(l.critic_lr, 1.0, &f("critic_lr"))?;
    ensure(l.gamma.is_finite() && (0.0..1.0).contains(&l.gamma), &f("gamma"), || {
        format!("must lie in [0, 1), got {}", l.gamma)
    })?;
    in_unit(l.tau, 1.0, &f("tau"))?;
    ensure(l.batch_size >= 1, &f("batch_size"), || "must be at least 1".into())?;
    ensure(l.buffer_capacity >= l.batch_size, &f("buffer_capacity"), || {
        format!("must be >= batch_size ({}), got {}", l.batch_size, l.buffer_capacity)
    })?;
    if let Some(w) = l.warmup {
        ensure(w >= l.batch_size && w <= l.buffer_capacity, &f("warmup"), || {
            format!("must lie in [batch_size, buffer_capacity] = [{}, {}], got {w}", l.batch_size, l.buffer_capacity)
        })?;
    }
    non_negative(l.actor_preact_l2, &f("actor_preact_l2"))?;
    if let Algorithm::Td3(t) = l.algorithm {
        non_negative(t.policy_noise, &f("algorithm.policy_noise"))?;
        non_negative(t.noise_clip, &f("algorithm.noise_clip"))?;
        ensure(t.policy_delay >= 1, &f("algorithm.policy_delay"), || {
            "must be at least 1 (critic updates per actor update; 1 updates the actor every step)".into()
        })?;
    }
    match l.noise {
        NoiseSpec::Gaussian { sigma_start, sigma_end, .. } => {
            non_negative(sigma_start, &f("noise.sigma_start"))?;
            non_negative(sigma_end, &f("noise.sigma_end"))
        }
        NoiseSpec::OrnsteinUhlenbeck { theta, sigma_start, sigma_end, .. } => {
            positive(theta, &f("noise.theta"))?;
            non_negative(sigma_start, &f("noise.sigma_start"))?;
            non_negative(sigma_end, &f("noise.sigma_end"))
        }
    }
}

fn validate_eval(s: &Spec) -> Check {
    let e = &s.eval;
    ensure(e.episodes >= 1, "eval.episodes", || "must be at least 1".into())?;
    let steps = e.steps.unwrap_or(s.episode.steps);
    ensure(steps >= 1, "eval.steps", || "must be at least 1".into())?;
    ensure(e.success_window >= 1 && e.success_window <= steps, "eval.success_window", || {
        format!("must lie in [1, eval steps = {steps}], got {}", e.success_window)
    })?;
    for (i, p) in e.paths.iter().enumerate() {
        let at = format!("eval.paths[{i}]");
        ensure(!p.name.is_empty() && p.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'), &format!("{at}.name"), || {
            format!("must be a non-empty name of letters, digits and '_', got {:?}", p.name)
        })?;
        ensure(e.paths[..i].iter().all(|q| q.name != p.name), &format!("{at}.name"), || {
            format!("duplicate path name {:?}", p.name)
        })?;
        ensure(!p.motion.is_learned() || s.target_motion.is_learned(), &format!("{at}.motion"), || {
            "`Learned` needs a learned target in training (target_motion: Learned)".into()
        })?;
        validate_motion(&p.motion, &format!("{at}.motion"), s)?;
    }
    Ok(())
}
