//! One error type for everything the runtime reads or is given: each names the file (or the
//! argument) and the field, and says what was expected.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A file of the export directory or a motion file is missing, unreadable or invalid.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// An argument of an API call (a pose, a point set) is invalid.
    #[error("{field}: {message}")]
    Input { field: String, message: String },
    /// tract could not load or run a graph.
    #[error("{}: {message}", path.display())]
    Graph { path: PathBuf, message: String },
    /// An output folder or file that may not be written, or could not be.
    #[error(transparent)]
    Output(#[from] vinecs_output::OutputError),
}

impl RuntimeError {
    pub fn file(path: &Path, message: impl Into<String>) -> RuntimeError {
        RuntimeError::File { path: path.to_path_buf(), message: message.into() }
    }

    pub fn input(field: impl Into<String>, message: impl Into<String>) -> RuntimeError {
        RuntimeError::Input { field: field.into(), message: message.into() }
    }

    pub fn graph(path: &Path, error: impl std::fmt::Display) -> RuntimeError {
        RuntimeError::Graph { path: path.to_path_buf(), message: format!("{error:#}") }
    }
}
