//! The one place where transcendental functions are called, and a small 2-D
//! vector type for the simulator.
//!
//! std's `f64::{sin, exp, atan2, ...}` call the platform libm, whose results
//! differ between CPUs (glibc picks FMA variants at load time). The `libm`
//! crate is plain Rust and gives the same bits everywhere, so every computing
//! path goes through these wrappers. `sqrt` is exactly rounded by IEEE 754 and
//! is safe in std form.

use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

pub const PI: f64 = core::f64::consts::PI;
pub const TAU: f64 = core::f64::consts::TAU;

#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}
#[inline]
pub fn tanhf(x: f32) -> f32 {
    libm::tanhf(x)
}
#[inline]
pub fn expf(x: f32) -> f32 {
    libm::expf(x)
}
#[inline]
pub fn lnf(x: f32) -> f32 {
    libm::logf(x)
}
#[inline]
pub fn sqrtf(x: f32) -> f32 {
    x.sqrt()
}

/// Wraps an angle to `[0, 2*pi)`.
pub fn wrap_2pi(a: f64) -> f64 {
    let r = a - TAU * libm::floor(a / TAU);
    if r >= TAU { 0.0 } else { r }
}

/// Wraps an angle to `[-pi, pi)`.
pub fn wrap_pi(a: f64) -> f64 {
    wrap_2pi(a + PI) - PI
}

/// A 2-D vector in metres (positions), m/s (velocities) or m/s^2.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub const ZERO: Vec2 = Vec2 { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Vec2 { x, y }
    }
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the 3-D cross product (positive when `o` is
    /// counter-clockwise of `self`).
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm_sq(self) -> f64 {
        self.dot(self)
    }
    pub fn norm(self) -> f64 {
        self.norm_sq().sqrt()
    }
    /// The angle of the vector in `(-pi, pi]`.
    pub fn angle(self) -> f64 {
        atan2(self.y, self.x)
    }
    pub fn from_angle(a: f64) -> Self {
        Vec2::new(cos(a), sin(a))
    }
    /// Rotates by +90 degrees.
    pub fn perp(self) -> Self {
        Vec2::new(-self.y, self.x)
    }
    /// This vector scaled so that its norm is at most `max`.
    pub fn clamp_norm(self, max: f64) -> Self {
        let n = self.norm();
        if n > max && n > 0.0 { self * (max / n) } else { self }
    }
    /// The unit vector, or zero for the zero vector.
    pub fn normalized(self) -> Self {
        let n = self.norm();
        if n > 0.0 { self / n } else { Vec2::ZERO }
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}
impl AddAssign for Vec2 {
    fn add_assign(&mut self, o: Vec2) {
        self.x += o.x;
        self.y += o.y;
    }
}
impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}
impl SubAssign for Vec2 {
    fn sub_assign(&mut self, o: Vec2) {
        self.x -= o.x;
        self.y -= o.y;
    }
}
impl Mul<f64> for Vec2 {
    type Output = Vec2;
    fn mul(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
}
impl Div<f64> for Vec2 {
    type Output = Vec2;
    fn div(self, s: f64) -> Vec2 {
        Vec2::new(self.x / s, self.y / s)
    }
}
impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_angles_in_range() {
        for a in [-7.0, -PI, -0.1, 0.0, 0.1, PI, TAU, 13.0] {
            let w = wrap_2pi(a);
            assert!((0.0..TAU).contains(&w), "{a} -> {w}");
            let p = wrap_pi(a);
            assert!((-PI..PI).contains(&p), "{a} -> {p}");
            assert!((sin(w) - sin(a)).abs() < 1e-12);
        }
    }

    #[test]
    fn clamp_norm_limits_length_and_keeps_direction() {
        let v = Vec2::new(3.0, 4.0).clamp_norm(1.0);
        assert!((v.norm() - 1.0).abs() < 1e-15);
        assert!((v.x - 0.6).abs() < 1e-15);
        assert_eq!(Vec2::new(0.1, 0.0).clamp_norm(1.0), Vec2::new(0.1, 0.0));
    }
}
