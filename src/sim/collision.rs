//! The collision model.
//!
//! Two separate things, as in the paper: (1) *contacts* are counted and
//! punished against safe radii (eq. 16 and the collision_counter), see
//! [`safe_overlap`]; (2) a *physical response* keeps discs from
//! interpenetrating: after each integration sub-step, overlapping pairs are
//! pushed apart along the line of centres (in proportion to inverse mass;
//! obstacles and infinite-mass targets do not move) and the approaching part
//! of their relative normal velocity is removed (a perfectly inelastic
//! contact, no friction). Walls clamp positions and zero the outward velocity
//! component. Passes run in a fixed order: robot-robot and robot-target pairs,
//! then obstacles, then walls, repeated; the last pass handles only obstacles
//! and walls so no body ends a sub-step inside either. Sub-steps are short
//! enough that no body moves more than half the smallest radius per sub-step,
//! so nothing tunnels.

use super::{Body, Obstacle};
use crate::math::{Pos2, Vec2};

/// How far two safe discs overlap: `D_i + D_k - |p_i - p_k|`; positive (or
/// zero) means a contact in the sense of eq. 16.
pub fn safe_overlap(pos_a: Pos2, safe_a: f64, pos_b: Pos2, safe_b: f64) -> f64 {
    safe_a + safe_b - (pos_a - pos_b).norm()
}

/// Unit normal from `a` to `b`; a fixed direction when the centres coincide.
fn normal(a: Pos2, b: Pos2) -> (Vec2, f64) {
    let d = b - a;
    let n = d.norm();
    if n > 0.0 { (d / n, n) } else { (Vec2::new(1.0, 0.0), 0.0) }
}

/// Whether discs whose radii sum to `r`, centres `d` apart, certainly do
/// not overlap: |d|^2 exceeds r^2 by far more than rounding accounts for,
/// so the exact test below (`r - |d| <= 0` on the correctly rounded norm)
/// would skip them too. It spares far pairs the square root and division,
/// and changes no bit.
fn certainly_apart(d: Vec2, r: f64) -> bool {
    d.norm_squared() > r * r * (1.0 + 1e-9)
}

/// Pushes an overlapping pair apart; whether it changed either body.
fn separate_pair(a: &mut Body, b: &mut Body) -> bool {
    if certainly_apart(b.pos - a.pos, a.radius + b.radius) {
        return false;
    }
    let (n, dist) = normal(a.pos, b.pos);
    let overlap = a.radius + b.radius - dist;
    if overlap <= 0.0 {
        return false;
    }
    let (wa, wb) = inverse_mass_shares(a.mass, b.mass);
    if wa == 0.0 && wb == 0.0 {
        return false;
    }
    a.pos -= n * (overlap * wa);
    b.pos += n * (overlap * wb);
    let vn = (b.vel - a.vel).dot(&n);
    if vn < 0.0 {
        a.vel += n * (vn * wa);
        b.vel -= n * (vn * wb);
    }
    true
}

/// Shares of a correction taken by each body, from inverse masses.
fn inverse_mass_shares(ma: f64, mb: f64) -> (f64, f64) {
    let ia = if ma.is_finite() { 1.0 / ma } else { 0.0 };
    let ib = if mb.is_finite() { 1.0 / mb } else { 0.0 };
    let s = ia + ib;
    if s == 0.0 { (0.0, 0.0) } else { (ia / s, ib / s) }
}

/// Pushes `b` out of `o`; whether it moved.
fn push_out_of_obstacle(b: &mut Body, o: &Obstacle) -> bool {
    if !b.mass.is_finite() || certainly_apart(b.pos - o.pos, o.radius + b.radius) {
        return false;
    }
    let (n, dist) = normal(o.pos, b.pos);
    let overlap = o.radius + b.radius - dist;
    if overlap > 0.0 {
        b.pos += n * overlap;
        let vn = b.vel.dot(&n);
        if vn < 0.0 {
            b.vel -= n * vn;
        }
        return true;
    }
    false
}

/// Keeps `b` inside the walls; whether it moved.
fn keep_in_arena(b: &mut Body, half: f64) -> bool {
    if !b.mass.is_finite() {
        return false;
    }
    let lim = half - b.radius;
    let x = clamp_axis(&mut b.pos.x, &mut b.vel.x, lim);
    let y = clamp_axis(&mut b.pos.y, &mut b.vel.y, lim);
    x || y
}

/// Clamps one coordinate to `[-lim, lim]`, dropping velocity into the
/// wall; whether it was outside.
fn clamp_axis(p: &mut f64, v: &mut f64, lim: f64) -> bool {
    if *p < -lim {
        *p = -lim;
        *v = v.max(0.0);
        true
    } else if *p > lim {
        *p = lim;
        *v = v.min(0.0);
        true
    } else {
        false
    }
}

/// Resolves every overlap among `bodies` (robots, then the target) and
/// against `obstacles` and the walls of the arena `[-half, half]^2`.
/// A pass that moves nothing leaves the state as it found it, so every
/// later pass would too: the loop stops there, with the same bits.
pub fn resolve_contacts(bodies: &mut [Body], obstacles: &[Obstacle], half: f64) {
    const PASSES: usize = 8;
    for _ in 0..PASSES {
        let mut moved = false;
        for i in 0..bodies.len() {
            let (head, tail) = bodies.split_at_mut(i + 1);
            let a = &mut head[i];
            for b in tail.iter_mut() {
                moved |= separate_pair(a, b);
            }
        }
        moved |= obstacles_and_walls(bodies, obstacles, half);
        if !moved {
            return;
        }
    }
    obstacles_and_walls(bodies, obstacles, half);
}

/// One pass over the obstacles and walls; whether it moved any body.
fn obstacles_and_walls(bodies: &mut [Body], obstacles: &[Obstacle], half: f64) -> bool {
    let mut moved = false;
    for b in bodies.iter_mut() {
        for o in obstacles {
            moved |= push_out_of_obstacle(b, o);
        }
        moved |= keep_in_arena(b, half);
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(x: f64, vx: f64) -> Body {
        Body { pos: Pos2::new(x, 0.0), vel: Vec2::new(vx, 0.0), radius: 0.05, safe_radius: 0.1, mass: 1.0 }
    }

    #[test]
    fn overlapping_equal_masses_split_the_correction_and_stop_approaching() {
        let mut bs = [body(0.0, 1.0), body(0.08, -1.0)];
        resolve_contacts(&mut bs, &[], 10.0);
        let d = (bs[1].pos - bs[0].pos).norm();
        assert!((d - 0.1).abs() < 1e-12, "distance {d}");
        assert!((bs[0].pos.x + 0.01).abs() < 1e-12);
        assert!(bs[0].vel.x.abs() < 1e-12 && bs[1].vel.x.abs() < 1e-12);
    }

    #[test]
    fn infinite_mass_does_not_move() {
        let mut t = body(0.0, 0.0);
        t.mass = f64::INFINITY;
        let mut bs = [body(0.05, -0.5), t];
        resolve_contacts(&mut bs, &[], 10.0);
        assert_eq!(bs[1].pos, Pos2::origin());
        assert!((bs[0].pos.x - 0.1).abs() < 1e-12);
        assert!(bs[0].vel.x >= 0.0);
    }

    #[test]
    fn safe_overlap_is_positive_inside_safe_radii() {
        assert!((safe_overlap(Pos2::origin(), 0.1, Pos2::new(0.15, 0.0), 0.1) - 0.05).abs() < 1e-15);
        assert!(safe_overlap(Pos2::origin(), 0.1, Pos2::new(0.25, 0.0), 0.1) < 0.0);
    }
}
