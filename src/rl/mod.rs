//! DDPG: replay buffer, exploration noise, agent, plus the Pendulum-v1
//! learning check and the update benchmark.

pub mod bench;
pub mod ddpg;
pub mod learner;
pub mod noise;
pub mod pendulum;
pub mod pool;
pub mod replay;
#[cfg(test)]
mod tests;

pub use ddpg::{DdpgAgent, DdpgConfig, UpdateStats};
pub use learner::{AgentDims, Learner, LearnerDiagnostics, LearnerError};
pub use pool::UpdatePool;
pub use noise::{Noise, NoiseConfig, NoiseProcess};
pub use replay::{ReplayBuffer, Transition};
