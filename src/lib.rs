//! encircle: a deterministic, config-driven reproduction harness for
//! "Multi-robot Target Encirclement Control with Collision Avoidance via Deep
//! Reinforcement Learning".
//!
//! Every computation that feeds an output file is bit-reproducible: f64
//! physics on nalgebra's 2-D vectors and points (only its element-wise
//! operations, dot products and norms, which are the plain expressions; see
//! [`math`]), f32 networks in loops we own, every transcendental function
//! through [`math`] (the `libm` crate), and one ChaCha8 stream per purpose
//! ([`rng`]).

pub mod codec;
pub mod error;
pub mod math;
pub mod nn;
pub mod rl;
pub mod rng;
pub mod spec;
pub mod stats;
pub mod sim;
pub mod formation;
pub mod reward;
pub mod env;
pub mod baseline;
pub mod check;
pub mod experiment;
pub mod study;
pub mod report;
pub mod plot;
pub mod replay;
pub mod bench;
pub mod run_figures;
pub mod stop;
