//! The one matrix kernel every network pass uses.
//!
//! Determinism contract: every output element `C[r][j]` has its own
//! accumulator, initialised to `init[j]` (or `0.0`), to which the products
//! `A[r][t] * B[t][j]` are added for `t = 0, 1, ..., kdim-1` in that order,
//! each product rounded to f32 and then added (no FMA, no reassociation).
//! The register tiles only decide *which* independent accumulators live in
//! registers together, so the SSE2, AVX2 and AVX-512 copies of the loops
//! (chosen at run time, see [`KernelPath`]) give the same bits.
//!
//! - Wide output (multiples of 4 columns): `TR x TC` tiles with lanes along
//!   the columns.
//! - Narrow output (the 1- and 2-wide output layers): lanes along the rows,
//!   after transposing a block of `A` where its rows are not side by side.
//! - Finished sums pass through an [`Epilogue`] (ReLU, or the ReLU
//!   derivative as a mask) on their way to memory; it never touches a sum.
//! - Transposes are data movement only, so their instruction set cannot
//!   change a bit either.
//!
//! One concept per file: `dispatch` chooses the path, `operands` names what a
//! call reads and writes and checks its bounds, `gemm` hands a checked call
//! to the `tiles` of that path, `epilogue` says what is stored,
//! `transpose` moves data, and `record` lists calls for the benchmark.

mod dispatch;
mod epilogue;
mod gemm;
mod operands;
mod record;
mod tiles;
mod transpose;
#[cfg(test)]
mod tests;

pub use dispatch::{KernelPath, on_widest};
pub use epilogue::{Epilogue, relu};
pub use gemm::{gemm, gemm_on};
pub use operands::{Matrix, MatrixMut, Operands, Strided};
pub use record::{ALayout, GemmShape, record_calls};
pub use transpose::transpose;
