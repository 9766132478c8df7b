//! The checked entry point of the matrix kernel.
//!
//! Everything the unchecked tile loops rely on is validated here, once per
//! call, before one compiled copy of the loops (see [`super::tiles`]) runs.

use super::dispatch::KernelPath;
use super::epilogue::{Epilogue, MASK, RELU, STORE, finish};
use super::record::{self, ALayout, GemmShape};
use super::tiles::{SSE2_ROW_BLOCK, gemm_tiles};
#[cfg(target_arch = "x86_64")]
use super::tiles::{gemm_avx2, gemm_avx512};

/// Strided view of the left operand: `A[r][t] = data[r * rs + t * ts]`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub ts: usize,
}

/// `C[r * ldc + j] = init[j] + sum_t A[r][t] * B[boff + t * ldb + j]`
/// for `r < rows`, `j < cols`, `t < kdim` (t ascending).
///
/// `init = None` starts every accumulator at `0.0`; `epi` says what is
/// stored (see [`Epilogue`]).
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    rows: usize,
    cols: usize,
    kdim: usize,
    a: Strided<'_>,
    b: &[f32],
    boff: usize,
    ldb: usize,
    init: Option<&[f32]>,
    c: &mut [f32],
    ldc: usize,
    epi: Epilogue<'_>,
) {
    if record::recording() {
        record::record(GemmShape {
            rows,
            cols,
            kdim,
            a_layout: if a.rs == 0 && a.ts == 0 {
                ALayout::Ones
            } else if a.ts == 1 {
                ALayout::RowMajor
            } else {
                ALayout::ColumnMajor
            },
            init: init.is_some(),
            epilogue: match epi {
                Epilogue::Store => "store",
                Epilogue::Relu => "relu",
                Epilogue::PositiveMask { .. } => "mask",
            },
        });
    }
    gemm_on(KernelPath::current(), rows, cols, kdim, a, b, boff, ldb, init, c, ldc, epi);
}

/// [`gemm`] on an explicit path. Panics if this CPU cannot run `path`.
#[allow(clippy::too_many_arguments)]
pub fn gemm_on(
    path: KernelPath,
    rows: usize,
    cols: usize,
    kdim: usize,
    a: Strided<'_>,
    b: &[f32],
    boff: usize,
    ldb: usize,
    init: Option<&[f32]>,
    c: &mut [f32],
    ldc: usize,
    epi: Epilogue<'_>,
) {
    if rows == 0 || cols == 0 {
        return;
    }
    // Validate every index the unchecked loops below touch (overflowing
    // sizes fail here too rather than wrapping past a check).
    let end = |base: usize, terms: &[(usize, usize)]| {
        terms.iter().try_fold(base, |acc, &(n, stride)| n.checked_mul(stride).and_then(|t| acc.checked_add(t)))
    };
    let fits = |need: Option<usize>, len: usize| need.is_some_and(|n| n <= len);
    assert!(cols <= ldc, "gemm: ldc < cols");
    assert!(fits(end(cols, &[(rows - 1, ldc)]), c.len()), "gemm: C too short");
    if kdim > 0 {
        assert!(fits(end(1, &[(rows - 1, a.rs), (kdim - 1, a.ts)]), a.data.len()), "gemm: A too short");
        assert!(fits(boff.checked_add(cols).and_then(|base| end(base, &[(kdim - 1, ldb)])), b.len()), "gemm: B too short");
    }
    if let Some(i) = init {
        assert!(i.len() >= cols, "gemm: init too short");
    }
    if let Epilogue::PositiveMask { y, ld } = epi {
        assert!(cols <= ld && fits(end(cols, &[(rows - 1, ld)]), y.len()), "gemm: mask too short");
    }
    if kdim == 0 {
        // No products: every element is its start value through the
        // epilogue (the tile loops would offset pointers into empty slices).
        for r in 0..rows {
            for j in 0..cols {
                let v = init.map_or(0.0, |i| i[j]);
                // SAFETY: the mask, if any, was bounds-checked above.
                c[r * ldc + j] = unsafe {
                    match epi {
                        Epilogue::Store => finish::<STORE>(epi, r, j, v),
                        Epilogue::Relu => finish::<RELU>(epi, r, j, v),
                        Epilogue::PositiveMask { .. } => finish::<MASK>(epi, r, j, v),
                    }
                };
            }
        }
        return;
    }
    assert!(
        (path as u8) <= (KernelPath::detect() as u8),
        "gemm: this CPU cannot run the {path:?} kernels"
    );
    let op = Operands { kdim, a, b, boff, ldb, init, ldc, epi };
    // SAFETY: all indices the tile loops touch are bounded by the asserts
    // above, and each path only runs where `detect` found its features.
    unsafe {
        // One compiled copy per path and epilogue kind, so that each stays
        // small enough for LLVM to keep a whole tile in registers.
        macro_rules! on_path {
            ($e:expr) => {
                match path {
                    #[cfg(target_arch = "x86_64")]
                    KernelPath::Avx512 => gemm_avx512::<{ $e }>(rows, cols, op, c),
                    #[cfg(target_arch = "x86_64")]
                    KernelPath::Avx2 => gemm_avx2::<{ $e }>(rows, cols, op, c),
                    _ => gemm_tiles::<4, 8, SSE2_ROW_BLOCK, { $e }>(rows, cols, op, c),
                }
            };
        }
        match epi {
            Epilogue::Store => on_path!(STORE),
            Epilogue::Relu => on_path!(RELU),
            Epilogue::PositiveMask { .. } => on_path!(MASK),
        }
    }
}

/// Everything of one [`gemm`] call but `C` itself and its extent, as the
/// tile loops take it (copied into each; LLVM keeps the fields in registers).
#[derive(Clone, Copy)]
pub(super) struct Operands<'a> {
    pub(super) kdim: usize,
    pub(super) a: Strided<'a>,
    pub(super) b: &'a [f32],
    pub(super) boff: usize,
    pub(super) ldb: usize,
    pub(super) init: Option<&'a [f32]>,
    pub(super) ldc: usize,
    pub(super) epi: Epilogue<'a>,
}
