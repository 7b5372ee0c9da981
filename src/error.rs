//! The one error type of the library.
//!
//! Every error that a user can cause names the file (and line, where there is
//! one) and says what is wrong, so that the command line can print it as a single
//! line: `error: <file>:<line>: <what is wrong>`.

use std::fmt;
use std::path::{Path, PathBuf};

/// Errors raised by jphmm's library code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An operating-system error on a named file or directory. The OS error
    /// is part of the message and deliberately not the error's `source()`:
    /// a printer of the whole chain (`anyhow`'s `{:#}`) would repeat it.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The underlying error.
        cause: std::io::Error,
    },
    /// The contents of a named file are wrong.
    #[error("{}{}: {msg}", path.display(), Line(*line))]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number, where there is one.
        line: Option<usize>,
        /// What is wrong, in words a user can act on.
        msg: String,
    },
    /// Invalid arguments or data not tied to one file.
    #[error("{0}")]
    Invalid(String),
}

struct Line(Option<usize>);
impl fmt::Display for Line {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(l) => write!(f, ":{l}"),
            None => Ok(()),
        }
    }
}

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            cause: source,
        }
    }
    /// A content error in `path` (no line number).
    pub fn parse(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.as_ref().to_path_buf(),
            line: None,
            msg: msg.into(),
        }
    }
    /// A content error at a 1-based `line` of `path`.
    pub(crate) fn at_line(path: impl AsRef<Path>, line: usize, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.as_ref().to_path_buf(),
            line: Some(line),
            msg: msg.into(),
        }
    }
    /// An error not tied to a file.
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }
}

/// An option value that cannot be used, found by an option struct's
/// `check()`: names the command-line flag and, where the option is also an
/// experiment-file key, the key. (The training options have their own,
/// [`crate::models::OptionError`].)
#[derive(Debug, Clone, PartialEq)]
pub struct OptionError {
    /// The flag, without its leading `--`.
    pub flag: &'static str,
    /// The experiment-file key (`table.key`), where there is one.
    pub key: Option<&'static str>,
    /// What is wrong.
    pub message: String,
}

impl OptionError {
    /// An error of the option `--flag`.
    pub fn flag(flag: &'static str, message: impl Into<String>) -> OptionError {
        OptionError {
            flag,
            key: None,
            message: message.into(),
        }
    }
    /// An error of the option `--flag`, also the experiment-file key `key`.
    pub fn keyed(flag: &'static str, key: &'static str, message: impl Into<String>) -> OptionError {
        OptionError {
            flag,
            key: Some(key),
            message: message.into(),
        }
    }
}

impl fmt::Display for OptionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.key {
            Some(k) => write!(f, "flag `--{}` (key `{k}`): {}", self.flag, self.message),
            None => write!(f, "flag `--{}`: {}", self.flag, self.message),
        }
    }
}

impl std::error::Error for OptionError {}

impl From<OptionError> for Error {
    fn from(e: OptionError) -> Self {
        Error::Invalid(e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn messages_name_file_and_line() {
        let e = Error::at_line("a/b.csv", 7, "expected 3 numbers, found 2");
        assert_eq!(e.to_string(), "a/b.csv:7: expected 3 numbers, found 2");
        let e = Error::parse("m.json", "transmat row 2 sums to 0.5, not 1");
        assert_eq!(e.to_string(), "m.json: transmat row 2 sums to 0.5, not 1");
    }

    #[test]
    fn an_os_error_is_printed_once_in_a_chain() {
        let os = std::io::Error::from(std::io::ErrorKind::NotFound);
        let e = anyhow::Error::from(Error::io("exp.toml", os));
        let text = format!("{e:#}");
        assert_eq!(text.matches("not found").count(), 1, "{text}");
        assert!(text.starts_with("exp.toml: "), "{text}");
    }

    #[test]
    fn option_errors_name_the_flag_and_the_key() {
        let e = Error::from(OptionError::keyed(
            "max-rounds",
            "source.max_rounds",
            "needs at least 1 round",
        ));
        assert_eq!(
            e.to_string(),
            "flag `--max-rounds` (key `source.max_rounds`): needs at least 1 round"
        );
        let e = OptionError::flag("caps", "must be at least 1");
        assert_eq!(e.to_string(), "flag `--caps`: must be at least 1");
    }
}
