//! The learners: DDPG and TD3 behind one trait, their replay buffer,
//! exploration noise and policy files, plus the Pendulum-v1 learning check
//! and the update benchmark.

pub mod bench;
pub mod build;
pub mod ddpg;
pub mod learner;
pub mod noise;
pub mod pendulum;
pub mod policy_file;
pub mod pool;
pub mod replay;
pub mod td3;
#[cfg(test)]
mod tests;

pub use ddpg::{DdpgAgent, DdpgConfig, UpdateStats};
pub use learner::{AgentDims, Learner, LearnerDiagnostics, LearnerError, PeerTargets};
pub use pool::UpdatePool;
pub use noise::{Noise, NoiseConfig, NoiseProcess};
pub use replay::{ReplayBuffer, Transition};
pub use td3::{Td3Agent, Td3Config, Td3Stats};
