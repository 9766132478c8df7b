//! Feasibility of a spec under its own dynamics: can the objectives of
//! Definition 1 be met at all with these speed and acceleration limits, in
//! this many steps? Reported by `encircle check`; warnings, never errors.

use crate::math::PI;
use crate::spec::{Spec, TargetMotion};
use std::fmt;

/// One line of the feasibility report.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub ok: bool,
    pub topic: &'static str,
    pub detail: String,
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {:<22} {}", if self.ok { "ok  " } else { "WARN" }, self.topic, self.detail)
    }
}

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

/// Every feasibility finding for `spec`.
pub fn feasibility(spec: &Spec) -> Vec<Finding> {
    let mut out = Vec::new();
    let n = spec.world.robots;
    out.push(Finding {
        ok: n >= 3,
        topic: "robot count",
        detail: if n >= 3 {
            format!("{n} robots can enclose the target")
        } else {
            format!("{n} robots cannot enclose the target: enclosure (the target inside the robots' convex hull) needs at least 3")
        },
    });
    let r = &spec.world.robot;
    let (rho, w) = (spec.formation.rho_star, spec.formation.omega_star);
    let vt = target_top_speed(spec);
    let dt = spec.world.dt;
    let steps = spec.episode.steps;

    let tangential = w * rho;
    out.push(Finding {
        ok: tangential + vt <= r.max_speed,
        topic: "orbit speed",
        detail: format!(
            "omega* x rho* = {w} x {rho} = {tangential:.3} m/s (+ target up to {vt:.3} m/s) vs robot max speed {} m/s{}",
            r.max_speed,
            if tangential + vt <= r.max_speed {
                String::new()
            } else {
                format!(": e_omega cannot reach 0; the fastest orbit on the ring is {:.3} rad/s", ((r.max_speed - vt).max(0.0)) / rho)
            }
        ),
    });

    let c = r.damping / r.mass;
    let centripetal = w * w * rho;
    let needed = (centripetal * centripetal + (c * tangential) * (c * tangential)).sqrt();
    out.push(Finding {
        ok: needed <= r.max_accel,
        topic: "orbit acceleration",
        detail: format!(
            "holding the ring at omega* needs omega*^2 rho* = {centripetal:.3} m/s^2 centripetal (+ damping {:.3}) = {needed:.3} m/s^2 vs robot max acceleration {} m/s^2{}",
            c * tangential,
            r.max_accel,
            if needed <= r.max_accel {
                String::new()
            } else {
                format!(": the fastest circular orbit of radius rho* is about {:.3} rad/s", (r.max_accel / rho).sqrt())
            }
        ),
    });

    let sp = &spec.world.spawn;
    let worst = (sp.robot_distance_max - rho).max(rho - sp.robot_distance_min).max(0.0);
    let reachable = reach(spec, steps);
    out.push(Finding {
        ok: worst <= reachable,
        topic: "reach the ring",
        detail: format!(
            "robots start up to {worst:.3} m from the rho* ring; in {steps} steps x {dt} s = {:.1} s a robot covers at most {reachable:.3} m",
            steps as f64 * dt
        ),
    });

    let moving = !matches!(spec.target_motion, TargetMotion::Stationary) || !spec.eval.paths.is_empty();
    if moving {
        out.push(Finding {
            ok: vt < r.max_speed,
            topic: "target vs robot speed",
            detail: format!("target top speed {vt:.3} m/s vs robot max speed {} m/s{}", r.max_speed, if vt < r.max_speed { "" } else { ": the target can outrun the robots" }),
        });
    }

    let best_omega = (((r.max_speed - vt).max(0.0)) / rho).min((r.max_accel / rho).sqrt());
    let t = &spec.episode.terminate;
    if t.enabled {
        let can = w - best_omega <= t.omega;
        out.push(Finding {
            ok: can,
            topic: "early termination",
            detail: if can {
                format!("|e_omega| < {} rad/s is reachable", t.omega)
            } else {
                format!("|e_omega| >= {:.3} rad/s at best, above the threshold {} rad/s: episodes never end early", w - best_omega, t.omega)
            },
        });
    }

    let laps = w * steps as f64 * dt / (2.0 * PI);
    out.push(Finding {
        ok: laps >= 0.25,
        topic: "episode length",
        detail: format!("an episode lasts {:.1} s = {laps:.2} laps at omega*", steps as f64 * dt),
    });

    let warmup = spec.learner.warmup.unwrap_or(spec.learner.buffer_capacity);
    let total = spec.episode.episodes as u64 * steps as u64;
    out.push(Finding {
        ok: (warmup as u64) < total,
        topic: "learner warm-up",
        detail: format!(
            "updates start after {warmup} transitions per learner; training collects at most {total}{}",
            if (warmup as u64) < total { "" } else { ": no update would ever run" }
        ),
    });

    if matches!(spec.target_motion, TargetMotion::Stationary) && spec.world.target.max_speed > 0.0 {
        out.push(Finding { ok: true, topic: "target limits", detail: "the target is stationary: its max speed and acceleration are unused".into() });
    }
    out
}
