//! Rows whose outcome the spec or the reward fixes before any robot
//! learns, found by a rule of the claims file ([`FixedIf`]) and explained
//! by a reason computed from the row's group, never typed: a row the spec
//! decides is evidence about the construction, not about the learner, and
//! leaves the verdict table for REPORT.md's "Rows that hold or fail by
//! design".

use super::claims::{FixedIf, Measure, Test};
use super::error::Result;
use super::measure::{window_mean, CellData};
use crate::study::Cell;
use std::collections::BTreeMap;

/// Why `rule` fixes `test` on `group`'s cells, or `None` where it does not.
pub fn fixed_reason(rule: FixedIf, test: &Test, group: &[&Cell], data: &mut BTreeMap<String, CellData>) -> Result<Option<String>> {
    let Some(first) = group.first() else { return Ok(None) };
    match rule {
        FixedIf::OmegaOutOfReach => Ok(omega_out_of_reach(&first.spec)),
        FixedIf::OmegaGateClosed => omega_gate_closed(test, group, data),
    }
}

/// The |e_omega| threshold out of reach on the training motion: the
/// smallest error a robot held on the ring can keep
/// ([`crate::check::omega_error_floor`]) is above it.
fn omega_out_of_reach(spec: &crate::spec::Spec) -> Option<String> {
    let target_speed = crate::sim::top_speed(&spec.target_motion, spec.world.target.max_speed);
    let floor = crate::check::omega_error_floor(spec, target_speed);
    let threshold = spec.episode.terminate.omega;
    if floor <= threshold {
        return None;
    }
    let (w, rho) = (spec.formation.omega_star, spec.formation.rho_star);
    let moving = if target_speed > 0.0 { format!(" with the target moving at up to {target_speed:.3} m/s") } else { String::new() };
    Some(format!(
        "omega* rho* = {w} x {rho} = {:.3} m/s against the robots' top speed {} m/s and acceleration {} m/s^2: a robot on the ring orbits at {:.3} rad/s at most{moving}, so |e_omega| >= {floor:.3} rad/s = {:.2} x its threshold {threshold} rad/s whatever it learns (`encircle check`, orbit speed)",
        w * rho,
        spec.world.robot.max_speed,
        spec.world.robot.max_accel,
        crate::check::fastest_orbit(spec, target_speed),
        floor / threshold,
    ))
}

/// Eq. 19's gate closed at the end: more than half of the group's robots
/// end the test's window of training with a mean |e_phi| above the gate.
fn omega_gate_closed(test: &Test, group: &[&Cell], data: &mut BTreeMap<String, CellData>) -> Result<Option<String>> {
    let spec = &group[0].spec;
    if !spec.reward.priority {
        return Ok(None);
    }
    let Measure::Training { from, to, .. } = test.measure else { return Ok(None) };
    let gate = spec.reward.omega_gate_phi_error;
    let mut ends = Vec::new();
    for c in group {
        let Some(d) = data.get_mut(&c.name) else { continue };
        let Some(robots) = d.robot_curves()? else { continue };
        for r in &robots.robots {
            ends.push(window_mean(r, "final_abs_e_phi", from, to)?);
        }
    }
    let above = ends.iter().filter(|&&e| e > gate).count();
    if ends.is_empty() || 2 * above <= ends.len() {
        return Ok(None);
    }
    let median = crate::stats::quantile(&ends, 0.5)?;
    Ok(Some(format!(
        "eq. 19 pays r_omega only while |e_phi| <= {gate:.3} rad: {above} of {} robots of this group end training ({}-{} % of it) above that, median |e_phi| {median:.3} rad, so the priority reward pays nothing for |e_omega| where the test measures it: the comparison shows the gate, not what priority teaches",
        ends.len(),
        super::format::percent(from),
        super::format::percent(to),
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(file: &str) -> crate::spec::Spec {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        crate::spec::load_file(&root.join(file)).unwrap()
    }

    /// The printed omega* (1.5 rad/s on a 0.5 m ring) is out of reach of a
    /// 0.5 m/s robot in every simulation; the feasible reading's 0.5 rad/s
    /// is not, on the training motion.
    #[test]
    fn the_printed_omega_star_is_out_of_reach_and_the_feasible_one_is_not() {
        for f in ["reproductions/sim1_priority.ron", "reproductions/sim2_moving.ron", "reproductions/sim3_escaping.ron"] {
            let why = omega_out_of_reach(&spec(f)).unwrap_or_else(|| panic!("{f}: printed omega* should be out of reach"));
            assert!(why.contains("x its threshold"), "{why}");
        }
        assert_eq!(omega_out_of_reach(&spec("reproductions/feasible/sim1_priority_feasible.ron")), None);
        let s = spec("reproductions/sim1_priority.ron");
        let floor = crate::check::omega_error_floor(&s, 0.0);
        assert!(floor > 3.0 * s.episode.terminate.omega, "Sim I printed: |e_omega| >= {floor}, several thresholds");
    }
}
