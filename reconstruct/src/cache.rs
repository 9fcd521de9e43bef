//! The reconstructed template is cached in the capture like the distance transforms:
//! `cache/template/` holds `mesh.obj`, `hull.obj`, the options it was made with and its
//! report. It is reused while it was made from the same options and keying and from the
//! same bytes of the frame's images and masks (`mesh.obj.source`, a content hash).

use std::path::{Path, PathBuf};
use std::time::Instant;

use vinecs::TriMesh;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs_datasets::Capture;
use vinecs_datasets::error::{read_json, write_json};
use vinecs_datasets::source_key::{is_current, key_path, source_key, store_key};

use crate::{ReconstructError, ReconstructOptions, ReconstructReport, Reconstruction, reconstruct};

pub fn cache_dir(capture: &Capture) -> PathBuf {
    capture.root.join("cache").join("template")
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
    // The mesh last; its key (`mesh.obj.source`, written by the caller) marks the cache complete.
    write_mesh(&dir.join("mesh.obj"), &r.mesh).map_err(|e| err(&dir.join("mesh.obj"), &e))
}

/// What a reconstruction of `frame` of `capture` with `options` is made from: the bytes of the frame's
/// images and masks, the options and the keying.
fn source(capture: &Capture, frame: u32, options: &ReconstructOptions) -> Result<String, CacheError> {
    let mut files = Vec::new();
    for c in 0..capture.cameras.len() {
        files.push(capture.image_path(c, frame));
        if capture.has_masks {
            files.push(capture.mask_path(c, frame));
        }
    }
    let options = serde_json::to_string(options).expect("options serialise");
    let recipe = format!("template v1, frame {frame}, {}, {options}", capture.mask_recipe());
    source_key(&files, &recipe).map_err(|e| CacheError::Write { path: capture.root.clone(), message: e.to_string() })
}

/// The cached reconstruction, if it is complete and made from `source`.
fn cached(capture: &Capture, source: &str) -> Option<TriMesh> {
    let mesh = cache_dir(capture).join("mesh.obj");
    if !mesh.exists() {
        return None;
    }
    if !is_current(&mesh, source) {
        tracing::info!(
            "{}: made from other images, masks or options; reconstructing again",
            cache_dir(capture).display()
        );
        return None;
    }
    match read_mesh(&mesh) {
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
    show_progress: bool,
) -> Result<TriMesh, CacheError> {
    let frame = options.frame_of(capture);
    let source = source(capture, frame, options)?;
    if let Some(mesh) = cached(capture, &source) {
        tracing::info!("template: reconstructed earlier, from {}", cache_dir(capture).join("mesh.obj").display());
        return Ok(mesh);
    }
    tracing::info!(
        "{}: no template; reconstructing it from the images of frame {}",
        capture.template_path().display(),
        frame
    );
    let started = Instant::now();
    let progress = progress_bar(show_progress);
    let reconstruction = reconstruct(capture, options, &progress)?;
    progress.finish_and_clear();
    let dir = cache_dir(capture);
    let _ = std::fs::remove_file(key_path(&dir.join("mesh.obj")));
    let written = write_reconstruction(&dir, &reconstruction, options).and_then(|()| {
        let mesh = dir.join("mesh.obj");
        store_key(&mesh, &source).map_err(|e| CacheError::Write { path: mesh, message: e.to_string() })
    });
    match written {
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
