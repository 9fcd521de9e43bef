//! What a cached file was made from: a content hash of its source files and the parameters
//! that shaped it, stored beside the cached file. Caches compare this key instead of
//! modification times, which `cp -p`, `touch` or a restored backup make lie, and which know
//! nothing of parameters such as a keying tolerance.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{CaptureError, write_atomically};

/// `xxh3-<128-bit hex> <parameters>`, the hash over the bytes of `sources` in order, each
/// preceded by its length. Files are streamed, never read whole.
pub fn source_key(sources: &[PathBuf], parameters: &str) -> Result<String, CaptureError> {
    let mut hasher = xxhash_rust::xxh3::Xxh3::new();
    let mut buffer = vec![0u8; 1 << 16];
    for path in sources {
        let mut file = std::fs::File::open(path).map_err(|e| CaptureError::io(path, e))?;
        let length = file.metadata().map_err(|e| CaptureError::io(path, e))?.len();
        hasher.update(&length.to_le_bytes());
        loop {
            let n = file.read(&mut buffer).map_err(|e| CaptureError::io(path, e))?;
            if n == 0 {
                break;
            }
            hasher.update(&buffer[..n]);
        }
    }
    Ok(format!("xxh3-{:032x} {parameters}", hasher.digest128()))
}

/// Where the key of `cached` is kept: `<cached>.source`.
pub fn key_path(cached: &Path) -> PathBuf {
    let mut name = cached.file_name().unwrap_or_default().to_os_string();
    name.push(".source");
    cached.with_file_name(name)
}

/// True when `cached` exists and its stored key is `key`.
pub fn is_current(cached: &Path, key: &str) -> bool {
    cached.exists() && std::fs::read_to_string(key_path(cached)).is_ok_and(|stored| stored == key)
}

/// Records that `cached` was made from `key`; written after the cached file, so a key never
/// vouches for a file that was not completely written.
pub fn store_key(cached: &Path, key: &str) -> Result<(), CaptureError> {
    write_atomically(&key_path(cached), key.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_key_follows_content_and_parameters_not_time_stamps() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
        std::fs::write(&a, b"first").unwrap();
        std::fs::write(&b, b"second").unwrap();
        let key = source_key(&[a.clone(), b.clone()], "tolerance=30").unwrap();
        assert!(key.starts_with("xxh3-") && key.ends_with(" tolerance=30"));
        // Same bytes rewritten later: same key.
        std::fs::write(&a, b"first").unwrap();
        assert_eq!(source_key(&[a.clone(), b.clone()], "tolerance=30").unwrap(), key);
        assert_ne!(source_key(&[a.clone(), b.clone()], "tolerance=40").unwrap(), key);
        assert_ne!(source_key(&[b.clone(), a.clone()], "tolerance=30").unwrap(), key);
        // Moving bytes across the file boundary changes the key (lengths are hashed).
        std::fs::write(&a, b"firsts").unwrap();
        std::fs::write(&b, b"econd").unwrap();
        assert_ne!(source_key(&[a.clone(), b.clone()], "tolerance=30").unwrap(), key);

        let cached = dir.path().join("c.exr");
        assert!(!is_current(&cached, &key));
        std::fs::write(&cached, b"x").unwrap();
        assert!(!is_current(&cached, &key));
        store_key(&cached, &key).unwrap();
        assert!(is_current(&cached, &key));
        assert_eq!(key_path(&cached), dir.path().join("c.exr.source"));
        let err = source_key(&[dir.path().join("missing.png")], "").unwrap_err().to_string();
        assert!(err.contains("missing.png"), "{err}");
    }
}
