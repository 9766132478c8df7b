//! A classical distributed encirclement controller, the model-based yardstick
//! for the learners. It uses only what a learner observes: the target, the
//! robot itself, its two angular neighbours and the obstacles.
//!
//! Velocity reference in the target frame: a radial PD term toward rho*, a
//! tangential speed rho (omega_ref + k_phi e_phi) that closes the difference
//! of the two angular gaps as in cyclic pursuit (Hafez et al., IEEE TCST 2015),
//! plus the target's velocity. The acceleration tracks it with feed-forward
//! for damping and centripetal acceleration, adds repulsion inside the safe
//! distances, and is saturated at a_max. omega_ref is omega* capped to what
//! the dynamics allow (see [`feasible_omega`]).

use crate::formation::FormationState;
use crate::math::{quarter_turn, Pos2, Vec2};
use crate::sim::WorldState;
use crate::spec::Spec;

/// Gains of the baseline controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaselineGains {
    /// Radial speed per metre of radius error, 1/s.
    pub k_rho: f64,
    /// Extra angular speed per radian of phase error, 1/s.
    pub k_phi: f64,
    /// Velocity-tracking gain, 1/s.
    pub k_vel: f64,
    /// Repulsion (in units of a_max) per safe-radius overlap fraction.
    pub k_repel: f64,
}

impl Default for BaselineGains {
    fn default() -> Self {
        BaselineGains { k_rho: 1.5, k_phi: 0.6, k_vel: 3.0, k_repel: 2.0 }
    }
}

/// The largest orbit rate the robots can hold on the rho* ring, capped at
/// omega*: tangential speed (with the target's top speed added) within 90% of
/// v_max, and centripetal plus damping acceleration within 60% of a_max (the
/// rest is left for corrections).
pub fn feasible_omega(spec: &Spec) -> f64 {
    let r = &spec.world.robot;
    let rho = spec.formation.rho_star;
    let target_speed = crate::check::target_top_speed(spec);
    let by_speed = ((0.9 * r.max_speed - target_speed) / rho).max(0.0);
    // (w^2 rho)^2 + (c/m w rho)^2 <= (0.6 a)^2, solved for w by bisection-free closed form.
    let c = r.damping / r.mass;
    let a = 0.6 * r.max_accel / rho;
    // w^4 + c^2 w^2 - a^2 = 0  =>  w^2 = (-c^2 + sqrt(c^4 + 4 a^2)) / 2
    let w2 = (-c * c + (c * c * c * c + 4.0 * a * a).sqrt()) / 2.0;
    spec.formation.omega_star.min(by_speed).min(w2.max(0.0).sqrt())
}

/// Commanded accelerations for every robot into `out`.
pub fn baseline_accels(s: &WorldState, f: &FormationState, spec: &Spec, gains: &BaselineGains, out: &mut [Vec2]) {
    let omega_ref = feasible_omega(spec);
    for (i, a) in out.iter_mut().enumerate() {
        *a = robot_accel(s, f, spec, gains, omega_ref, i);
    }
}

fn robot_accel(s: &WorldState, f: &FormationState, spec: &Spec, g: &BaselineGains, omega_ref: f64, i: usize) -> Vec2 {
    let rp = &spec.world.robot;
    let me = &s.robots[i];
    let p = &f.robots[i];
    let r = me.pos - s.target.pos;
    let u_r = if p.rho > 0.0 { r / p.rho } else { Vec2::new(1.0, 0.0) };
    let u_t = quarter_turn(u_r);
    let v_max = rp.max_speed;

    let v_rad = (-g.k_rho * p.e_rho).clamp(-v_max, v_max);
    let omega_des = (omega_ref + g.k_phi * p.e_phi).clamp(0.0, 2.0 * omega_ref.max(0.1));
    let v_tan_cap = (v_max * v_max - v_rad * v_rad).max(0.0).sqrt();
    let v_tan = (p.rho * omega_des).min(v_tan_cap);
    let v_des = (s.target.vel + u_r * v_rad + u_t * v_tan).cap_magnitude(v_max);

    let mut a = (v_des - me.vel) * g.k_vel + me.vel * (rp.damping / rp.mass);
    if p.e_rho.abs() < 0.1 {
        a -= u_r * (p.rho * omega_des * omega_des);
    }
    // Repulsion from the bodies a learner sees: target, neighbours, obstacles.
    let mut repel = |pos: Pos2, safe: f64| {
        let d = me.pos - pos;
        let dist = d.norm();
        let reach = me.safe_radius + safe;
        if dist < reach && dist > 0.0 {
            a += d / dist * (g.k_repel * rp.max_accel * (reach - dist) / (reach - me.radius).max(1e-9));
        }
    };
    repel(s.target.pos, s.target.safe_radius);
    for nb in [p.pred, p.succ] {
        if nb != i {
            repel(s.robots[nb].pos, s.robots[nb].safe_radius);
        }
    }
    for o in &s.obstacles {
        repel(o.pos, o.safe_radius);
    }
    a.cap_magnitude(rp.max_accel)
}
