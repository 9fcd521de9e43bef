//! The embedded default subject (CesiumMan, CC-BY 4.0 by Cesium) and the default capture
//! rendered from it on first use into a cache folder.

use std::path::{Path, PathBuf};

use crate::error::{CaptureError, write_json};
use crate::generator::{GeneratorOptions, UP, generate};
use crate::gltf_character::{Character, CharacterError};

/// CesiumMan.gltf, embedded so that the binaries run with no files at hand.
pub const CESIUM_MAN_GLTF: &[u8] = include_bytes!("../assets/CesiumMan.gltf");
pub const CESIUM_MAN_ATTRIBUTION: &str =
    "\"CesiumMan\" by Cesium, from the Khronos Group glTF Sample Models, licensed under CC-BY 4.0";

/// Bump when the generator's output for the default options changes, so caches refresh.
const DEFAULT_CAPTURE_VERSION: u32 = 2;
const COMPLETE_MARKER: &str = "generator.json";

pub fn cesium_man() -> Result<Character, CharacterError> {
    let mut character = Character::from_slice(CESIUM_MAN_GLTF, "CesiumMan.gltf (embedded)", UP)?;
    character.name = "cesiumman".into();
    Ok(character)
}

/// `$VINECS_CACHE`, else `$XDG_CACHE_HOME/vinecs`, else `~/.cache/vinecs`.
pub fn cache_root() -> PathBuf {
    if let Some(dir) = std::env::var_os("VINECS_CACHE") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(dir).join("vinecs");
    }
    let home = std::env::var_os("HOME").map(PathBuf::from).unwrap_or_else(std::env::temp_dir);
    home.join(".cache").join("vinecs")
}

pub fn default_capture_dir() -> PathBuf {
    cache_root().join(format!("cesiumman-v{DEFAULT_CAPTURE_VERSION}"))
}

/// `data`, or the default capture (rendered first if needed) when the user named none.
pub fn data_or_default(data: Option<&Path>, show_progress: bool) -> Result<PathBuf, CaptureError> {
    match data {
        Some(dir) => Ok(dir.to_path_buf()),
        None => ensure_default_capture(show_progress),
    }
}

/// The default capture's folder, rendering it first if it is not there yet. Rendering goes
/// to a temporary sibling folder that is renamed when complete, so an interrupted run never
/// leaves a half-written capture behind; a lock file beside it makes a second process (two
/// commands, or test binaries run side by side) wait for the first one's render.
pub fn ensure_default_capture(show_progress: bool) -> Result<PathBuf, CaptureError> {
    let dir = default_capture_dir();
    if dir.join(COMPLETE_MARKER).exists() {
        return Ok(dir);
    }
    let lock_path = dir.with_extension("lock");
    if let Some(parent) = lock_path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| CaptureError::io(parent, e))?;
    }
    let lock = std::fs::File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| CaptureError::io(&lock_path, e))?;
    // Released when `lock` is dropped, also when rendering fails.
    lock.lock().map_err(|e| CaptureError::io(&lock_path, e))?;
    if dir.join(COMPLETE_MARKER).exists() {
        return Ok(dir);
    }
    let partial = dir.with_extension("partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial).map_err(|e| CaptureError::io(&partial, e))?;
    }
    tracing::info!("rendering the default capture (CesiumMan) into {}", dir.display());
    let character = cesium_man().map_err(|e| CaptureError::content(&dir, e.to_string()))?;
    let options = GeneratorOptions::default();
    generate(&character, &options, &partial, show_progress)?;
    std::fs::write(partial.join("ATTRIBUTION.txt"), format!("{CESIUM_MAN_ATTRIBUTION}\n"))
        .map_err(|e| CaptureError::io(&partial, e))?;
    write_json(&partial.join(COMPLETE_MARKER), &options)?;
    if dir.exists() {
        // A folder without the marker is an earlier incomplete render of our own cache.
        std::fs::remove_dir_all(&dir).map_err(|e| CaptureError::io(&dir, e))?;
    }
    std::fs::rename(&partial, &dir).map_err(|e| CaptureError::io(&dir, e))?;
    Ok(dir)
}
