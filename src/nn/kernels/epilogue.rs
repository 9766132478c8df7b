//! What happens to a finished sum on its way to memory.
//!
//! Fusing the activation (or its derivative) into the kernel's store saves
//! a pass over the output; it stays sound for determinism because it acts
//! only after the last product, element by element.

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
pub(super) const STORE: u8 = 0;
pub(super) const RELU: u8 = 1;
pub(super) const MASK: u8 = 2;

/// The value stored at `C[r][j]` for sum `v` under epilogue kind `E` (`epi`
/// carries the mask for [`MASK`]).
///
/// # Safety
/// For `E == MASK` with `epi = PositiveMask { y, ld }`, `r * ld + j` must
/// be below `y.len()` (the mask is read unchecked, once per stored element).
/// `operands::check` proves it for every `r < rows`, `j < cols`.
#[inline(always)]
pub(super) unsafe fn finish<const E: u8>(epi: Epilogue<'_>, r: usize, j: usize, v: f32) -> f32 {
    match (E, epi) {
        (RELU, _) => relu(v),
        (MASK, Epilogue::PositiveMask { y, ld }) => {
            // SAFETY: `r * ld + j < y.len()` is this function's contract.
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
