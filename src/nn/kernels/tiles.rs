//! The register-tile loops, one compiled copy per kernel path.
//!
//! All copies are the same generic source; the const parameters choose the
//! tile shape and the `#[target_feature]` wrappers the instruction set, so
//! only speed differs between them (see the contract in [`super`]).
//!
//! Every loop here reads and writes unchecked. They share one safety
//! precondition, called a *checked call* below: `operands::check` passed for
//! `op` and `MatrixMut { data: c, ld: ldc }`, and `op.rows`, `op.cols` and
//! `op.kdim` are all positive. Then every element of `A`, `B`, `init`, the
//! mask and `C` at a row `r < rows`, column `j < cols` and step `t < kdim`
//! lies inside its slice, and each function only touches such elements.
//! `C` is borrowed uniquely, so the stores alias none of the inputs. It
//! travels as a slice and its leading dimension, not as a `&mut MatrixMut`
//! (see `gemm::run_tiles` for why).

use super::epilogue::finish;
use super::operands::{Matrix, Operands};
use super::transpose::{transpose_raw, transpose_raw_avx};

/// The AVX-512 copy of the tile loops. `avx512f` does not imply FMA, and
/// Rust never contracts `a * b + c` on its own, so products are still
/// rounded before they are added.
///
/// # Safety
/// A checked call (see the module header), on a CPU with AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn gemm_avx512<const E: u8>(
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    // SAFETY: passed on from this function's contract; the row block 64
    // takes AVX transposes, and AVX-512F implies AVX.
    unsafe { gemm_tiles::<8, 32, 64, E>(op, c, ldc) }
}

/// The AVX2 copy of the tile loops (no FMA, see [`gemm_avx512`]).
///
/// # Safety
/// A checked call (see the module header), on a CPU with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn gemm_avx2<const E: u8>(
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    // SAFETY: passed on from this function's contract; the row block 32
    // takes AVX transposes, and AVX2 implies AVX.
    unsafe { gemm_tiles::<4, 16, 32, E>(op, c, ldc) }
}

/// Walks `C` (`c`, leading dimension `ldc`) in `TR x TC` tiles, then the
/// ragged right and bottom edges. Columns beyond the last multiple of 4
/// (the 1- and 2-wide output layers) cannot use vector tiles; they are done
/// 16 rows at a time so that 16 independent accumulators keep the scalar
/// adders busy.
///
/// # Safety
/// A checked call (see the module header); if `RB >= 32`, the CPU must
/// support AVX (the narrow columns' transposes use it).
#[inline(always)]
pub(super) unsafe fn gemm_tiles<const TR: usize, const TC: usize, const RB: usize, const E: u8>(
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    let (rows, cols) = (op.rows, op.cols);
    // SAFETY: every tile starts at `r0`, `j0` with `r0 + R <= rows` and
    // `j0 + C <= wide <= cols` (the loop conditions), as `tile` requires;
    // `narrow_columns` gets `wide <= cols` and this call's AVX guarantee.
    unsafe {
        let wide = cols - cols % 4;
        let mut r0 = 0;
        while r0 + TR <= rows {
            let mut j0 = 0;
            while j0 + TC <= wide {
                tile::<TR, TC, E>(r0, j0, op, c, ldc);
                j0 += TC;
            }
            while j0 < wide {
                tile::<TR, 4, E>(r0, j0, op, c, ldc);
                j0 += 4;
            }
            r0 += TR;
        }
        while r0 < rows {
            let mut j0 = 0;
            while j0 + TC <= wide {
                tile::<1, TC, E>(r0, j0, op, c, ldc);
                j0 += TC;
            }
            while j0 < wide {
                tile::<1, 4, E>(r0, j0, op, c, ldc);
                j0 += 4;
            }
            r0 += 1;
        }
        narrow_columns::<RB, E>(wide, op, c, ldc);
    }
}

/// Columns `wide..cols` (fewer than 4: the 1- and 2-wide output layers).
/// Vector lanes run along the rows here, one lane per output element, so
/// each element still has its own accumulator and its own order. That needs
/// `A`'s rows side by side in memory: they are when `a.rs == 1` (weight
/// gradients); when `a.ts == 1` (forward passes, input gradients) a block of
/// `A` is first transposed into a stack panel. Blocks are `RB` rows; other
/// strides and the rows after the last full block take scalar tiles of 16.
///
/// # Safety
/// A checked call with `wide <= cols`; if `RB >= 32`, the CPU must
/// support AVX.
#[inline(always)]
unsafe fn narrow_columns<const RB: usize, const E: u8>(
    wide: usize,
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    let Operands { rows, cols, a, .. } = op;
    // SAFETY: row tiles start at `r0` with `r0 + RB <= rows` and at column
    // `wide`, and cover at most `width = cols - wide` columns (the `_` arm's
    // 3 only when `width >= 3`); they run only when `a.rs == 1` or
    // `a.ts == 1`, as `row_tile` requires, with this call's AVX guarantee.
    // Scalar tiles start at `r + 16 <= rows` or `r < rows`, and at `j0`
    // with `j0 + 2 <= cols` for pairs, `j0 < cols` otherwise.
    unsafe {
        let width = cols - wide;
        let mut r0 = 0;
        if width > 0 && (a.rs == 1 || a.ts == 1) {
            while r0 + RB <= rows {
                match width {
                    1 => row_tile::<RB, 1, E>(r0, wide, op, c, ldc),
                    2 => row_tile::<RB, 2, E>(r0, wide, op, c, ldc),
                    _ => row_tile::<RB, 3, E>(r0, wide, op, c, ldc),
                }
                r0 += RB;
            }
        }
        let mut j0 = wide;
        while j0 < cols {
            let pair = j0 + 2 <= cols;
            let mut r = r0;
            while r + 16 <= rows {
                if pair {
                    tile::<16, 2, E>(r, j0, op, c, ldc);
                } else {
                    tile::<16, 1, E>(r, j0, op, c, ldc);
                }
                r += 16;
            }
            while r < rows {
                if pair {
                    tile::<1, 2, E>(r, j0, op, c, ldc);
                } else {
                    tile::<1, 1, E>(r, j0, op, c, ldc);
                }
                r += 1;
            }
            j0 += if pair { 2 } else { 1 };
        }
    }
}

/// Row block of the SSE2 copy's narrow columns. [`row_tile`] uses AVX
/// transposes from 32 rows on, so the baseline copy must stay below that.
pub(super) const SSE2_ROW_BLOCK: usize = 16;
const _: () = assert!(SSE2_ROW_BLOCK < 32, "the SSE2 copy would run AVX transposes");

/// Floats in [`row_tile`]'s transposed panel (16 KiB of stack).
const PANEL: usize = 64 * 64;

/// Rows `r0..r0 + R` of the `C` narrow columns from `j0`, lanes along the
/// rows: `acc[jj][rr]` is `C[r0 + rr][j0 + jj]` and gets
/// `A[r0 + rr][t] * B[t][j0 + jj]` for `t` ascending, exactly as in [`tile`].
/// With `a.ts == 1` the rows are transposed `PANEL / R` steps of `t` at a
/// time (data movement only).
///
/// # Safety
/// A checked call with `r0 + R <= rows`, `j0 + C <= cols`, `R <= PANEL`,
/// and `a.rs == 1` or `a.ts == 1` (the panel path reads `A` as if
/// `a.ts == 1`); if `R >= 32`, the CPU must support AVX.
#[inline(always)]
unsafe fn row_tile<const R: usize, const C: usize, const E: u8>(
    r0: usize,
    j0: usize,
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    let Operands { kdim, a, b: Matrix { data: b, ld: ldb }, init, epi, .. } = op;
    // SAFETY: by the contract, rows `r0 + rr` (`rr < R`), columns
    // `j0 + jj` (`jj < C`) and steps `t < kdim` index inside `A`, `B`,
    // `init`, the mask and `C`. With `a.rs == 1`, `A[r0 + rr][t]` is
    // `ap[rr + t * a.ts]` from `ap = A[r0][0]`. Otherwise `a.ts == 1`: each
    // transpose reads `A[r0 + i][t0 + j]` (`i < R`, `j < n`,
    // `t0 + n <= kdim`) and writes panel `[j * R + i] < n * R <= PANEL`,
    // so `accumulate_rows` reads only panel floats just written. The AVX
    // transpose runs only for `R >= 32`, covered by the contract.
    unsafe {
        let mut acc = [[0.0f32; R]; C];
        if let Some(i) = init {
            for (jj, lanes) in acc.iter_mut().enumerate() {
                *lanes = [*i.get_unchecked(j0 + jj); R];
            }
        }
        let bp = b.as_ptr().add(j0);
        if a.rs == 1 {
            accumulate_rows::<R, C>(&mut acc, a.data.as_ptr().add(r0), a.ts, kdim, bp, ldb);
        } else {
            let mut panel = [std::mem::MaybeUninit::<f32>::uninit(); PANEL];
            let panel = panel.as_mut_ptr() as *mut f32;
            let steps = PANEL / R;
            let mut t0 = 0;
            while t0 < kdim {
                let n = steps.min(kdim - t0);
                let from = a.data.as_ptr().add(r0 * a.rs + t0);
                // Only the AVX2 and AVX-512 copies reach 32 rows (see
                // `SSE2_ROW_BLOCK`), and they run only where AVX exists.
                if R >= 32 {
                    transpose_raw_avx(R, n, from, a.rs, panel, R);
                } else {
                    transpose_raw(R, n, from, a.rs, panel, R);
                }
                accumulate_rows::<R, C>(&mut acc, panel, R, n, bp.add(t0 * ldb), ldb);
                t0 += n;
            }
        }
        let cp = c.as_mut_ptr();
        for (jj, lanes) in acc.iter().enumerate() {
            for (rr, &v) in lanes.iter().enumerate() {
                *cp.add((r0 + rr) * ldc + j0 + jj) = finish::<E>(epi, r0 + rr, j0 + jj, v);
            }
        }
    }
}

/// `acc[jj][rr] += A(rr, t) * B[t][jj]` for `t = 0..steps` ascending, where
/// `A(rr, t) = ap[rr + t * ts]` and `B[t][jj] = bp[t * ldb + jj]`.
///
/// # Safety
/// For every `t < steps`, `rr < R` and `jj < C`, `ap[rr + t * ts]` must be
/// readable and initialised and `bp[t * ldb + jj]` readable.
#[inline(always)]
unsafe fn accumulate_rows<const R: usize, const C: usize>(
    acc: &mut [[f32; R]; C],
    ap: *const f32,
    ts: usize,
    steps: usize,
    bp: *const f32,
    ldb: usize,
) {
    // SAFETY: the loops read exactly the elements the contract names.
    unsafe {
        for t in 0..steps {
            let arow = ap.add(t * ts);
            let mut av = [0.0f32; R];
            for (rr, v) in av.iter_mut().enumerate() {
                *v = *arow.add(rr);
            }
            for (jj, lanes) in acc.iter_mut().enumerate() {
                let bv = *bp.add(t * ldb + jj);
                for rr in 0..R {
                    lanes[rr] += av[rr] * bv;
                }
            }
        }
    }
}

/// One `R x C` register tile at `(r0, j0)`.
///
/// # Safety
/// A checked call with `r0 + R <= rows` and `j0 + C <= cols`.
#[inline(always)]
unsafe fn tile<const R: usize, const C: usize, const E: u8>(
    r0: usize,
    j0: usize,
    op: Operands<'_>,
    c: &mut [f32],
    ldc: usize,
) {
    let Operands { kdim, a, b: Matrix { data: b, ld: ldb }, init, epi, .. } = op;
    // SAFETY: every access is `init[j]`, `A[r][t]`, `B[t][j]`, `C[r][j]`
    // or (in `finish`) the mask at `(r, j)`, for `r = r0 + rr < rows`,
    // `j = j0 + jj < cols` and `t < kdim`, all inside by the checked call.
    unsafe {
        let mut acc = [[0.0f32; C]; R];
        if let Some(i) = init {
            for row in acc.iter_mut() {
                for jj in 0..C {
                    row[jj] = *i.get_unchecked(j0 + jj);
                }
            }
        }
        let ap = a.data.as_ptr();
        let bp = b.as_ptr().add(j0);
        for t in 0..kdim {
            let brow = bp.add(t * ldb);
            let mut bv = [0.0f32; C];
            for jj in 0..C {
                bv[jj] = *brow.add(jj);
            }
            for (rr, row) in acc.iter_mut().enumerate() {
                let av = *ap.add((r0 + rr) * a.rs + t * a.ts);
                for jj in 0..C {
                    row[jj] += av * bv[jj];
                }
            }
        }
        let cp = c.as_mut_ptr();
        for (rr, row) in acc.iter().enumerate() {
            let crow = cp.add((r0 + rr) * ldc + j0);
            for jj in 0..C {
                *crow.add(jj) = finish::<E>(epi, r0 + rr, j0 + jj, row[jj]);
            }
        }
    }
}
