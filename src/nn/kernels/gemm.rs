//! The checked entry point of the matrix kernel.
//!
//! Everything the unchecked tile loops rely on is validated here, once per
//! call, before one compiled copy of the loops (see [`super::tiles`]) runs.

use super::dispatch::KernelPath;
use super::epilogue::{Epilogue, MASK, RELU, STORE, finish};
use super::operands::{MatrixMut, Operands, check};
use super::record;
use super::tiles::{SSE2_ROW_BLOCK, gemm_tiles};
#[cfg(target_arch = "x86_64")]
use super::tiles::{gemm_avx2, gemm_avx512};

/// `C = op` on the current [`KernelPath`] (see [`Operands`] for the sum
/// and its order).
pub fn gemm(op: Operands<'_>, c: MatrixMut<'_>) {
    record::note(&op);
    gemm_on(KernelPath::current(), op, c);
}

/// [`gemm`] on an explicit path. Panics if this CPU cannot run `path`.
pub fn gemm_on(path: KernelPath, op: Operands<'_>, mut c: MatrixMut<'_>) {
    if op.rows == 0 || op.cols == 0 {
        return;
    }
    check(&op, &c);
    if op.kdim == 0 {
        // SAFETY: `check` just passed for `op` and `c`.
        unsafe { store_start_values(op, &mut c) };
        return;
    }
    assert!(
        (path as u8) <= (KernelPath::detect() as u8),
        "gemm: this CPU cannot run the {path:?} kernels"
    );
    // SAFETY: `check` bounded every index the tile loops touch (and
    // `kdim > 0`, `rows > 0`, `cols > 0` here); the assert above made sure
    // this CPU has `path`'s target features.
    unsafe { run_tiles(path, op, c) }
}

/// No products: every element is its start value through the epilogue (the
/// tile loops would offset pointers into empty slices).
///
/// # Safety
/// [`check`] must have passed for `op` and `c` (it bounds the mask, which
/// `finish` reads unchecked).
unsafe fn store_start_values(op: Operands<'_>, c: &mut MatrixMut<'_>) {
    let Operands { rows, cols, init, epi, .. } = op;
    for r in 0..rows {
        for j in 0..cols {
            let v = init.map_or(0.0, |i| i[j]);
            // SAFETY: `finish` reads only the mask, at `r * ld + j` with
            // `r < rows`, `j < cols`, which `check` bounded (this
            // function's contract).
            c.data[r * c.ld + j] = unsafe {
                match epi {
                    Epilogue::Store => finish::<STORE>(epi, r, j, v),
                    Epilogue::Relu => finish::<RELU>(epi, r, j, v),
                    Epilogue::PositiveMask { .. } => finish::<MASK>(epi, r, j, v),
                }
            };
        }
    }
}

/// Runs the copy of the tile loops for `path` and `op.epi`.
///
/// # Safety
/// [`check`] must have passed for `op` and `c`, with `op.rows`, `op.cols`
/// and `op.kdim` all positive (a *checked call*, as the tile loops say),
/// and this CPU must support `path` (`KernelPath::detect` is at least as
/// wide).
unsafe fn run_tiles(path: KernelPath, op: Operands<'_>, c: MatrixMut<'_>) {
    // The loops take `C` as a slice and its leading dimension rather than a
    // `&mut MatrixMut`: behind that extra reference LLVM spilled about a
    // quarter more vector registers to the stack in the AVX-512 copies.
    let MatrixMut { data: c, ld: ldc } = c;
    // SAFETY: a checked call by this function's contract. Each copy runs
    // only for its own `path`, which the CPU supports; the SSE2 copy needs
    // only the x86-64 baseline, and its row block (`SSE2_ROW_BLOCK < 32`,
    // asserted at compile time) keeps it off the AVX transposes.
    unsafe {
        // One compiled copy per path and epilogue kind, so that each stays
        // small enough for LLVM to keep a whole tile in registers.
        macro_rules! on_path {
            ($e:expr) => {
                match path {
                    #[cfg(target_arch = "x86_64")]
                    KernelPath::Avx512 => gemm_avx512::<{ $e }>(op, c, ldc),
                    #[cfg(target_arch = "x86_64")]
                    KernelPath::Avx2 => gemm_avx2::<{ $e }>(op, c, ldc),
                    _ => gemm_tiles::<4, 8, SSE2_ROW_BLOCK, { $e }>(op, c, ldc),
                }
            };
        }
        match op.epi {
            Epilogue::Store => on_path!(STORE),
            Epilogue::Relu => on_path!(RELU),
            Epilogue::PositiveMask { .. } => on_path!(MASK),
        }
    }
}
