use super::Body;
use crate::math::Vec2;
use crate::spec::BodySpec;

/// One semi-implicit Euler step of the second-order point mass of Section 5
/// ("second-order dynamic models ... control inputs are acceleration vectors"):
///
/// a = clamp(a_cmd, a_max);  v <- v + (a - (c/m) v) dt;  v <- clamp(v, v_max);  p <- p + v dt
///
/// with c the linear velocity damping of Table 1. Returns the applied acceleration.
pub fn integrate(body: &mut Body, accel_cmd: Vec2, params: &BodySpec, dt: f64) -> Vec2 {
    let a = accel_cmd.cap_magnitude(params.max_accel);
    let damping = body.vel * (params.damping / params.mass);
    body.vel = (body.vel + (a - damping) * dt).cap_magnitude(params.max_speed);
    body.pos += body.vel * dt;
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pos2;

    fn body() -> Body {
        Body { pos: Pos2::origin(), vel: Vec2::zeros(), radius: 0.05, safe_radius: 0.1, mass: 1.0 }
    }

    #[test]
    fn acceleration_is_clamped_then_integrated() {
        let p = BodySpec { max_accel: 0.2, max_speed: 1.0, damping: 0.0, ..BodySpec::default() };
        let mut b = body();
        let a = integrate(&mut b, Vec2::new(3.0, 4.0), &p, 0.1);
        assert!((a.norm() - 0.2).abs() < 1e-15);
        assert!((b.vel.x - 0.012).abs() < 1e-15 && (b.vel.y - 0.016).abs() < 1e-15);
        assert!((b.pos.x - 0.0012).abs() < 1e-15);
    }

    #[test]
    fn damping_decays_velocity_and_speed_is_clamped() {
        let p = BodySpec { max_accel: 0.2, max_speed: 0.5, damping: 0.1, mass: 1.0, ..BodySpec::default() };
        let mut b = body();
        b.vel = Vec2::new(0.4, 0.0);
        integrate(&mut b, Vec2::zeros(), &p, 0.1);
        assert!((b.vel.x - 0.4 * (1.0 - 0.01)).abs() < 1e-15);
        b.vel = Vec2::new(2.0, 0.0);
        integrate(&mut b, Vec2::new(1.0, 0.0), &p, 0.1);
        assert!((b.vel.norm() - 0.5).abs() < 1e-15);
    }
}
