//! The one matrix kernel every network pass uses.
//!
//! Determinism contract: every output element `C[r][j]` has its own
//! accumulator, initialised to `init[j]` (or `0.0`), to which the products
//! `A[r][t] * B[t][j]` are added for `t = 0, 1, ..., kdim-1` in that order,
//! each product rounded to f32 and then added (no FMA, no reassociation).
//! The register tiles only decide *which* independent accumulators live in
//! registers together, so SSE2, AVX2 and AVX-512 builds give the same bits.

/// Rows per register tile.
const TR: usize = 4;
/// Columns per register tile: two vector registers per row for the vector
/// width the build targets (SSE2 baseline 8, AVX2 16, AVX-512 32). Only
/// speed depends on this choice, never the result.
#[cfg(not(any(target_feature = "avx2", target_feature = "avx512f")))]
const TC: usize = 8;
#[cfg(all(target_feature = "avx2", not(target_feature = "avx512f")))]
const TC: usize = 16;
#[cfg(target_feature = "avx512f")]
const TC: usize = 32;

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
/// `init = None` starts every accumulator at `0.0`.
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
) {
    if rows == 0 || cols == 0 {
        return;
    }
    // Validate every index the unchecked loops below touch.
    assert!(cols <= ldc, "gemm: ldc < cols");
    assert!(c.len() >= (rows - 1) * ldc + cols, "gemm: C too short");
    if kdim > 0 {
        assert!(
            a.data.len() > (rows - 1) * a.rs + (kdim - 1) * a.ts,
            "gemm: A too short"
        );
        assert!(b.len() >= boff + (kdim - 1) * ldb + cols, "gemm: B too short");
    }
    if let Some(i) = init {
        assert!(i.len() >= cols, "gemm: init too short");
    }
    // SAFETY: all indices below are bounded by the asserts above.
    unsafe {
        let mut r0 = 0;
        while r0 + TR <= rows {
            let mut j0 = 0;
            while j0 + TC <= cols {
                tile::<TR, TC>(r0, j0, kdim, a, b, boff, ldb, init, c, ldc);
                j0 += TC;
            }
            while j0 + 4 <= cols {
                tile::<TR, 4>(r0, j0, kdim, a, b, boff, ldb, init, c, ldc);
                j0 += 4;
            }
            while j0 < cols {
                tile::<TR, 1>(r0, j0, kdim, a, b, boff, ldb, init, c, ldc);
                j0 += 1;
            }
            r0 += TR;
        }
        while r0 < rows {
            let mut j0 = 0;
            while j0 + TC <= cols {
                tile::<1, TC>(r0, j0, kdim, a, b, boff, ldb, init, c, ldc);
                j0 += TC;
            }
            while j0 < cols {
                tile::<1, 1>(r0, j0, kdim, a, b, boff, ldb, init, c, ldc);
                j0 += 1;
            }
            r0 += 1;
        }
    }
}

/// One `R x C` register tile at `(r0, j0)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn tile<const R: usize, const C: usize>(
    r0: usize,
    j0: usize,
    kdim: usize,
    a: Strided<'_>,
    b: &[f32],
    boff: usize,
    ldb: usize,
    init: Option<&[f32]>,
    c: &mut [f32],
    ldc: usize,
) {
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
        let bp = b.as_ptr().add(boff + j0);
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
                *crow.add(jj) = row[jj];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_matches_naive_in_order() {
        let (rows, cols, kdim) = (7usize, 19usize, 13usize);
        let a: Vec<f32> = (0..rows * kdim).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013).collect();
        let b: Vec<f32> = (0..kdim * cols).map(|i| ((i * 53 % 97) as f32 - 48.0) * 0.021).collect();
        let init: Vec<f32> = (0..cols).map(|j| j as f32 * 0.1 - 0.5).collect();
        let mut c = vec![0.0; rows * cols];
        gemm(rows, cols, kdim, Strided { data: &a, rs: kdim, ts: 1 }, &b, 0, cols, Some(&init), &mut c, cols);
        for r in 0..rows {
            for j in 0..cols {
                let mut s = init[j];
                for t in 0..kdim {
                    s += a[r * kdim + t] * b[t * cols + j];
                }
                assert_eq!(s.to_bits(), c[r * cols + j].to_bits());
            }
        }
        // Transposed A (as used for weight gradients).
        let mut c2 = vec![0.0; kdim * cols];
        // A'[r][t] = a[t*kdim + r]  with r < kdim, t < rows; B = rows x cols
        let bb: Vec<f32> = (0..rows * cols).map(|i| ((i * 7 % 31) as f32 - 15.0) * 0.05).collect();
        gemm(kdim, cols, rows, Strided { data: &a, rs: 1, ts: kdim }, &bb, 0, cols, None, &mut c2, cols);
        for r in 0..kdim {
            for j in 0..cols {
                let mut s = 0.0f32;
                for t in 0..rows {
                    s += a[t * kdim + r] * bb[t * cols + j];
                }
                assert_eq!(s.to_bits(), c2[r * cols + j].to_bits());
            }
        }
    }
}
