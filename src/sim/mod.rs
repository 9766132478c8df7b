//! The 2-D arena: disc bodies with second-order holonomic dynamics,
//! collisions, random layouts and target motion.

mod body;
mod collision;
mod dynamics;
mod spawn;
mod target_motion;
mod world;

pub use body::{Body, Obstacle};
pub use collision::{resolve_contacts, safe_overlap};
pub use dynamics::integrate;
pub use spawn::{spawn_layout, Layout, SpawnError};
pub use target_motion::{path_pose, top_speed, RandomVelocityDriver};
pub use world::{substeps_for, Who, World, WorldState};
