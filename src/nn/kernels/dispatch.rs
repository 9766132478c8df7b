//! Which compiled copy of the kernels runs, and running code under its
//! target features.
//!
//! Kept apart from the loops so that the one process-wide choice (detected,
//! or forced by `ENCIRCLE_KERNEL` and the benchmark) has a single home that
//! the matrix kernel, the transposes and the element-wise passes all ask.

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

    /// The path every [`gemm`](fn@super::gemm) call uses: the widest one,
    /// unless the `ENCIRCLE_KERNEL` environment variable (`sse2`, `avx2`,
    /// `avx512`) asks for a narrower one, which benchmarks use as their
    /// baseline. Results never depend on it.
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

    /// Makes every later [`gemm`](fn@super::gemm) call use `path` (the
    /// benchmark's baseline rows). Panics if this CPU cannot run it.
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
        // SAFETY: `current` is never wider than `detect` (it clamps
        // `ENCIRCLE_KERNEL` to it, and `force` asserts it), and `detect`
        // says `Avx512` only where `is_x86_feature_detected!("avx512f")`.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { run_avx512(body) },
        // SAFETY: as above; `detect` says `Avx2` or wider only where
        // `is_x86_feature_detected!("avx2")`.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => unsafe { run_avx2(body) },
        _ => body(),
    }
}

/// `body` with AVX-512F enabled (see [`on_widest`]).
///
/// # Safety
/// The CPU must support `avx512f` (`is_x86_feature_detected!` said so);
/// elsewhere its instructions are undefined behaviour.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<R>(body: impl FnOnce() -> R) -> R {
    body()
}

/// `body` with AVX2 enabled (see [`on_widest`]).
///
/// # Safety
/// The CPU must support `avx2` (`is_x86_feature_detected!` said so).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<R>(body: impl FnOnce() -> R) -> R {
    body()
}
