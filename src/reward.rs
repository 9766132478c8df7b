//! Reward shaping with priorities (Section 4.2, eqs. 16-20) and the Sim III
//! target terms (Section 5.3, eqs. 21-22). One function per equation.
//!
//! Errors enter as magnitudes: the paper writes `-k e + max(r)`, which only
//! stays in the stated range [0, max] for |e|; we clamp at 0 so a large error
//! pays nothing rather than a negative amount.

use crate::formation::RobotPolar;
use crate::spec::RewardSpec;

/// The four terms of eq. 20 for one robot and their weighted sum.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    pub collision: f64,
    pub rho: f64,
    pub phi: f64,
    pub omega: f64,
    /// Eq. 22 (Sim III only, else 0).
    pub target: f64,
    pub total: f64,
}

/// Eq. 16: r_c = -k1 sum_k [(D_i + D_k) - |p_i - p_k|]^2 over every body and
/// obstacle k inside the safe distance (`overlaps` are those bracketed
/// distances, all >= 0), clamped below at `floor` (-20 by default).
pub fn collision_reward(overlaps: impl Iterator<Item = f64>, k1: f64, floor: f64) -> f64 {
    let sum: f64 = overlaps.map(|o| o * o).sum();
    (-k1 * sum).max(floor)
}

/// `max - k |e|`, kept in [0, max].
fn bounded_linear(e: f64, k: f64, max: f64) -> f64 {
    (max - k * e.abs()).clamp(0.0, max)
}

/// Eq. 17: r_rho = -k2 |e_rho| + max(r_rho) while the collision counter is at
/// most `rho_gate_max_contacts`, else 0 (gate only when `priority`).
pub fn radius_reward(e_rho: f64, collision_counter: u32, r: &RewardSpec) -> f64 {
    let open = !r.priority || collision_counter <= r.rho_gate_max_contacts;
    if open { bounded_linear(e_rho, r.k2, r.term_max) } else { 0.0 }
}

/// Eq. 18: r_phi = -k3 |e_phi| + max(r_phi) while |e_rho| <= 0.05 max(e_rho)
/// (`phi_gate_rho_error`), else 0 (gate only when `priority`).
pub fn phase_reward(e_phi: f64, e_rho: f64, r: &RewardSpec) -> f64 {
    let open = !r.priority || e_rho.abs() <= r.phi_gate_rho_error;
    if open { bounded_linear(e_phi, r.k3, r.term_max) } else { 0.0 }
}

/// Eq. 19: r_omega = -k4 |e_omega| + max(r_omega) while |e_phi| <= pi/12
/// (`omega_gate_phi_error`), else 0 (gate only when `priority`).
pub fn angular_velocity_reward(e_omega: f64, e_phi: f64, r: &RewardSpec) -> f64 {
    let open = !r.priority || e_phi.abs() <= r.omega_gate_phi_error;
    if open { bounded_linear(e_omega, r.k4, r.term_max) } else { 0.0 }
}

/// Eq. 20: r_i = alpha1 r_c + alpha2 r_rho + alpha3 r_phi + alpha4 r_omega.
pub fn robot_reward(p: &RobotPolar, overlaps: impl Iterator<Item = f64>, collision_counter: u32, r: &RewardSpec) -> RewardTerms {
    let collision = collision_reward(overlaps, r.k1, r.collision_min);
    let rho = radius_reward(p.e_rho, collision_counter, r);
    let phi = phase_reward(p.e_phi, p.e_rho, r);
    let omega = angular_velocity_reward(p.e_omega, p.e_phi, r);
    let [a1, a2, a3, a4] = r.alpha;
    RewardTerms { collision, rho, phi, omega, target: 0.0, total: a1 * collision + a2 * rho + a3 * phi + a4 * omega }
}

/// Eq. 21, the target's escape reward: r_e = k5 sum_i (|p_t - p_i| - d_e),
/// kept in [-max, max]. The paper's "+ max(r^e)" offset is read as the
/// dangerous distance d_e that makes staying close a punishment ("the target
/// will be punished if it stays within the dangerous distance").
pub fn escape_reward(distances: impl Iterator<Item = f64>, r: &RewardSpec) -> f64 {
    let s: f64 = distances.map(|d| d - r.escape_distance).sum();
    (r.k5 * s).clamp(-r.term_max, r.term_max)
}

/// The Sim III target's reward per step: its own collision penalty (eq. 16,
/// weighted by alpha_1 like the robots') plus the escape reward (eq. 21), from
/// the target's safe-distance `overlaps` and its `distances` to every robot.
pub fn target_reward(overlaps: impl Iterator<Item = f64>, distances: impl Iterator<Item = f64>, r: &RewardSpec) -> f64 {
    r.alpha[0] * collision_reward(overlaps, r.k1, r.collision_min) + escape_reward(distances, r)
}

/// Eq. 22, robot i's reward on the target's state:
/// r_i^t = -k6 |p_i - p_t| - k7 |v_t|.
pub fn target_state_reward(distance: f64, target_speed: f64, r: &RewardSpec) -> f64 {
    -r.k6 * distance - r.k7 * target_speed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::PI;

    fn spec(priority: bool) -> RewardSpec {
        RewardSpec { priority, ..RewardSpec::default() }
    }

    #[test]
    fn eq16_collision_penalty_by_hand_and_floor() {
        // overlaps 0.05 and 0.02: -2000 (0.0025 + 0.0004) = -5.8
        let r = collision_reward([0.05, 0.02].into_iter(), 2000.0, -20.0);
        assert!((r + 5.8).abs() < 1e-12);
        assert_eq!(collision_reward([0.1, 0.1].into_iter(), 2000.0, -20.0), -20.0);
        assert_eq!(collision_reward(std::iter::empty(), 2000.0, -20.0), 0.0);
    }

    #[test]
    fn eq17_radius_reward_gate_open_and_closed() {
        let r = spec(true);
        assert!((radius_reward(0.1, 0, &r) - 18.0).abs() < 1e-12);
        assert!((radius_reward(-0.1, 1, &r) - 18.0).abs() < 1e-12, "counter <= 1 keeps the gate open");
        assert_eq!(radius_reward(0.1, 2, &r), 0.0);
        assert!((radius_reward(0.1, 2, &spec(false)) - 18.0).abs() < 1e-12, "flat reward has no gate");
        assert_eq!(radius_reward(5.0, 0, &r), 0.0, "clamped at 0");
    }

    #[test]
    fn eq18_phase_reward_gate_open_and_closed() {
        let r = spec(true);
        let want = 20.0 - 20.0 / PI * 0.5;
        assert!((phase_reward(0.5, 0.05, &r) - want).abs() < 1e-12);
        assert_eq!(phase_reward(0.5, 0.051, &r), 0.0);
        assert!((phase_reward(-0.5, 0.3, &spec(false)) - want).abs() < 1e-12);
    }

    #[test]
    fn eq19_angular_velocity_reward_gate_open_and_closed() {
        let r = spec(true);
        assert!((angular_velocity_reward(-0.75, PI / 12.0, &r) - 15.0).abs() < 1e-12);
        assert_eq!(angular_velocity_reward(-0.75, PI / 12.0 + 1e-9, &r), 0.0);
        assert!((angular_velocity_reward(0.75, 1.0, &spec(false)) - 15.0).abs() < 1e-12);
    }

    #[test]
    fn eq20_weighted_sum() {
        let mut r = spec(false);
        r.alpha = [2.0, 1.0, 0.5, 0.25];
        let p = RobotPolar { e_rho: 0.1, e_phi: 0.0, e_omega: 0.0, ..RobotPolar::default() };
        let t = robot_reward(&p, [0.05].into_iter(), 0, &r);
        assert!((t.collision + 5.0).abs() < 1e-12);
        assert!((t.total - (2.0 * -5.0 + 18.0 + 0.5 * 20.0 + 0.25 * 20.0)).abs() < 1e-12);
    }

    #[test]
    fn eq21_escape_reward_signs_and_clamp() {
        let r = spec(true);
        assert!((escape_reward([0.3, 0.4].into_iter(), &r) - 5.0 * (-0.2 - 0.1)).abs() < 1e-12);
        assert_eq!(escape_reward([3.0; 4].into_iter(), &r), 20.0);
    }

    #[test]
    fn target_reward_is_weighted_eq16_plus_eq21_by_hand() {
        let r = RewardSpec { alpha: [2.0, 1.0, 1.0, 1.0], ..spec(true) };
        // eq. 16: -2000 * 0.05^2 = -5, weighted by 2; eq. 21: 5 * (0.3 - 0.5 + 0.9 - 0.5) = 1.
        let v = target_reward([0.05].into_iter(), [0.3, 0.9].into_iter(), &r);
        assert!((v - (2.0 * -5.0 + 1.0)).abs() < 1e-12, "{v}");
    }

    #[test]
    fn eq22_target_state_reward_by_hand() {
        let r = spec(true);
        assert!((target_state_reward(0.25, 0.2, &r) - (-1.25 - 1.0)).abs() < 1e-12);
    }
}
