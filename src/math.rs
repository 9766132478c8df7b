//! The one place where transcendental functions are called, and the 2-D
//! vector and point types of the simulator (nalgebra's) with the few
//! operations on them that need those functions.
//!
//! std's `f64::{sin, exp, atan2, ...}` call the platform libm, whose results
//! differ between CPUs (glibc picks FMA variants at load time). The `libm`
//! crate is plain Rust and gives the same bits everywhere, so every computing
//! path goes through these wrappers. `sqrt` is exactly rounded by IEEE 754 and
//! is safe in std form.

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

/// Base-10 logarithm (libm: the same bits on every CPU).
pub fn log10(x: f64) -> f64 {
    libm::log10(x)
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

/// A 2-D displacement (m), velocity (m/s) or acceleration (m/s^2):
/// nalgebra's. The operations the simulator uses from it are bit for bit
/// what hand-written f64 code gives: `+ - * /` and negation element by
/// element, `dot` as `x0*y0 + x1*y1`, `perp` (the 2-D cross product) as
/// `x0*y1 - x1*y0`, `norm` as the IEEE-exact square root of `0 + dot`, and
/// `cap_magnitude(max)` scaling by `max / norm` only when the norm exceeds
/// `max` (every caller's `max` is non-negative). Nothing is fused: Rust
/// never contracts a multiply and an add into an FMA.
pub type Vec2 = nalgebra::Vector2<f64>;

/// A position in the arena, m: nalgebra's point, whose difference is a
/// [`Vec2`] and which moves by one, element by element (its `.coords` is
/// the same pair as a vector from the origin).
pub type Pos2 = nalgebra::Point2<f64>;

/// The angle of `v` in `(-pi, pi]`, through libm. nalgebra's angles and
/// rotations reach their float functions through num-traits, which other
/// crates of this build compile with std: the platform's `atan2` and
/// `sin_cos`, whose bits differ between CPUs.
pub fn angle(v: Vec2) -> f64 {
    atan2(v.y, v.x)
}

/// The unit vector at angle `a`, through libm's `cos` and `sin`.
pub fn from_angle(a: f64) -> Vec2 {
    Vec2::new(cos(a), sin(a))
}

/// `v` turned by +90 degrees, by swapping its components: nalgebra's
/// `Rotation2` would multiply by `cos(pi/2)` (6.1e-17, not 0) and change
/// the bits.
pub fn quarter_turn(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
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

    /// The nalgebra operations `Vec2` relies on give the bits of the plain
    /// f64 expressions they replace, on values where rounding shows.
    #[test]
    fn nalgebra_vector_ops_are_the_plain_f64_expressions() {
        let (a, b) = (Vec2::new(0.1, -0.7), Vec2::new(1.0 / 3.0, 2.0f64.sqrt()));
        let same = |x: f64, y: f64| assert_eq!(x.to_bits(), y.to_bits());
        same(a.dot(&b), a.x * b.x + a.y * b.y);
        same(a.perp(&b), a.x * b.y - a.y * b.x);
        same(a.norm(), (a.x * a.x + a.y * a.y).sqrt());
        same(a.norm_squared(), a.x * a.x + a.y * a.y);
        let c = (a * 0.3 - b / 7.0 + -a).cap_magnitude(0.05);
        let (ux, uy) = (a.x * 0.3 - b.x / 7.0 + -a.x, a.y * 0.3 - b.y / 7.0 + -a.y);
        let n = (ux * ux + uy * uy).sqrt();
        same(c.x, ux * (0.05 / n));
        same(c.y, uy * (0.05 / n));
        assert_eq!(Vec2::new(0.1, 0.0).cap_magnitude(1.0), Vec2::new(0.1, 0.0));
        assert_eq!(Vec2::zeros().cap_magnitude(0.0), Vec2::zeros());
        // The contact probe's unit vector, and the point operations.
        let u = a.try_normalize(0.0).unwrap_or_default();
        same(u.x, a.x / a.norm());
        same(u.y, a.y / a.norm());
        assert_eq!(Vec2::zeros().try_normalize(0.0).unwrap_or_default(), Vec2::zeros());
        let (p, q) = (Pos2::new(0.25, -1.5), Pos2::new(1.0 / 7.0, 0.3));
        let d = p - q;
        same(d.x, p.x - q.x);
        same(d.y, p.y - q.y);
        let mut r = p;
        r += b * 0.01;
        same(r.x, p.x + b.x * 0.01);
        same(r.y, p.y + b.y * 0.01);
    }

    #[test]
    fn quarter_turn_is_exact_and_counter_clockwise() {
        let v = Vec2::new(0.3, -0.4);
        assert_eq!(quarter_turn(v), Vec2::new(0.4, 0.3));
        assert_eq!(v.perp(&quarter_turn(v)), v.norm_squared());
    }
}
