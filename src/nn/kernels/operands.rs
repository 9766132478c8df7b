//! What one [`gemm`](fn@super::gemm) call reads and writes, by name.
//!
//! A call has a dozen numbers (three extents, strides, leading dimensions)
//! that are all `usize`; passed positionally, two swapped ones still
//! compile. Named fields make every call site say which is which, and
//! [`check`] holds, in one place, every bound the unchecked tile loops rely
//! on.

use super::epilogue::Epilogue;

/// Strided view of the left operand: `A[r][t] = data[r * rs + t * ts]`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub ts: usize,
}

/// Row-major view of the right operand: `B[t][j] = data[t * ld + j]`. A
/// block of columns of a wider matrix starts at its first column
/// (`&m[first..]`) and keeps the wider matrix's `ld`.
#[derive(Clone, Copy)]
pub struct Matrix<'a> {
    pub data: &'a [f32],
    pub ld: usize,
}

/// Row-major destination: `C[r][j]` is `data[r * ld + j]`; nothing else in
/// `data` is written.
pub struct MatrixMut<'a> {
    pub data: &'a mut [f32],
    pub ld: usize,
}

/// Everything of one [`gemm`](fn@super::gemm) call but its destination:
/// `C[r][j] = epi(init[j] + sum_t A[r][t] * B[t][j])` for `r < rows`,
/// `j < cols`, `t < kdim` (t ascending).
///
/// `init = None` starts every accumulator at `0.0`; `epi` says what is
/// stored (see [`Epilogue`]). `Copy`, so that the tile loops take it by
/// value and LLVM keeps the fields in registers.
#[derive(Clone, Copy)]
pub struct Operands<'a> {
    pub rows: usize,
    pub cols: usize,
    pub kdim: usize,
    pub a: Strided<'a>,
    pub b: Matrix<'a>,
    pub init: Option<&'a [f32]>,
    pub epi: Epilogue<'a>,
}

/// Panics unless every element the tile loops read or write for `op` and
/// `c` lies inside its slice (sizes that would overflow fail too, rather
/// than wrapping past a check). `op.rows` and `op.cols` must be positive;
/// `A` and `B` are only checked when there are products (`kdim > 0`).
pub(super) fn check(op: &Operands<'_>, c: &MatrixMut<'_>) {
    let Operands { rows, cols, kdim, a, b, init, epi } = *op;
    assert!(cols <= c.ld, "gemm: ldc < cols");
    assert!(fits(end(cols, &[(rows - 1, c.ld)]), c.data.len()), "gemm: C too short");
    if kdim > 0 {
        assert!(fits(end(1, &[(rows - 1, a.rs), (kdim - 1, a.ts)]), a.data.len()), "gemm: A too short");
        assert!(fits(end(cols, &[(kdim - 1, b.ld)]), b.data.len()), "gemm: B too short");
    }
    if let Some(i) = init {
        assert!(i.len() >= cols, "gemm: init too short");
    }
    if let Epilogue::PositiveMask { y, ld } = epi {
        assert!(cols <= ld && fits(end(cols, &[(rows - 1, ld)]), y.len()), "gemm: mask too short");
    }
}

/// `base + sum n * stride` over `terms`, or `None` on overflow: one past
/// the last index a strided walk touches.
pub(super) fn end(base: usize, terms: &[(usize, usize)]) -> Option<usize> {
    terms.iter().try_fold(base, |acc, &(n, stride)| n.checked_mul(stride).and_then(|t| acc.checked_add(t)))
}

/// Whether an end index from [`end`] exists and lies within `len`.
pub(super) fn fits(need: Option<usize>, len: usize) -> bool {
    need.is_some_and(|n| n <= len)
}
