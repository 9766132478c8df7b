//! Stage one of loading: text -> parsed and validated [`Spec`], no I/O beyond
//! reading the file itself.

use super::overrides::{parse_with_overrides, Override};
use super::{Spec, SpecError};
use std::path::Path;

/// Parses and validates a spec held in memory; `file` names it in errors.
pub fn parse_str(text: &str, file: &str) -> Result<Spec, SpecError> {
    parse_with_overrides(text, file, &[])
}

/// Parses a spec (every default filled in) without validating it: what a
/// spec file says before overrides apply.
pub fn parse_unvalidated(text: &str, file: &str) -> Result<Spec, SpecError> {
    ron::from_str(text).map_err(|e| parse_error(text, file, e))
}

/// Reads, parses and validates a spec file.
pub fn load_file(path: &Path) -> Result<Spec, SpecError> {
    load_file_with(path, &[])
}

/// Reads a spec file, applies `overrides` to the resolved spec, and
/// validates the result once.
pub fn load_file_with(path: &Path, overrides: &[Override]) -> Result<Spec, SpecError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SpecError::invalid("", format!("cannot read the spec file: {e}")).in_file(&file))?;
    parse_with_overrides(&text, &file, overrides)
}

/// The resolved spec (every default filled in) as RON text.
pub fn to_ron_string(spec: &Spec) -> String {
    let cfg = ron::ser::PrettyConfig::new().struct_names(false).new_line("\n").indentor("    ");
    let mut s = ron::ser::to_string_pretty(spec, cfg).expect("a Spec always serialises");
    s.push('\n');
    s
}

/// Turns ron's error into ours: ron gives the position; a second pass with
/// `serde_path_to_error` recovers the field path ron does not report.
fn parse_error(text: &str, file: &str, e: ron::error::SpannedError) -> SpecError {
    let field = ron::Deserializer::from_str(text)
        .ok()
        .and_then(|mut de| serde_path_to_error::deserialize::<_, Spec>(&mut de).err())
        .map(|pe| pe.path().to_string())
        .filter(|p| p != ".")
        .unwrap_or_default();
    let mut unparsed = SpecError::unparsed(file, &e);
    unparsed.field = field;
    unparsed
}
