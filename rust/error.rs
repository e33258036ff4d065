//! The crate's single error type.
//!
//! Every public function that takes user data validates it and returns [`Result`]; nothing in the
//! crate panics on bad input. The Python bindings map each variant to an exception class in one
//! place (`impl From<Error> for PyErr` in `bindings.rs`).

use std::fmt;

/// Errors reported by the core. Messages always name the offending argument.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An input has the wrong number of values or the wrong shape.
    Shape {
        /// The argument (e.g. `"action"`).
        what: String,
        /// What was expected, in words (e.g. `"7 values (7 per arm x 1 arm)"`).
        expected: String,
        /// What was received, in words (e.g. `"6"`, `"shape (6, 2)"`).
        got: String,
    },
    /// An input contains NaN or an infinity where a finite value is required.
    NonFinite {
        /// The argument and, where known, the offending index (e.g. `"action[3] (arm 0 roll)"`).
        what: String,
    },
    /// An argument has a valid shape but an invalid value.
    InvalidArgument(String),
    /// An operation was called in the wrong state (e.g. `command` before `reset`).
    InvalidState(String),
}

impl Error {
    /// Shorthand for [`Error::Shape`].
    pub fn shape(
        what: impl Into<String>,
        expected: impl Into<String>,
        got: impl Into<String>,
    ) -> Self {
        Error::Shape {
            what: what.into(),
            expected: expected.into(),
            got: got.into(),
        }
    }

    /// Shorthand for [`Error::NonFinite`].
    pub fn non_finite(what: impl Into<String>) -> Self {
        Error::NonFinite { what: what.into() }
    }

    /// Shorthand for [`Error::InvalidArgument`].
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::InvalidArgument(msg.into())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Shape {
                what,
                expected,
                got,
            } => write!(f, "{what}: expected {expected}, got {got}"),
            Error::NonFinite { what } => write!(f, "{what}: value must be finite (got NaN or inf)"),
            Error::InvalidArgument(msg) => write!(f, "{msg}"),
            Error::InvalidState(msg) => write!(f, "{msg}"),
        }
    }
}

impl std::error::Error for Error {}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `values` has exactly `expected` entries.
///
/// `desc` describes the expectation in words; when empty, `"{expected} values"` is used.
pub fn check_len(what: &str, values: &[f64], expected: usize, desc: &str) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        let expected_desc = if desc.is_empty() {
            format!("{expected} values")
        } else {
            desc.to_string()
        };
        Err(Error::shape(what, expected_desc, values.len().to_string()))
    }
}

/// Checks that every entry of `values` is finite; the error names the first bad index.
pub fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::non_finite(format!("{what}[{i}]"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_argument() {
        let e = Error::shape("action", "7 values (7 per arm x 1 arm)", "6");
        assert_eq!(
            e.to_string(),
            "action: expected 7 values (7 per arm x 1 arm), got 6"
        );
        let e = check_finite("q", &[0.0, f64::NAN]).unwrap_err();
        assert!(e.to_string().starts_with("q[1]"), "{e}");
        let e = check_len("grip", &[1.0], 2, "").unwrap_err();
        assert_eq!(e.to_string(), "grip: expected 2 values, got 1");
        assert!(check_len("grip", &[1.0, 2.0], 2, "").is_ok());
        assert!(check_finite("grip", &[1.0, 2.0]).is_ok());
    }
}
