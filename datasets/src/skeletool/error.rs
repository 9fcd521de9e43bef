//! Errors of the Skeletool readers: every one names the file and, where there is one, the
//! line and what was expected there.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SkeletoolError {
    #[error("{}: {source}", .file.display())]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{}:{line}: expected {expected}, found {found}", .file.display())]
    Syntax { file: PathBuf, line: usize, expected: String, found: String },
    #[error("{}:{line}: {message}", .file.display())]
    Line { file: PathBuf, line: usize, message: String },
    #[error("{}: {message}", .file.display())]
    File { file: PathBuf, message: String },
}

impl SkeletoolError {
    pub fn syntax(
        file: &Path,
        line: usize,
        expected: impl std::fmt::Display,
        found: impl std::fmt::Display,
    ) -> SkeletoolError {
        SkeletoolError::Syntax {
            file: file.to_path_buf(),
            line,
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }

    pub fn line(file: &Path, line: usize, message: impl Into<String>) -> SkeletoolError {
        SkeletoolError::Line { file: file.to_path_buf(), line, message: message.into() }
    }

    pub fn file(file: &Path, message: impl Into<String>) -> SkeletoolError {
        SkeletoolError::File { file: file.to_path_buf(), message: message.into() }
    }

    pub fn io(file: &Path, source: std::io::Error) -> SkeletoolError {
        SkeletoolError::Io { file: file.to_path_buf(), source }
    }
}

/// Reads a whole text file, naming it on failure.
pub fn read_text(file: &Path) -> Result<String, SkeletoolError> {
    std::fs::read_to_string(file).map_err(|e| SkeletoolError::io(file, e))
}

/// Writes a text file, naming it on failure.
pub fn write_text(file: &Path, text: &str) -> Result<(), SkeletoolError> {
    std::fs::write(file, text).map_err(|e| SkeletoolError::io(file, e))
}
