//! Every kernel path against the definition: a naive in-order sum.

use super::transpose::{transpose_raw, transpose_raw_avx};
use super::*;

#[test]
fn gemm_matches_naive_in_order_on_every_path() {
    for path in KernelPath::available() {
        // The last four have narrow columns on full row blocks, one with
        // more steps than a transposed panel holds on every path.
        for (rows, cols, kdim) in
            [(7usize, 19usize, 13usize), (64, 64, 64), (9, 67, 5), (1, 1, 1), (64, 2, 64), (64, 1, 300), (130, 3, 70), (100, 6, 9)]
        {
            check_against_naive(path, rows, cols, kdim);
        }
    }
}

/// No products: each element is its start value through the epilogue,
/// and empty operands are fine.
#[test]
fn gemm_without_products_stores_the_start_values() {
    let init = [1.0f32, -2.0, 0.5];
    let mask = [1.0f32, 0.0, 1.0, -1.0, 1.0, 1.0];
    for path in KernelPath::available() {
        let mut c = [9.0f32; 6];
        let a = Strided { data: &[], rs: 0, ts: 1 };
        let b = Matrix { data: &[], ld: 3 };
        let op = Operands { rows: 2, cols: 3, kdim: 0, a, b, init: Some(&init), epi: Epilogue::Relu };
        gemm_on(path, op, MatrixMut { data: &mut c, ld: 3 });
        assert_eq!(c, [1.0, 0.0, 0.5, 1.0, 0.0, 0.5]);
        let epi = Epilogue::PositiveMask { y: &mask, ld: 3 };
        gemm_on(path, Operands { epi, ..op }, MatrixMut { data: &mut c, ld: 3 });
        assert_eq!(c, [1.0, 0.0, 0.5, 0.0, -2.0, 0.5]);
        gemm_on(path, Operands { init: None, epi: Epilogue::Store, ..op }, MatrixMut { data: &mut c, ld: 3 });
        assert_eq!(c, [0.0; 6]);
    }
}

#[test]
#[should_panic(expected = "C too short")]
fn gemm_rejects_sizes_that_would_overflow() {
    let mut c = [0.0f32; 4];
    let (a, b) = (Strided { data: &[1.0], rs: 0, ts: 0 }, Matrix { data: &[1.0; 2], ld: 2 });
    gemm(Operands { rows: usize::MAX / 2, cols: 2, kdim: 1, a, b, init: None, epi: Epilogue::Store }, MatrixMut { data: &mut c, ld: 4 });
}

#[test]
#[should_panic(expected = "source too short")]
fn transpose_rejects_sizes_that_would_overflow() {
    // `(rows - 1) * ld_src + cols` wraps to 1 in unchecked arithmetic, which
    // would pass a one-element source and read far outside it.
    let mut dst = [0.0f32; 4];
    transpose(2, 2, &[0.0], usize::MAX, &mut dst, 2);
}

#[test]
fn transposes_match_the_definition_on_both_block_sizes() {
    for (rows, cols) in [(64usize, 64usize), (2, 64), (33, 64), (13, 7), (1, 1), (0, 5), (17, 40)] {
        let (lds, ldd) = (cols + 3, rows + 5);
        let src: Vec<f32> = (0..rows.max(1) * lds).map(|i| i as f32).collect();
        let want = |i: usize, j: usize| src[i * lds + j];
        let mut a = vec![-1.0f32; cols.max(1) * ldd];
        let mut b = a.clone();
        // SAFETY: `src` holds `rows * lds >= (rows - 1) * lds + cols` floats
        // and each destination `cols * ldd >= (cols - 1) * ldd + rows`
        // (separate vectors, so no overlap); the AVX copy runs only where
        // `detect` found AVX2 or AVX-512F, both of which imply AVX.
        unsafe {
            transpose_raw(rows, cols, src.as_ptr(), lds, a.as_mut_ptr(), ldd);
            if KernelPath::detect() != KernelPath::Sse2 {
                transpose_raw_avx(rows, cols, src.as_ptr(), lds, b.as_mut_ptr(), ldd);
            } else {
                b.clone_from(&a);
            }
        }
        for j in 0..cols {
            for i in 0..rows {
                assert_eq!(a[j * ldd + i], want(i, j), "sse {rows}x{cols} at {i},{j}");
                assert_eq!(b[j * ldd + i], want(i, j), "avx {rows}x{cols} at {i},{j}");
            }
        }
        // Nothing outside the destination rows is written.
        assert!(a.iter().zip(&b).all(|(x, y)| x == y));
    }
}

fn check_against_naive(path: KernelPath, rows: usize, cols: usize, kdim: usize) {
    let a: Vec<f32> = (0..rows * kdim).map(|i| ((i * 37 % 101) as f32 - 50.0) * 0.013).collect();
    let b: Vec<f32> = (0..kdim * cols).map(|i| ((i * 53 % 97) as f32 - 48.0) * 0.021).collect();
    let init: Vec<f32> = (0..cols).map(|j| j as f32 * 0.1 - 0.5).collect();
    let mut c = vec![0.0; rows * cols];
    let sa = Strided { data: &a, rs: kdim, ts: 1 };
    let op = Operands { rows, cols, kdim, a: sa, b: Matrix { data: &b, ld: cols }, init: Some(&init), epi: Epilogue::Store };
    gemm_on(path, op, MatrixMut { data: &mut c, ld: cols });
    for r in 0..rows {
        for j in 0..cols {
            let mut s = init[j];
            for t in 0..kdim {
                s += a[r * kdim + t] * b[t * cols + j];
            }
            assert_eq!(s.to_bits(), c[r * cols + j].to_bits(), "{path:?} {rows}x{cols}x{kdim}");
        }
    }
    // Transposed A (as used for weight gradients).
    let mut c2 = vec![0.0; kdim * cols];
    // A'[r][t] = a[t*kdim + r]  with r < kdim, t < rows; B = rows x cols
    let bb: Vec<f32> = (0..rows * cols).map(|i| ((i * 7 % 31) as f32 - 15.0) * 0.05).collect();
    let (sa_t, mb) = (Strided { data: &a, rs: 1, ts: kdim }, Matrix { data: &bb, ld: cols });
    let op_t = Operands { rows: kdim, cols, kdim: rows, a: sa_t, b: mb, init: None, epi: Epilogue::Store };
    gemm_on(path, op_t, MatrixMut { data: &mut c2, ld: cols });
    for r in 0..kdim {
        for j in 0..cols {
            let mut s = 0.0f32;
            for t in 0..rows {
                s += a[t * kdim + r] * bb[t * cols + j];
            }
            assert_eq!(s.to_bits(), c2[r * cols + j].to_bits());
        }
    }
    // Epilogues act on the finished sums only.
    let mut relu_c = vec![0.0; rows * cols];
    gemm_on(path, Operands { epi: Epilogue::Relu, ..op }, MatrixMut { data: &mut relu_c, ld: cols });
    let mask: Vec<f32> = (0..rows * cols).map(|i| if i % 3 == 0 { 0.0 } else if i % 3 == 1 { 1.0 } else { -1.0 }).collect();
    let mut masked = vec![0.0; rows * cols];
    let epi = Epilogue::PositiveMask { y: &mask, ld: cols };
    gemm_on(path, Operands { epi, ..op }, MatrixMut { data: &mut masked, ld: cols });
    for i in 0..rows * cols {
        let want = if c[i] > 0.0 { c[i] } else { 0.0 };
        assert_eq!(relu_c[i].to_bits(), want.to_bits(), "{path:?} relu {rows}x{cols}x{kdim} at {i}");
        let want = if mask[i] > 0.0 { c[i] } else { 0.0 };
        assert_eq!(masked[i].to_bits(), want.to_bits(), "{path:?} mask {rows}x{cols}x{kdim} at {i}");
    }
}
