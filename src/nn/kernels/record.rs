//! Recording the shapes of [`gemm`](fn@super::gemm) calls.
//!
//! The benchmark times each kernel shape one real update uses; recording
//! the calls instead of listing them by hand keeps that table true when the
//! networks change. Off by default: one thread-local flag check per call.

use super::epilogue::Epilogue;
use super::operands::{Operands, Strided};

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

/// One [`gemm`](fn@super::gemm) call as [`record_calls`] saw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct GemmShape {
    pub rows: usize,
    pub cols: usize,
    pub kdim: usize,
    pub a_layout: ALayout,
    pub init: bool,
    pub epilogue: &'static str,
}

impl ALayout {
    fn of(a: Strided<'_>) -> ALayout {
        if a.rs == 0 && a.ts == 0 {
            ALayout::Ones
        } else if a.ts == 1 {
            ALayout::RowMajor
        } else {
            ALayout::ColumnMajor
        }
    }
}

impl GemmShape {
    fn of(op: &Operands<'_>) -> GemmShape {
        GemmShape {
            rows: op.rows,
            cols: op.cols,
            kdim: op.kdim,
            a_layout: ALayout::of(op.a),
            init: op.init.is_some(),
            epilogue: match op.epi {
                Epilogue::Store => "store",
                Epilogue::Relu => "relu",
                Epilogue::PositiveMask { .. } => "mask",
            },
        }
    }
}

thread_local! {
    static RECORDING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static CALLS: std::cell::RefCell<Vec<GemmShape>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Appends `op`'s shape to this thread's list if [`record_calls`] is
/// listening (one flag check otherwise).
pub(super) fn note(op: &Operands<'_>) {
    if RECORDING.with(|r| r.get()) {
        let shape = GemmShape::of(op);
        CALLS.with(|c| c.borrow_mut().push(shape));
    }
}

/// Runs `body` and returns every [`gemm`](fn@super::gemm) call it made on
/// this thread, in order (for the benchmark's per-kernel table).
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
