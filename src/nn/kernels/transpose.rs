//! Out-of-place matrix transposes.
//!
//! Used for `W` transposed in the input gradients and for the narrow
//! columns' stack panels. Pure data movement, so the instruction set they
//! use cannot change a bit.

use super::dispatch::KernelPath;
use super::operands::{end, fits};

/// `dst[j * ld_dst + i] = src[i * ld_src + j]` for `i < rows`, `j < cols`.
/// Bounds are checked; the copy itself is [`transpose_raw`], or
/// [`transpose_raw_avx`] where the current path has AVX.
pub fn transpose(rows: usize, cols: usize, src: &[f32], ld_src: usize, dst: &mut [f32], ld_dst: usize) {
    if rows == 0 || cols == 0 {
        return;
    }
    assert!(cols <= ld_src && rows <= ld_dst, "transpose: leading dimension too small");
    // Checked sums, so that sizes that would overflow fail here rather than
    // wrapping past the check.
    assert!(fits(end(cols, &[(rows - 1, ld_src)]), src.len()), "transpose: source too short");
    assert!(fits(end(rows, &[(cols - 1, ld_dst)]), dst.len()), "transpose: destination too short");
    // SAFETY: the largest index read is `(rows - 1) * ld_src + cols - 1`
    // and the largest written `(cols - 1) * ld_dst + rows - 1`, both below
    // the slice lengths by the asserts; `src` and `dst` cannot overlap (one
    // is borrowed shared, the other unique).
    unsafe {
        match KernelPath::current() {
            KernelPath::Sse2 => transpose_raw(rows, cols, src.as_ptr(), ld_src, dst.as_mut_ptr(), ld_dst),
            // SAFETY (AVX): `current` is never wider than `detect`, which
            // says `Avx2` only where AVX2 was detected and `Avx512` only
            // where AVX-512F was; each implies AVX (in Rust's target-feature
            // model and on every CPU that has them).
            _ => transpose_raw_avx(rows, cols, src.as_ptr(), ld_src, dst.as_mut_ptr(), ld_dst),
        }
    }
}

/// Unchecked [`transpose`] in 4 x 4 SSE blocks (the x86-64 baseline), then
/// the ragged edges one element at a time. Pure data movement, so the bits
/// are the same on every path.
///
/// # Safety
/// `src[i * ld_src + j]` must be readable and `dst[j * ld_dst + i]`
/// writable for every `i < rows`, `j < cols` (nothing else is touched),
/// and the two ranges must not overlap. With no elements, nothing is
/// dereferenced and the pointers may be anything.
#[inline(always)]
pub(super) unsafe fn transpose_raw(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
    // SAFETY: the 4 x 4 blocks cover rows `i..i + 4 <= r4 <= rows` and
    // columns `j..j + 4 <= c4 <= cols`, the edge loop the rest, so every
    // offset formed is one of the elements the contract lets us touch; the
    // SSE intrinsics need only SSE, part of the x86-64 baseline.
    unsafe {
        let (r4, c4) = (rows - rows % 4, cols - cols % 4);
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_TRANSPOSE4_PS, _mm_loadu_ps, _mm_storeu_ps};
            for i in (0..r4).step_by(4) {
                for j in (0..c4).step_by(4) {
                    let s = src.add(i * ld_src + j);
                    let mut x0 = _mm_loadu_ps(s);
                    let mut x1 = _mm_loadu_ps(s.add(ld_src));
                    let mut x2 = _mm_loadu_ps(s.add(2 * ld_src));
                    let mut x3 = _mm_loadu_ps(s.add(3 * ld_src));
                    _MM_TRANSPOSE4_PS(&mut x0, &mut x1, &mut x2, &mut x3);
                    let d = dst.add(j * ld_dst + i);
                    _mm_storeu_ps(d, x0);
                    _mm_storeu_ps(d.add(ld_dst), x1);
                    _mm_storeu_ps(d.add(2 * ld_dst), x2);
                    _mm_storeu_ps(d.add(3 * ld_dst), x3);
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let (r4, c4) = (0, 0);
        for i in 0..rows {
            let from = if i < r4 { c4 } else { 0 };
            for j in from..cols {
                *dst.add(j * ld_dst + i) = *src.add(i * ld_src + j);
            }
        }
    }
}

/// [`transpose_raw`] in 8 x 8 AVX blocks (unpack, shuffle, lane permute),
/// with the strips left over done by [`transpose_raw`].
///
/// # Safety
/// As for [`transpose_raw`], and the CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
pub(super) unsafe fn transpose_raw_avx(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
    use std::arch::x86_64::*;
    // SAFETY: the 8 x 8 blocks load and store rows `i..i + 8 <= r8 <= rows`
    // of columns `j..j + 8 <= c8 <= cols`: elements of the contract's
    // ranges. The strips are the remaining elements of those same ranges,
    // so they meet `transpose_raw`'s contract (see below for their starts).
    // AVX is this function's own requirement.
    unsafe {
        let (r8, c8) = (rows - rows % 8, cols - cols % 8);
        for i in (0..r8).step_by(8) {
            for j in (0..c8).step_by(8) {
                let s = src.add(i * ld_src + j);
                let r: [__m256; 8] = std::array::from_fn(|k| _mm256_loadu_ps(s.add(k * ld_src)));
                let t0 = _mm256_unpacklo_ps(r[0], r[1]);
                let t1 = _mm256_unpackhi_ps(r[0], r[1]);
                let t2 = _mm256_unpacklo_ps(r[2], r[3]);
                let t3 = _mm256_unpackhi_ps(r[2], r[3]);
                let t4 = _mm256_unpacklo_ps(r[4], r[5]);
                let t5 = _mm256_unpackhi_ps(r[4], r[5]);
                let t6 = _mm256_unpacklo_ps(r[6], r[7]);
                let t7 = _mm256_unpackhi_ps(r[6], r[7]);
                let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
                let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
                let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
                let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
                let out = [
                    _mm256_permute2f128_ps::<0x20>(u0, u4),
                    _mm256_permute2f128_ps::<0x20>(u1, u5),
                    _mm256_permute2f128_ps::<0x20>(u2, u6),
                    _mm256_permute2f128_ps::<0x20>(u3, u7),
                    _mm256_permute2f128_ps::<0x31>(u0, u4),
                    _mm256_permute2f128_ps::<0x31>(u1, u5),
                    _mm256_permute2f128_ps::<0x31>(u2, u6),
                    _mm256_permute2f128_ps::<0x31>(u3, u7),
                ];
                let d = dst.add(j * ld_dst + i);
                for (k, v) in out.into_iter().enumerate() {
                    _mm256_storeu_ps(d.add(k * ld_dst), v);
                }
            }
        }
        // Right strip (rows 0..r8, cols c8..) and bottom strip (rows r8..).
        // A strip may be empty, and then its start can lie past the end of
        // the matrix (e.g. row `rows` of a source with `ld_src > cols`):
        // `wrapping_add` forms that address without `add`'s in-bounds
        // requirement, and an empty strip never dereferences it.
        transpose_raw(r8, cols - c8, src.wrapping_add(c8), ld_src, dst.wrapping_add(c8 * ld_dst), ld_dst);
        transpose_raw(rows - r8, cols, src.wrapping_add(r8 * ld_src), ld_src, dst.wrapping_add(r8), ld_dst);
    }
}

/// [`transpose_raw`] where there is no AVX copy.
///
/// # Safety
/// As for [`transpose_raw`].
#[cfg(not(target_arch = "x86_64"))]
pub(super) unsafe fn transpose_raw_avx(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
    // SAFETY: the same contract, passed on unchanged.
    unsafe { transpose_raw(rows, cols, src, ld_src, dst, ld_dst) }
}
