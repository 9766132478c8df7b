//! Dense networks, Adam and soft target updates (f32, own kernels).
//!
//! See [`mlp`] for the parameter layout and [`kernels`] for the determinism
//! contract of the matrix kernel.

pub mod adam;
pub mod kernels;
pub mod mlp;
#[cfg(test)]
mod tests;

pub use adam::{Adam, AdamConfig};
pub use kernels::KernelPath;
pub use mlp::{Activation, Dense, Mlp, MlpCache, MlpGrads, Rows, soft_update};
