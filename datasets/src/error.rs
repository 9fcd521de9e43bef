//! Errors for capture files: every one names the file, and where it applies the field and
//! what was expected.

use std::fmt::Display;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    #[error("{}: required file is missing", .file.display())]
    Missing { file: PathBuf },
    #[error("{}: {source}", .file.display())]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{}: field `{field}`: {message}", .file.display())]
    Parse { file: PathBuf, field: String, message: String },
    #[error("{}: field `{field}`: expected {expected}, found {found}", .file.display())]
    Field { file: PathBuf, field: String, expected: String, found: String },
    #[error("{}: {message}", .file.display())]
    Content { file: PathBuf, message: String },
    /// A mesh file's own error, which names the file already.
    #[error(transparent)]
    Mesh(#[from] vinecs::mesh_io::MeshIoError),
    /// A request (a generator's flags) that cannot be met; the message names the flag.
    #[error("{message}")]
    Request { message: String },
}

impl CaptureError {
    pub fn field(file: &Path, field: impl Into<String>, expected: impl Display, found: impl Display) -> CaptureError {
        CaptureError::Field {
            file: file.to_path_buf(),
            field: field.into(),
            expected: expected.to_string(),
            found: found.to_string(),
        }
    }

    pub fn content(file: &Path, message: impl Into<String>) -> CaptureError {
        CaptureError::Content { file: file.to_path_buf(), message: message.into() }
    }

    pub fn io(file: &Path, source: std::io::Error) -> CaptureError {
        if source.kind() == std::io::ErrorKind::NotFound {
            CaptureError::Missing { file: file.to_path_buf() }
        } else {
            CaptureError::Io { file: file.to_path_buf(), source }
        }
    }
}

/// `text` without a leading UTF-8 byte-order mark, which some editors write and which
/// RFC 8259 (section 8.1) lets a JSON reader ignore.
pub fn without_byte_order_mark(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Reads and parses one JSON file strictly, reporting the path of the failing field.
pub fn read_json<T: serde::de::DeserializeOwned>(file: &Path) -> Result<T, CaptureError> {
    let text = std::fs::read_to_string(file).map_err(|e| CaptureError::io(file, e))?;
    let mut deserializer = serde_json::Deserializer::from_str(without_byte_order_mark(&text));
    let value = serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        let field = e.path().to_string();
        CaptureError::Parse { file: file.to_path_buf(), field, message: e.into_inner().to_string() }
    })?;
    deserializer.end().map_err(|e| CaptureError::Parse {
        file: file.to_path_buf(),
        field: ".".into(),
        message: e.to_string(),
    })?;
    Ok(value)
}

/// A temporary file beside `file` that no other writer uses: `<name>.<process>-<n>.tmp`.
/// Two runs on one capture fill its caches at the same time; with a shared temporary name
/// one would rename the other's half-written file into place.
pub fn temporary_path(file: &Path) -> std::path::PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = file.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}-{n}.tmp", std::process::id()));
    file.with_file_name(name)
}

/// Writes pretty JSON atomically (temporary file, then rename), so readers never see half a file.
pub fn write_json<T: serde::Serialize>(file: &Path, value: &T) -> Result<(), CaptureError> {
    let text = serde_json::to_string_pretty(value).expect("capture structs serialise");
    write_atomically(file, text.as_bytes())
}

pub fn write_atomically(file: &Path, bytes: &[u8]) -> Result<(), CaptureError> {
    if let Some(parent) = file.parent() {
        std::fs::create_dir_all(parent).map_err(|e| CaptureError::io(parent, e))?;
    }
    let tmp = temporary_path(file);
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| CaptureError::io(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, file).map_err(|e| CaptureError::io(file, e)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
