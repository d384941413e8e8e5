//! The error every reader returns: [`MotionError`] (where, and what was
//! expected) and its broad [`ErrorKind`].

use std::fmt;

use serde::Serialize;

/// What went wrong, broadly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ErrorKind {
    /// A keyword, brace or token other than the one expected.
    Syntax,
    /// The file ended early (fewer frames or values than declared).
    Truncated,
    /// A frame row with the wrong number of values.
    ChannelCount,
    /// A value that is not a finite number.
    BadNumber,
    /// A joint or bone name that the skeleton does not have, or a duplicate.
    UnknownJoint,
    /// A clip without frames.
    NoFrames,
    /// More joints, channels, frames or nesting than the caps allow.
    TooLarge,
    /// Something the reader does not support (e.g. ASF translation dofs).
    Unsupported,
    /// The rig could not be mapped onto the canonical joints.
    Mapping,
    /// The file could not be read.
    Io,
    /// Memory for the clip could not be allocated.
    OutOfMemory,
}

/// A load failure, naming the position in the file and what was expected.
///
/// Display form: `file:line:column: message` (parts omitted when unknown).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MotionError {
    /// The broad category.
    pub kind: ErrorKind,
    /// The file, when known.
    pub file: Option<String>,
    /// 1-based line.
    pub line: Option<usize>,
    /// 1-based byte column.
    pub column: Option<usize>,
    /// What was found and what was expected.
    pub message: String,
}

impl MotionError {
    /// An error without a position.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> MotionError {
        MotionError {
            kind,
            file: None,
            line: None,
            column: None,
            message: message.into(),
        }
    }

    /// An error at a line and column (0 means unknown).
    pub fn at(kind: ErrorKind, line: usize, column: usize, message: impl Into<String>) -> MotionError {
        MotionError {
            kind,
            file: None,
            line: (line > 0).then_some(line),
            column: (column > 0).then_some(column),
            message: message.into(),
        }
    }

    /// The same error, attributed to `file` (unless it already names one).
    pub fn in_file(mut self, file: impl Into<String>) -> MotionError {
        if self.file.is_none() {
            self.file = Some(file.into());
        }
        self
    }
}

impl fmt::Display for MotionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut sep = false;
        if let Some(file) = &self.file {
            write!(f, "{file}")?;
            sep = true;
        }
        if let Some(line) = self.line {
            write!(f, "{}line {line}", if sep { ":" } else { "" })?;
            if let Some(col) = self.column {
                write!(f, ", column {col}")?;
            }
            sep = true;
        }
        if sep {
            write!(f, ": ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for MotionError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_display_names_the_position() {
        let e = MotionError::at(ErrorKind::Syntax, 3, 7, "expected OFFSET").in_file("a.bvh");
        assert_eq!(e.to_string(), "a.bvh:line 3, column 7: expected OFFSET");
        assert_eq!(
            MotionError::new(ErrorKind::NoFrames, "no frames").to_string(),
            "no frames"
        );
    }
}
