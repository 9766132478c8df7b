//! Experiment specs: RON types that mirror the file one to one, their
//! validation (no I/O) and loading (file name and `line:column` in errors).

mod episode;
mod error;
mod eval;
mod formation;
mod learner;
mod load;
mod overrides;
mod reward;
mod spec;
mod splice;
mod target;
mod validate;
mod world;

pub use episode::{EpisodeSpec, TerminationSpec};
pub use error::{OfSpec, SpecError};
pub use eval::{EvalPathSpec, EvalSpec};
pub use formation::FormationSpec;
pub use learner::{ActorOutput, Algorithm, CriticInput, LearnerSpec, NoiseBound, NoiseSpec, Td3Spec};
pub use load::{load_file, load_file_with, parse_str, parse_unvalidated, to_ron_string};
pub use overrides::{apply as apply_override, parse_with_overrides, Override};
pub use reward::{CollisionGateScope, RewardSpec};
pub use spec::Spec;
pub use target::TargetMotion;
pub use validate::validate;
pub use world::{BodySpec, ObstacleSpec, SpawnSpec, WorldSpec};
