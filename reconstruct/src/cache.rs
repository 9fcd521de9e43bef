//! The reconstructed template is cached in the capture like the distance transforms:
//! `cache/template/` holds `mesh.obj`, `hull.obj`, the options it was made with and its
//! report. It is reused while the options are the same and it is newer than every mask
//! (or keyed image) of the frame.

use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime};

use vinecs::TriMesh;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs_datasets::error::{read_json, write_json};
use vinecs_datasets::{Capture, KeyOptions};

use crate::{ReconstructError, ReconstructOptions, ReconstructReport, Reconstruction, reconstruct};

pub fn cache_dir(capture: &Capture) -> PathBuf {
    capture.root.join("cache").join("template")
}

fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    #[error(transparent)]
    Reconstruct(#[from] ReconstructError),
    #[error("{path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// Writes a reconstruction into `dir`: `mesh.obj`, `hull.obj`, `report.json`, `options.json`.
pub fn write_reconstruction(dir: &Path, r: &Reconstruction, options: &ReconstructOptions) -> Result<(), CacheError> {
    let err =
        |path: &Path, e: &dyn std::fmt::Display| CacheError::Write { path: path.to_path_buf(), message: e.to_string() };
    std::fs::create_dir_all(dir).map_err(|e| err(dir, &e))?;
    write_mesh(&dir.join("hull.obj"), &r.hull).map_err(|e| err(&dir.join("hull.obj"), &e))?;
    write_json(&dir.join("report.json"), &r.report).map_err(|e| err(&dir.join("report.json"), &e))?;
    write_json(&dir.join("options.json"), options).map_err(|e| err(&dir.join("options.json"), &e))?;
    // The mesh last: its time stamp is what marks the cache complete.
    write_mesh(&dir.join("mesh.obj"), &r.mesh).map_err(|e| err(&dir.join("mesh.obj"), &e))
}

/// The cached reconstruction, if it is complete, made with `options` and newer than the
/// frame's masks.
fn cached(capture: &Capture, options: &ReconstructOptions) -> Option<TriMesh> {
    let dir = cache_dir(capture);
    let mesh_time = modified(&dir.join("mesh.obj"))?;
    let stored: ReconstructOptions = read_json(&dir.join("options.json")).ok()?;
    if &stored != options {
        tracing::info!("{}: made with other options; reconstructing again", dir.display());
        return None;
    }
    let frame = options.frame.unwrap_or(capture.subject.canonical_frame);
    let stale =
        (0..capture.cameras.len()).any(|c| modified(&capture.mask_source_path(c, frame)).is_none_or(|m| m > mesh_time));
    if stale {
        tracing::info!("{}: older than the masks of frame {frame}; reconstructing again", dir.display());
        return None;
    }
    match read_mesh(&dir.join("mesh.obj")) {
        Ok(mesh) => Some(mesh),
        Err(e) => {
            tracing::warn!("{e}; reconstructing again");
            None
        }
    }
}

/// The capture's template when it has none: the cached reconstruction, or a new one (logged,
/// with its time and where it went). A capture folder that cannot be written to still gets
/// its template, without the cache.
pub fn cached_template(
    capture: &Capture,
    options: &ReconstructOptions,
    key: &KeyOptions,
    show_progress: bool,
) -> Result<TriMesh, CacheError> {
    if let Some(mesh) = cached(capture, options) {
        tracing::info!("template: reconstructed earlier, from {}", cache_dir(capture).join("mesh.obj").display());
        return Ok(mesh);
    }
    tracing::info!(
        "{}: no template; reconstructing it from the canonical frame's images",
        capture.template_path().display()
    );
    let started = Instant::now();
    let progress = progress_bar(show_progress);
    let reconstruction = reconstruct(capture, options, key, &progress)?;
    progress.finish_and_clear();
    let dir = cache_dir(capture);
    match write_reconstruction(&dir, &reconstruction, options) {
        Ok(()) => tracing::info!(
            "template reconstructed in {:.0} s ({} vertices): {}",
            started.elapsed().as_secs_f64(),
            reconstruction.mesh.vertex_count(),
            dir.join("mesh.obj").display()
        ),
        Err(e) => tracing::warn!("{e}; the reconstruction is used but not cached"),
    }
    Ok(reconstruction.mesh)
}

pub fn progress_bar(show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("reconstruct {bar:30} {pos}/{len} {elapsed} {msg}")
            .expect("valid template"),
    );
    bar
}

/// Reads a report written by [`write_reconstruction`].
pub fn read_report(dir: &Path) -> Option<ReconstructReport> {
    read_json(&dir.join("report.json")).ok()
}
