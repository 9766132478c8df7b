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
        write!(f, "{}", if self.file.is_empty() { "<string>" } else { &self.file })?;
        if let Some((l, c)) = self.position {
            write!(f, ":{l}:{c}")?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for SpecError {}
