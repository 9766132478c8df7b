//! A spec that could not be read, parsed or validated.

use crate::error::{FileError, FileKind};

/// A spec that could not be read, parsed or validated (also with overrides).
/// Every message names the file (`<string>` for specs parsed from memory),
/// the field path and what would be valid.
pub type SpecError = FileError<OfSpec>;

/// The kind of a [`SpecError`]'s file: a spec.
pub enum OfSpec {}

impl FileKind for OfSpec {
    const ERROR: &'static str = "SpecError";
}
