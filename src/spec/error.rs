use std::fmt;

/// A spec that could not be read, parsed or validated. Every message names the
/// file, the field path and what would be valid.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    /// The spec file (or `<string>` for specs parsed from memory).
    pub file: String,
    /// `line:column` where the parser located the problem, if it did.
    pub position: Option<(usize, usize)>,
    /// Dotted field path, e.g. `world.robots`; empty when unknown.
    pub field: String,
    /// What is wrong and what would be valid.
    pub message: String,
}

impl SpecError {
    pub fn invalid(field: &str, message: impl Into<String>) -> Self {
        SpecError { file: String::new(), position: None, field: field.to_string(), message: message.into() }
    }

    pub fn in_file(mut self, file: &str) -> Self {
        self.file = file.to_string();
        self
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_located(f, &self.file, self.position, &self.field, &self.message)
    }
}

/// `file:line:column: field `a.b`: message`, the form of every input-file
/// error (spec, study, claims); an empty file is `<string>`, and the
/// position and field are left out when unknown.
pub fn write_located(f: &mut fmt::Formatter<'_>, file: &str, position: Option<(usize, usize)>, field: &str, message: &str) -> fmt::Result {
    write!(f, "{}", if file.is_empty() { "<string>" } else { file })?;
    if let Some((l, c)) = position {
        write!(f, ":{l}:{c}")?;
    }
    if !field.is_empty() {
        write!(f, ": field `{field}`")?;
    }
    write!(f, ": {message}")
}

impl std::error::Error for SpecError {}

impl crate::error::ExitCode for SpecError {
    /// A spec no run can start from is bad input.
    fn exit_code(&self) -> i32 {
        crate::error::BAD_INPUT
    }
}
