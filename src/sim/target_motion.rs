//! Target motion that is not learned: scripted test paths (Sim II, Fig. 12)
//! and the random bounded-acceleration motion used in Sim II training.

use crate::math::{cos, sin, Pos2, Vec2, PI};
use crate::rng::{uniform, Stream};
use crate::spec::{BodySpec, TargetMotion};

/// Position and velocity of a scripted path at time `t` (s); `None` for
/// motions that are not scripted.
pub fn path_pose(motion: &TargetMotion, t: f64) -> Option<(Pos2, Vec2)> {
    match *motion {
        TargetMotion::Circle { centre, radius, period } => {
            let w = 2.0 * PI / period;
            let (s, c) = (sin(w * t), cos(w * t));
            Some((
                Pos2::new(centre.0 + radius * c, centre.1 + radius * s),
                Vec2::new(-radius * w * s, radius * w * c),
            ))
        }
        TargetMotion::FigureEight { centre, half_width, half_height, period } => {
            let w = 2.0 * PI / period;
            Some((
                Pos2::new(centre.0 + half_width * sin(w * t), centre.1 + half_height * sin(2.0 * w * t)),
                Vec2::new(half_width * w * cos(w * t), 2.0 * half_height * w * cos(2.0 * w * t)),
            ))
        }
        _ => None,
    }
}

/// The fastest the target moves under `motion`, m/s: the exact maximum of
/// |v| over a scripted path, or the body's speed limit `max_speed` for
/// random and learned motion.
pub fn top_speed(motion: &TargetMotion, max_speed: f64) -> f64 {
    match *motion {
        TargetMotion::Stationary => 0.0,
        TargetMotion::RandomVelocity { .. } | TargetMotion::Learned => max_speed,
        TargetMotion::Circle { radius, period, .. } => 2.0 * PI * radius / period,
        TargetMotion::FigureEight { half_width, half_height, period, .. } => {
            // |v| = w sqrt(A^2 cos^2 wt + 4 B^2 cos^2 2wt) <= w sqrt(A^2 + 4 B^2),
            // reached at t = 0 where both cosines are 1.
            2.0 * PI / period * (half_width * half_width + 4.0 * half_height * half_height).sqrt()
        }
    }
}

/// Sim II training motion: a desired velocity drawn uniformly in the disc of
/// radius v_max every `resample_every` steps, tracked with at most a_max.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomVelocityDriver {
    pub resample_every: usize,
    desired: Vec2,
    steps_left: usize,
}

/// Within this distance of a wall (m) the desired velocity is turned inward.
const WALL_MARGIN: f64 = 0.3;

impl RandomVelocityDriver {
    pub fn new(resample_every: usize) -> Self {
        RandomVelocityDriver { resample_every, desired: Vec2::zeros(), steps_left: 0 }
    }

    pub fn reset(&mut self) {
        self.desired = Vec2::zeros();
        self.steps_left = 0;
    }

    /// The velocity the target tracks now, m/s (a state's motion phase).
    pub fn desired(&self) -> Vec2 {
        self.desired
    }

    /// Steps before the next draw of [`desired`](Self::desired) (0: the
    /// next step draws).
    pub fn steps_left(&self) -> usize {
        self.steps_left
    }

    /// The acceleration command for this step.
    pub fn accel(&mut self, pos: Pos2, vel: Vec2, body: &BodySpec, half: f64, dt: f64, rng: &mut Stream) -> Vec2 {
        if self.steps_left == 0 {
            self.desired = draw_in_disc(rng, body.max_speed);
            self.steps_left = self.resample_every;
        }
        self.steps_left -= 1;
        let lim = half - body.radius - WALL_MARGIN;
        if (pos.x > lim && self.desired.x > 0.0) || (pos.x < -lim && self.desired.x < 0.0) {
            self.desired.x = -self.desired.x;
        }
        if (pos.y > lim && self.desired.y > 0.0) || (pos.y < -lim && self.desired.y < 0.0) {
            self.desired.y = -self.desired.y;
        }
        // Track the desired velocity, compensating damping.
        ((self.desired - vel) / dt + vel * (body.damping / body.mass)).cap_magnitude(body.max_accel)
    }
}

fn draw_in_disc(rng: &mut Stream, r: f64) -> Vec2 {
    loop {
        let v = Vec2::new(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0));
        if v.norm_squared() <= 1.0 {
            return v * r;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_speed_is_the_largest_sampled_path_speed() {
        let paths = [
            TargetMotion::Circle { centre: (0.1, -0.2), radius: 0.5, period: 30.0 },
            TargetMotion::FigureEight { centre: (0.0, 0.0), half_width: 0.6, half_height: 0.3, period: 30.0 },
            TargetMotion::FigureEight { centre: (0.0, 0.0), half_width: 0.2, half_height: 0.5, period: 12.0 },
        ];
        for m in &paths {
            let sampled = (0..30_000).map(|k| path_pose(m, k as f64 * 1e-3).unwrap().1.norm()).fold(0.0, f64::max);
            let top = top_speed(m, 9.9);
            assert!(sampled <= top * (1.0 + 1e-12) && sampled >= top * (1.0 - 1e-6), "{m:?}: sampled {sampled}, top {top}");
        }
        assert_eq!(top_speed(&TargetMotion::Stationary, 9.9), 0.0);
        assert_eq!(top_speed(&TargetMotion::Learned, 0.6), 0.6);
    }

    #[test]
    fn path_velocity_is_the_derivative_of_position() {
        let paths = [
            TargetMotion::Circle { centre: (0.1, -0.2), radius: 0.5, period: 20.0 },
            TargetMotion::FigureEight { centre: (0.0, 0.0), half_width: 0.6, half_height: 0.3, period: 30.0 },
        ];
        for m in &paths {
            for t in [0.0, 1.3, 7.7] {
                let h = 1e-6;
                let (p1, _) = path_pose(m, t - h).unwrap();
                let (p2, _) = path_pose(m, t + h).unwrap();
                let (_, v) = path_pose(m, t).unwrap();
                let fd = (p2 - p1) / (2.0 * h);
                assert!((fd - v).norm() < 1e-6, "{m:?} t={t}: {fd:?} vs {v:?}");
            }
        }
        let (p0, _) = path_pose(&paths[0], 0.0).unwrap();
        assert!((p0 - Pos2::new(0.6, -0.2)).norm() < 1e-12);
    }
}
