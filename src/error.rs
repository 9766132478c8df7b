//! What every error of the library shares: the exit status it stands for,
//! the one-line rendering of its chain of causes, and the one shape of an
//! input file that is wrong ([`FileError`]). The CLI turns an error into an
//! exit status through [`ExitCode`], never by downcasting or by loading an
//! input a second time to see whether it was bad.

use std::fmt;
use std::marker::PhantomData;

/// A run or command failed (the default).
pub const FAILED: i32 = 1;
/// The input is invalid: a malformed spec, study or claims file, or
/// arguments the command cannot honour. Running it again will not help.
pub const BAD_INPUT: i32 = 2;
/// A signal stopped the run after a checkpoint: it resumes where it
/// stopped (a scheduler may requeue it).
pub const INTERRUPTED: i32 = 3;

/// The process exit status an error stands for.
pub trait ExitCode {
    /// [`FAILED`], [`BAD_INPUT`] or [`INTERRUPTED`].
    fn exit_code(&self) -> i32;
}

/// An error and its causes on one line, `outer: cause: root cause`, the
/// text the CLI prints (`{:#}` of its error chain). For messages that end
/// up in a file, such as a report's note on a failed measure.
pub struct Chain<'a>(pub &'a (dyn std::error::Error + 'static));

impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(c) = cause {
            write!(f, ": {c}")?;
            cause = c.source();
        }
        Ok(())
    }
}

/// An input file (a spec, a study, a claims file) that could not be read,
/// parsed or checked: bad input, exit status 2. Every message names the
/// file, the field and what would be valid, and the line where known.
///
/// `K` says which kind of file it is (`spec::SpecError` is
/// `FileError<OfSpec>`, and so on), so that the errors of different files
/// stay different types: a study's errors hold both a bad study file and a
/// bad spec, each converted with `?` from its own type.
pub struct FileError<K: FileKind> {
    /// The file (`<string>` in messages when empty: parsed from memory).
    pub file: String,
    /// `line:column` where the parser (or a search) located the problem.
    pub position: Option<(usize, usize)>,
    /// Dotted field path, e.g. `world.robots` or `variants[1].name`;
    /// empty when unknown.
    pub field: String,
    /// What is wrong and what would be valid.
    pub message: String,
    kind: PhantomData<K>,
}

/// A kind of input file, the `K` of a [`FileError`]: a type that is never
/// made, only named.
pub trait FileKind {
    /// The name of its error type, for `Debug`.
    const ERROR: &'static str;
}

impl<K: FileKind> FileError<K> {
    /// A problem with `field`, in no file yet (see [`FileError::in_file`]).
    pub fn invalid(field: &str, message: impl Into<String>) -> Self {
        FileError { file: String::new(), position: None, field: field.to_string(), message: message.into(), kind: PhantomData }
    }

    /// A file ron could not parse, at the position ron gives (the field
    /// left for the caller to find, if it can).
    pub fn unparsed(file: &str, e: &ron::error::SpannedError) -> Self {
        FileError::invalid("", e.code.to_string()).in_file(file).at(Some((e.span.start.line, e.span.start.col)))
    }

    /// The same error, in `file`.
    pub fn in_file(mut self, file: &str) -> Self {
        self.file = file.to_string();
        self
    }

    /// The same error, at `line:column` `position`.
    pub fn at(mut self, position: Option<(usize, usize)>) -> Self {
        self.position = position;
        self
    }
}

/// `file:line:column: field `a.b`: message`; an empty file is `<string>`,
/// and the position and field are left out when unknown.
impl<K: FileKind> fmt::Display for FileError<K> {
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

// By hand, not derived: a derive would ask `K` for the trait too.
impl<K: FileKind> fmt::Debug for FileError<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct(K::ERROR).field("file", &self.file).field("position", &self.position).field("field", &self.field).field("message", &self.message).finish()
    }
}

impl<K: FileKind> Clone for FileError<K> {
    fn clone(&self) -> Self {
        FileError { file: self.file.clone(), position: self.position, field: self.field.clone(), message: self.message.clone(), kind: PhantomData }
    }
}

impl<K: FileKind> PartialEq for FileError<K> {
    fn eq(&self, other: &Self) -> bool {
        (&self.file, self.position, &self.field, &self.message) == (&other.file, other.position, &other.field, &other.message)
    }
}

impl<K: FileKind> std::error::Error for FileError<K> {}

impl<K: FileKind> ExitCode for FileError<K> {
    /// A file no command can go on from is bad input.
    fn exit_code(&self) -> i32 {
        BAD_INPUT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read {path}")]
    struct Read {
        path: String,
        source: std::io::Error,
    }

    enum OfTest {}

    impl FileKind for OfTest {
        const ERROR: &'static str = "TestError";
    }

    #[test]
    fn a_file_error_says_file_line_field_and_message() {
        let e = FileError::<OfTest>::invalid("a.b", "must be positive");
        assert_eq!(e.to_string(), "<string>: field `a.b`: must be positive");
        let e = e.in_file("x.ron").at(Some((3, 7)));
        assert_eq!(e.to_string(), "x.ron:3:7: field `a.b`: must be positive");
        assert_eq!(FileError::<OfTest>::invalid("", "unreadable").in_file("x.ron").to_string(), "x.ron: unreadable");
        assert_eq!(e.exit_code(), BAD_INPUT);
        assert!(format!("{e:?}").starts_with("TestError { file: \"x.ron\", position: Some((3, 7))"), "{e:?}");
        assert_eq!(e.clone(), e);
    }

    #[test]
    fn an_unparsed_file_is_located_where_ron_says() {
        let ron = ron::from_str::<(u8, u8)>("(1,\n x)").unwrap_err();
        let e = FileError::<OfTest>::unparsed("t.ron", &ron);
        assert_eq!((e.position, e.field.as_str()), (Some((ron.span.start.line, ron.span.start.col)), ""));
        assert_eq!(e.to_string(), format!("t.ron:{}:{}: {}", ron.span.start.line, ron.span.start.col, ron.code));
    }

    #[test]
    fn a_chain_names_every_cause_once() {
        let e = Read { path: "a.csv".into(), source: std::io::Error::other("disk on fire") };
        assert_eq!(Chain(&e).to_string(), "cannot read a.csv: disk on fire");
    }
}
