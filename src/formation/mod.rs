//! The encirclement formation in the target's polar frame (Section 3.1,
//! eqs. 1-3) and the local observations built from it.

mod observation;
mod polar;

pub use observation::{robot_obs_bounds, robot_obs_dim, robot_observation, target_obs_bounds, target_obs_dim, target_observation, ObsScale};
pub use polar::{angular_velocity, measure, phase_error, polar, spacing, spacings, FormationState, RobotPolar};
