use serde::{Deserialize, Serialize};

/// How the target moves (Sections 5.1-5.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum TargetMotion {
    /// Sim I: the target never moves.
    Stationary,
    /// Sim II training: every `resample_every` steps a desired velocity is drawn
    /// uniformly in the disc of radius `world.target.max_speed`; the target
    /// accelerates toward it with at most `world.target.max_accel` ("the
    /// velocity vector of the target is randomly generated, but the
    /// acceleration of the target is limited"). Near a wall the desired
    /// velocity is turned inward.
    RandomVelocity {
        /// Steps between two desired-velocity draws.
        resample_every: usize,
    },
    /// Sim II test path: a circle of `radius` m around `centre` (m), one lap
    /// every `period` s, counter-clockwise, starting at angle 0.
    Circle { centre: (f64, f64), radius: f64, period: f64 },
    /// Sim II test path, the "infinity" shape (lemniscate of Gerono):
    /// x = cx + half_width sin(2 pi t / T), y = cy + half_height sin(4 pi t / T).
    FigureEight { centre: (f64, f64), half_width: f64, half_height: f64, period: f64 },
    /// Sim III: the target is a DDPG learner of its own (rewards eqs. 16 + 21).
    Learned,
}

impl TargetMotion {
    /// Whether the target is a learner of its own (Sim III).
    pub fn is_learned(&self) -> bool {
        matches!(self, TargetMotion::Learned)
    }

    /// Whether the path is scripted (position is a function of time).
    pub fn is_scripted(&self) -> bool {
        matches!(self, TargetMotion::Circle { .. } | TargetMotion::FigureEight { .. })
    }
}
