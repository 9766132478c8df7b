use crate::math::{angle, wrap_2pi, Pos2, Vec2, PI, TAU};
use crate::sim::WorldState;
use crate::spec::FormationSpec;

/// Robot i in the target body frame B (Fig. 2), its neighbours and errors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotPolar {
    /// Distance to the target, m.
    pub rho: f64,
    /// Bearing from the target in [0, 2 pi), rad.
    pub phi: f64,
    /// Angular velocity around the (possibly moving) target, rad/s.
    pub omega: f64,
    /// Delta_i of eq. 2: gap to the clockwise neighbour, rad.
    pub gap_behind: f64,
    /// Delta of the counter-clockwise neighbour: gap ahead of robot i, rad.
    pub gap_ahead: f64,
    /// Robot index of the clockwise (previous) angular neighbour.
    pub pred: usize,
    /// Robot index of the counter-clockwise (next) angular neighbour.
    pub succ: usize,
    /// e_rho = rho - rho* (eq. 3a), m.
    pub e_rho: f64,
    /// e_phi = phi - phi_bar (eq. 3c), rad: see [`phase_error`].
    pub e_phi: f64,
    /// e_omega = omega - omega* (eq. 3b), rad/s.
    pub e_omega: f64,
}

/// The formation of all robots at one instant.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FormationState {
    /// Indexed by robot (learner) index, not by angular order.
    pub robots: Vec<RobotPolar>,
    /// Robot indices sorted counter-clockwise by phi (Fig. 2 numbering).
    pub order: Vec<usize>,
    /// The largest angular gap, rad.
    pub max_gap: f64,
    /// Whether the target lies strictly inside the robots' convex hull.
    pub enclosed: bool,
}

/// Target-frame polar coordinates q_i = (rho_i, phi_i) of a robot at `p`
/// around a target at `target` (Section 3.1): phi in [0, 2 pi).
pub fn polar(p: Pos2, target: Pos2) -> (f64, f64) {
    let r = p - target;
    (r.norm(), wrap_2pi(angle(r)))
}

/// d(phi)/dt of a robot at relative position `r` with relative velocity
/// `v_rel` (both relative to the target), rad/s; 0 at the target itself.
pub fn angular_velocity(r: Vec2, v_rel: Vec2) -> f64 {
    let rho2 = r.norm_squared();
    if rho2 > 0.0 { r.perp(&v_rel) / rho2 } else { 0.0 }
}

/// Eq. 2 for one robot: Delta_i = phi_i - phi_{i-1}, plus 2 pi for the first
/// robot in counter-clockwise order (whose predecessor is robot n).
pub fn spacing(phi: f64, phi_prev: f64, first: bool) -> f64 {
    if first { phi - phi_prev + TAU } else { phi - phi_prev }
}

/// Eq. 2 for robots already sorted counter-clockwise by phi. The spacings
/// satisfy eq. 1 (sum = 2 pi) by construction.
pub fn spacings(sorted_phi: &[f64], out: &mut [f64]) {
    let n = sorted_phi.len();
    for i in 0..n {
        out[i] = spacing(sorted_phi[i], sorted_phi[(i + n - 1) % n], i == 0);
    }
}

/// Eq. 3c's phase error e_phi = phi_i - phi_bar_i with the desired phase
/// phi_bar_i midway between the two angular neighbours:
/// e_phi = (Delta_ahead - Delta_behind) / 2. All e_phi = 0 exactly when all
/// spacings equal 2 pi / n; positive means robot i should advance (CCW).
pub fn phase_error(gap_behind: f64, gap_ahead: f64) -> f64 {
    (gap_ahead - gap_behind) / 2.0
}

/// Measures the formation (polar coordinates, eq. 2 spacings, eq. 3 errors,
/// enclosure) into `out`, reusing its storage.
pub fn measure(s: &WorldState, f: &FormationSpec, out: &mut FormationState) {
    let n = s.robots.len();
    out.robots.resize(n, RobotPolar::default());
    out.order.clear();
    out.order.extend(0..n);
    for (i, b) in s.robots.iter().enumerate() {
        let (rho, phi) = polar(b.pos, s.target.pos);
        let r = b.pos - s.target.pos;
        let omega = angular_velocity(r, b.vel - s.target.vel);
        out.robots[i] = RobotPolar { rho, phi, omega, e_rho: rho - f.rho_star, e_omega: omega - f.omega_star, ..RobotPolar::default() };
    }
    // Counter-clockwise order; ties broken by index so the order is total.
    let robots = &out.robots;
    out.order.sort_by(|&a, &b| robots[a].phi.total_cmp(&robots[b].phi).then(a.cmp(&b)));
    let mut max_gap: f64 = 0.0;
    for k in 0..n {
        let i = out.order[k];
        let pred = out.order[(k + n - 1) % n];
        let succ = out.order[(k + 1) % n];
        let behind = spacing(out.robots[i].phi, out.robots[pred].phi, k == 0);
        let r = &mut out.robots[i];
        r.pred = pred;
        r.succ = succ;
        r.gap_behind = behind;
        max_gap = max_gap.max(behind);
    }
    for i in 0..n {
        let succ = out.robots[i].succ;
        let ahead = out.robots[succ].gap_behind;
        let r = &mut out.robots[i];
        r.gap_ahead = ahead;
        r.e_phi = phase_error(r.gap_behind, ahead);
    }
    out.max_gap = max_gap;
    // A point is strictly inside the convex hull of points around it exactly
    // when no angular gap reaches pi (and no robot sits on the target).
    out.enclosed = n >= 3 && max_gap < PI && out.robots.iter().all(|r| r.rho > 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Body, WorldState};

    fn body(x: f64, y: f64, vx: f64, vy: f64) -> Body {
        Body { pos: Pos2::new(x, y), vel: Vec2::new(vx, vy), radius: 0.05, safe_radius: 0.1, mass: 1.0 }
    }

    fn state(robots: Vec<Body>, target: Body) -> WorldState {
        WorldState { robots, target, obstacles: vec![], time: 0.0 }
    }

    #[test]
    fn polar_coordinates_and_ccw_angle() {
        let (rho, phi) = polar(Pos2::new(0.0, -0.5), Pos2::origin());
        assert!((rho - 0.5).abs() < 1e-15);
        assert!((phi - 1.5 * PI).abs() < 1e-15);
    }

    #[test]
    fn spacings_sum_to_two_pi_eq1() {
        let phis = [0.3, 1.0, 4.0, 6.0];
        let mut d = [0.0; 4];
        spacings(&phis, &mut d);
        assert!((d[0] - (0.3 - 6.0 + TAU)).abs() < 1e-15);
        assert!((d[2] - 3.0).abs() < 1e-15);
        assert!((d.iter().sum::<f64>() - TAU).abs() < 1e-12);
    }

    #[test]
    fn angular_velocity_of_a_ccw_orbit_relative_to_a_moving_target() {
        // Robot at (0.25, 0) relative to the target, moving with the target plus 0.375 m/s tangentially.
        let w = angular_velocity(Vec2::new(0.25, 0.0), Vec2::new(0.0, 0.375));
        assert!((w - 1.5).abs() < 1e-12);
        let mut f = FormationState::default();
        let s = state(vec![body(1.25, 0.0, 0.3, 0.375), body(0.75, 0.0, 0.3, 0.0), body(1.0, 0.25, 0.3, 0.0)], body(1.0, 0.0, 0.3, 0.0));
        measure(&s, &FormationSpec::default(), &mut f);
        assert!((f.robots[0].omega - 1.5).abs() < 1e-12);
        assert!(f.robots[1].omega.abs() < 1e-12);
    }

    #[test]
    fn equal_spacing_gives_zero_phase_errors_and_encloses() {
        let n = 4;
        let robots = (0..n)
            .map(|i| {
                let a = 0.2 + TAU * i as f64 / n as f64;
                body(0.25 * crate::math::cos(a), 0.25 * crate::math::sin(a), 0.0, 0.0)
            })
            .collect();
        let mut f = FormationState::default();
        measure(&state(robots, body(0.0, 0.0, 0.0, 0.0)), &FormationSpec::default(), &mut f);
        for r in &f.robots {
            assert!(r.e_phi.abs() < 1e-12);
            assert!(r.e_rho.abs() < 1e-12);
            assert!((r.gap_behind - PI / 2.0).abs() < 1e-12);
        }
        assert!(f.enclosed);
        assert_eq!(f.robots[0].succ, 1);
        assert_eq!(f.robots[0].pred, 3);
    }

    #[test]
    fn hand_computed_phase_error_and_open_formation() {
        // Bearings 0, 90, 180 degrees: robot at 90 has gaps 90 behind and 90 ahead,
        // robot at 0 has 180 behind (from 180) and 90 ahead.
        let robots = vec![body(1.0, 0.0, 0.0, 0.0), body(0.0, 1.0, 0.0, 0.0), body(-1.0, 0.0, 0.0, 0.0)];
        let mut f = FormationState::default();
        measure(&state(robots, body(0.0, 0.0, 0.0, 0.0)), &FormationSpec::default(), &mut f);
        assert!(f.robots[1].e_phi.abs() < 1e-12);
        assert!((f.robots[0].e_phi - (PI / 2.0 - PI) / 2.0).abs() < 1e-12);
        assert!((f.robots[2].e_phi - (PI - PI / 2.0) / 2.0).abs() < 1e-12);
        assert!(!f.enclosed, "a gap of exactly pi leaves the target on the hull");
        assert_eq!(f.order, vec![0, 1, 2]);
    }

    #[test]
    fn two_robots_never_enclose_and_phase_error_is_pi_minus_gap() {
        let robots = vec![body(1.0, 0.0, 0.0, 0.0), body(0.0, 1.0, 0.0, 0.0)];
        let mut f = FormationState::default();
        measure(&state(robots, body(0.0, 0.0, 0.0, 0.0)), &FormationSpec::default(), &mut f);
        assert!(!f.enclosed);
        assert!((f.robots[1].e_phi - (PI - PI / 2.0)).abs() < 1e-12);
    }
}
