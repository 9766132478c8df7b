use crate::math::{Pos2, Vec2};

/// A moving disc: a robot or the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Centre, m.
    pub pos: Pos2,
    /// Velocity, m/s.
    pub vel: Vec2,
    /// Physical radius, m: bodies never overlap by more than numerical noise.
    pub radius: f64,
    /// Safe radius D*, m (eq. 16).
    pub safe_radius: f64,
    /// Mass, kg; `f64::INFINITY` for a body collisions cannot move
    /// (a stationary or scripted target).
    pub mass: f64,
}

/// A static disc obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub pos: Pos2,
    pub radius: f64,
    pub safe_radius: f64,
}
