//! The learner a spec's `learner` section names, built with its streams:
//! the one place that maps `learner.algorithm` to an implementation of
//! [`Learner`].

use super::{AgentDims, DdpgAgent, DdpgConfig, Learner, Td3Agent, Td3Config};
use crate::rng::LearnerStreams;
use crate::spec::{Algorithm, LearnerSpec};

/// Learner `index` of an experiment (time step `dt`): DDPG or TD3 as
/// `learner.algorithm` says, initialised and explored from the learner's
/// own `streams` ([`crate::rng::learner_streams`]).
pub fn build_learner(learner: &LearnerSpec, dt: f64, streams: LearnerStreams, dims: AgentDims, index: u32) -> Box<dyn Learner> {
    let ddpg = DdpgConfig::from_learner_spec(learner, dt);
    match learner.algorithm {
        Algorithm::Ddpg => Box::new(DdpgAgent::new(dims, &ddpg, streams, index)),
        Algorithm::Td3(t) => Box::new(Td3Agent::new(dims, &Td3Config::new(ddpg, &t), streams, index)),
    }
}
