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

use std::sync::atomic::{AtomicU8, Ordering};

/// [`KernelPath::current`] plus one; 0 = not chosen yet.
static CURRENT: AtomicU8 = AtomicU8::new(0);

/// Which compiled copy of the tile loops runs. Every copy is the same source
/// code; only the tile shape (rows, and two vector registers per row) and the
/// instruction set LLVM may use differ, so the result is identical.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelPath {
    /// x86-64 baseline: SSE2, 4 x 8 tiles.
    Sse2,
    /// AVX2 without FMA, 4 x 16 tiles.
    Avx2,
    /// AVX-512F without FMA, 8 x 32 tiles (32 vector registers).
    Avx512,
}

impl KernelPath {
    /// The widest path this CPU supports (detected once, then cached by std).
    pub fn detect() -> KernelPath {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return KernelPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return KernelPath::Avx2;
            }
        }
        KernelPath::Sse2
    }

    /// The path every [`gemm`] call uses: the widest one, unless the
    /// `ENCIRCLE_KERNEL` environment variable (`sse2`, `avx2`, `avx512`)
    /// asks for a narrower one, which benchmarks use as their baseline.
    /// Results never depend on it.
    pub fn current() -> KernelPath {
        match CURRENT.load(Ordering::Relaxed) {
            1 => KernelPath::Sse2,
            2 => KernelPath::Avx2,
            3 => KernelPath::Avx512,
            _ => {
                let widest = KernelPath::detect();
                let asked = match std::env::var("ENCIRCLE_KERNEL").as_deref() {
                    Ok("sse2") => KernelPath::Sse2,
                    Ok("avx2") => KernelPath::Avx2,
                    _ => widest,
                };
                let path = if (asked as u8) < (widest as u8) { asked } else { widest };
                CURRENT.store(path as u8 + 1, Ordering::Relaxed);
                path
            }
        }
    }

    /// Makes every later [`gemm`] call use `path` (the benchmark's baseline
    /// rows). Panics if this CPU cannot run it.
    pub fn force(path: KernelPath) {
        assert!((path as u8) <= (KernelPath::detect() as u8), "this CPU cannot run the {path:?} kernels");
        CURRENT.store(path as u8 + 1, Ordering::Relaxed);
    }

    /// Lower-case name, as `ENCIRCLE_KERNEL` takes it.
    pub fn name(self) -> &'static str {
        match self {
            KernelPath::Sse2 => "sse2",
            KernelPath::Avx2 => "avx2",
            KernelPath::Avx512 => "avx512",
        }
    }

    /// Single-precision flops per cycle and core without FMA: one vector
    /// multiply and one vector add pipe pair, twice (Zen 4 issues two of
    /// each; its AVX-512 runs on 256-bit halves, and Intel's two 512-bit
    /// ports give the same 32 flops without FMA).
    pub fn flops_per_cycle(self) -> f64 {
        match self {
            KernelPath::Sse2 => 16.0,
            KernelPath::Avx2 | KernelPath::Avx512 => 32.0,
        }
    }

    /// Every path this CPU can run, narrowest first (for identity tests).
    pub fn available() -> Vec<KernelPath> {
        let widest = KernelPath::detect();
        [KernelPath::Sse2, KernelPath::Avx2, KernelPath::Avx512]
            .into_iter()
            .filter(|p| (*p as u8) <= (widest as u8))
            .collect()
    }
}

/// Runs `body` compiled for the instruction set of [`KernelPath::current`].
///
/// For element-wise loops (Adam, soft updates) whose every output element is
/// computed on its own, so only speed depends on the vector width: `body`
/// is inlined into a function with the wider target features enabled, and
/// LLVM vectorises it for them.
#[inline(always)]
pub fn on_widest<R>(body: impl FnOnce() -> R) -> R {
    match KernelPath::current() {
        // SAFETY: `current` only returns paths this CPU supports.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { run_avx512(body) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => unsafe { run_avx2(body) },
        _ => body(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<R>(body: impl FnOnce() -> R) -> R {
    body()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<R>(body: impl FnOnce() -> R) -> R {
    body()
}

/// Strided view of the left operand: `A[r][t] = data[r * rs + t * ts]`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub ts: usize,
}

/// What happens to each finished sum on its way to `C` (element-wise, after
/// the last product, so the sums themselves never change).
#[derive(Clone, Copy, Debug)]
pub enum Epilogue<'a> {
    /// Store the sum.
    Store,
    /// ReLU: store the sum if `!(sum <= 0)` (so a NaN passes), else `0`.
    Relu,
    /// The ReLU derivative of a layer with output `y`: store the sum where
    /// `y[r * ld + j] > 0`, else `0`.
    PositiveMask { y: &'a [f32], ld: usize },
}

/// Epilogue kinds as the const parameter `E` of the tile loops.
const STORE: u8 = 0;
const RELU: u8 = 1;
const MASK: u8 = 2;

/// The value stored at `C[r][j]` for sum `v` under epilogue kind `E` (`epi`
/// carries the mask for [`MASK`]).
#[inline(always)]
unsafe fn finish<const E: u8>(epi: Epilogue<'_>, r: usize, j: usize, v: f32) -> f32 {
    match (E, epi) {
        (RELU, _) => relu(v),
        (MASK, Epilogue::PositiveMask { y, ld }) => {
            if unsafe { *y.get_unchecked(r * ld + j) } > 0.0 {
                v
            } else {
                0.0
            }
        }
        _ => v,
    }
}

/// `x` if `!(x <= 0)`, else `0`: a NaN passes through, so a corrupted weight
/// shows in the output instead of being silently zeroed.
#[inline(always)]
pub fn relu(x: f32) -> f32 {
    if !(x <= 0.0) { x } else { 0.0 }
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
    if RECORDING.with(|r| r.get()) {
        record(GemmShape {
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

/// How a recorded call's left operand is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum ALayout {
    /// `A[r][t] = data[r * rs + t]` (forward passes, input gradients).
    RowMajor,
    /// `A[r][t] = data[r + t * ts]` (weight gradients: the input transposed).
    ColumnMajor,
    /// Every element is `data[0]` (bias gradients).
    Ones,
}

/// One [`gemm`] call as [`record_calls`] saw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct GemmShape {
    pub rows: usize,
    pub cols: usize,
    pub kdim: usize,
    pub a_layout: ALayout,
    pub init: bool,
    pub epilogue: &'static str,
}

thread_local! {
    static RECORDING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static CALLS: std::cell::RefCell<Vec<GemmShape>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn record(shape: GemmShape) {
    CALLS.with(|c| c.borrow_mut().push(shape));
}

/// Runs `body` and returns every [`gemm`] call it made on this thread, in
/// order (for the benchmark's per-kernel table).
pub fn record_calls(body: impl FnOnce()) -> Vec<GemmShape> {
    /// Stops recording even if `body` panics.
    struct Stop;
    impl Drop for Stop {
        fn drop(&mut self) {
            RECORDING.with(|r| r.set(false));
        }
    }
    CALLS.with(|c| c.borrow_mut().clear());
    RECORDING.with(|r| r.set(true));
    let stop = Stop;
    body();
    drop(stop);
    CALLS.with(|c| std::mem::take(&mut *c.borrow_mut()))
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
struct Operands<'a> {
    kdim: usize,
    a: Strided<'a>,
    b: &'a [f32],
    boff: usize,
    ldb: usize,
    init: Option<&'a [f32]>,
    ldc: usize,
    epi: Epilogue<'a>,
}

/// The AVX-512 copy of the tile loops. `avx512f` does not imply FMA, and
/// Rust never contracts `a * b + c` on its own, so products are still
/// rounded before they are added.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn gemm_avx512<const E: u8>(
    rows: usize,
    cols: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    unsafe { gemm_tiles::<8, 32, 64, E>(rows, cols, op, c) }
}

/// The AVX2 copy of the tile loops (no FMA, see [`gemm_avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gemm_avx2<const E: u8>(
    rows: usize,
    cols: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    unsafe { gemm_tiles::<4, 16, 32, E>(rows, cols, op, c) }
}

/// Walks `C` in `TR x TC` tiles, then the ragged right and bottom edges.
/// Columns beyond the last multiple of 4 (the 1- and 2-wide output layers)
/// cannot use vector tiles; they are done 16 rows at a time so that 16
/// independent accumulators keep the scalar adders busy.
#[inline(always)]
unsafe fn gemm_tiles<const TR: usize, const TC: usize, const RB: usize, const E: u8>(
    rows: usize,
    cols: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    unsafe {
        let wide = cols - cols % 4;
        let mut r0 = 0;
        while r0 + TR <= rows {
            let mut j0 = 0;
            while j0 + TC <= wide {
                tile::<TR, TC, E>(r0, j0, op, c);
                j0 += TC;
            }
            while j0 < wide {
                tile::<TR, 4, E>(r0, j0, op, c);
                j0 += 4;
            }
            r0 += TR;
        }
        while r0 < rows {
            let mut j0 = 0;
            while j0 + TC <= wide {
                tile::<1, TC, E>(r0, j0, op, c);
                j0 += TC;
            }
            while j0 < wide {
                tile::<1, 4, E>(r0, j0, op, c);
                j0 += 4;
            }
            r0 += 1;
        }
        narrow_columns::<RB, E>(rows, cols, wide, op, c);
    }
}

/// Columns `wide..cols` (fewer than 4: the 1- and 2-wide output layers).
/// Vector lanes run along the rows here, one lane per output element, so
/// each element still has its own accumulator and its own order. That needs
/// `A`'s rows side by side in memory: they are when `a.rs == 1` (weight
/// gradients); when `a.ts == 1` (forward passes, input gradients) a block of
/// `A` is first transposed into a stack panel. Blocks are `RB` rows; other
/// strides and the rows after the last full block take scalar tiles of 16.
#[inline(always)]
unsafe fn narrow_columns<const RB: usize, const E: u8>(
    rows: usize,
    cols: usize,
    wide: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    let a = op.a;
    unsafe {
        let width = cols - wide;
        let mut r0 = 0;
        if width > 0 && (a.rs == 1 || a.ts == 1) {
            while r0 + RB <= rows {
                match width {
                    1 => row_tile::<RB, 1, E>(r0, wide, op, c),
                    2 => row_tile::<RB, 2, E>(r0, wide, op, c),
                    _ => row_tile::<RB, 3, E>(r0, wide, op, c),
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
                    tile::<16, 2, E>(r, j0, op, c);
                } else {
                    tile::<16, 1, E>(r, j0, op, c);
                }
                r += 16;
            }
            while r < rows {
                if pair {
                    tile::<1, 2, E>(r, j0, op, c);
                } else {
                    tile::<1, 1, E>(r, j0, op, c);
                }
                r += 1;
            }
            j0 += if pair { 2 } else { 1 };
        }
    }
}

/// Row block of the SSE2 copy's narrow columns. [`row_tile`] uses AVX
/// transposes from 32 rows on, so the baseline copy must stay below that.
const SSE2_ROW_BLOCK: usize = 16;
const _: () = assert!(SSE2_ROW_BLOCK < 32, "the SSE2 copy would run AVX transposes");

/// Floats in [`row_tile`]'s transposed panel (16 KiB of stack).
const PANEL: usize = 64 * 64;

/// Rows `r0..r0 + R` of the `C` narrow columns from `j0`, lanes along the
/// rows: `acc[jj][rr]` is `C[r0 + rr][j0 + jj]` and gets
/// `A[r0 + rr][t] * B[t][j0 + jj]` for `t` ascending, exactly as in [`tile`].
/// With `a.ts == 1` the rows are transposed `PANEL / R` steps of `t` at a
/// time (data movement only).
#[inline(always)]
unsafe fn row_tile<const R: usize, const C: usize, const E: u8>(
    r0: usize,
    j0: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    let Operands { kdim, a, b, boff, ldb, init, ldc, epi } = op;
    unsafe {
        let mut acc = [[0.0f32; R]; C];
        if let Some(i) = init {
            for (jj, lanes) in acc.iter_mut().enumerate() {
                *lanes = [*i.get_unchecked(j0 + jj); R];
            }
        }
        let bp = b.as_ptr().add(boff + j0);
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
#[inline(always)]
unsafe fn accumulate_rows<const R: usize, const C: usize>(
    acc: &mut [[f32; R]; C],
    ap: *const f32,
    ts: usize,
    steps: usize,
    bp: *const f32,
    ldb: usize,
) {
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

/// `dst[j * ld_dst + i] = src[i * ld_src + j]` for `i < rows`, `j < cols`.
/// Bounds are checked; the copy itself is [`transpose_raw`], or
/// [`transpose_raw_avx`] where the current path has AVX.
pub fn transpose(rows: usize, cols: usize, src: &[f32], ld_src: usize, dst: &mut [f32], ld_dst: usize) {
    if rows == 0 || cols == 0 {
        return;
    }
    assert!(cols <= ld_src && rows <= ld_dst, "transpose: leading dimension too small");
    assert!(src.len() >= (rows - 1) * ld_src + cols, "transpose: source too short");
    assert!(dst.len() >= (cols - 1) * ld_dst + rows, "transpose: destination too short");
    // SAFETY: every index below the asserted bounds.
    unsafe {
        match KernelPath::current() {
            KernelPath::Sse2 => transpose_raw(rows, cols, src.as_ptr(), ld_src, dst.as_mut_ptr(), ld_dst),
            // SAFETY: the AVX2 and AVX-512 paths only run where AVX exists.
            _ => transpose_raw_avx(rows, cols, src.as_ptr(), ld_src, dst.as_mut_ptr(), ld_dst),
        }
    }
}

/// Unchecked [`transpose`] in 4 x 4 SSE blocks (the x86-64 baseline), then
/// the ragged edges one element at a time. Pure data movement, so the bits
/// are the same on every path.
#[inline(always)]
unsafe fn transpose_raw(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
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
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn transpose_raw_avx(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
    use std::arch::x86_64::*;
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
        transpose_raw(r8, cols - c8, src.add(c8), ld_src, dst.add(c8 * ld_dst), ld_dst);
        transpose_raw(rows - r8, cols, src.add(r8 * ld_src), ld_src, dst.add(r8), ld_dst);
    }
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn transpose_raw_avx(rows: usize, cols: usize, src: *const f32, ld_src: usize, dst: *mut f32, ld_dst: usize) {
    unsafe { transpose_raw(rows, cols, src, ld_src, dst, ld_dst) }
}

/// One `R x C` register tile at `(r0, j0)`.
#[inline(always)]
unsafe fn tile<const R: usize, const C: usize, const E: u8>(
    r0: usize,
    j0: usize,
    op: Operands<'_>,
    c: &mut [f32],
) {
    let Operands { kdim, a, b, boff, ldb, init, ldc, epi } = op;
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
                *crow.add(jj) = finish::<E>(epi, r0 + rr, j0 + jj, row[jj]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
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
            gemm_on(path, 2, 3, 0, a, &[], 0, 3, Some(&init), &mut c, 3, Epilogue::Relu);
            assert_eq!(c, [1.0, 0.0, 0.5, 1.0, 0.0, 0.5]);
            gemm_on(path, 2, 3, 0, a, &[], 0, 3, Some(&init), &mut c, 3, Epilogue::PositiveMask { y: &mask, ld: 3 });
            assert_eq!(c, [1.0, 0.0, 0.5, 0.0, -2.0, 0.5]);
            gemm_on(path, 2, 3, 0, a, &[], 0, 3, None, &mut c, 3, Epilogue::Store);
            assert_eq!(c, [0.0; 6]);
        }
    }

    #[test]
    #[should_panic(expected = "C too short")]
    fn gemm_rejects_sizes_that_would_overflow() {
        let mut c = [0.0f32; 4];
        gemm(usize::MAX / 2, 2, 1, Strided { data: &[1.0], rs: 0, ts: 0 }, &[1.0; 2], 0, 2, None, &mut c, 4, Epilogue::Store);
    }

    #[test]
    fn transposes_match_the_definition_on_both_block_sizes() {
        for (rows, cols) in [(64usize, 64usize), (2, 64), (33, 64), (13, 7), (1, 1), (0, 5), (17, 40)] {
            let (lds, ldd) = (cols + 3, rows + 5);
            let src: Vec<f32> = (0..rows.max(1) * lds).map(|i| i as f32).collect();
            let want = |i: usize, j: usize| src[i * lds + j];
            let mut a = vec![-1.0f32; cols.max(1) * ldd];
            let mut b = a.clone();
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
        gemm_on(path, rows, cols, kdim, Strided { data: &a, rs: kdim, ts: 1 }, &b, 0, cols, Some(&init), &mut c, cols, Epilogue::Store);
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
        gemm_on(path, kdim, cols, rows, Strided { data: &a, rs: 1, ts: kdim }, &bb, 0, cols, None, &mut c2, cols, Epilogue::Store);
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
        let sa = Strided { data: &a, rs: kdim, ts: 1 };
        let mut relu_c = vec![0.0; rows * cols];
        gemm_on(path, rows, cols, kdim, sa, &b, 0, cols, Some(&init), &mut relu_c, cols, Epilogue::Relu);
        let mask: Vec<f32> = (0..rows * cols).map(|i| if i % 3 == 0 { 0.0 } else if i % 3 == 1 { 1.0 } else { -1.0 }).collect();
        let mut masked = vec![0.0; rows * cols];
        let epi = Epilogue::PositiveMask { y: &mask, ld: cols };
        gemm_on(path, rows, cols, kdim, sa, &b, 0, cols, Some(&init), &mut masked, cols, epi);
        for i in 0..rows * cols {
            let want = if c[i] > 0.0 { c[i] } else { 0.0 };
            assert_eq!(relu_c[i].to_bits(), want.to_bits(), "{path:?} relu {rows}x{cols}x{kdim} at {i}");
            let want = if mask[i] > 0.0 { c[i] } else { 0.0 };
            assert_eq!(masked[i].to_bits(), want.to_bits(), "{path:?} mask {rows}x{cols}x{kdim} at {i}");
        }
    }
}
