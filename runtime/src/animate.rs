//! What the `animate` binary does: pose a character on every frame of a motion and write one
//! PLY per frame, named by the motion's own frame number in six digits (frame 120 ->
//! `OUT/000120.ply`, as in docs/DATASET.md).

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

use crate::character::Character;
use crate::error::RuntimeError;
use crate::motion::read_any_motion;
use crate::ply::write_ply;

/// Poses the export in `export` on `motion` (a motion.json or a glTF clip) into `out`
/// (created); returns the written files.
pub fn animate(export: &Path, motion: &Path, out: &Path, progress: bool) -> Result<Vec<PathBuf>, RuntimeError> {
    let character = Character::open(export)?;
    let frames = read_any_motion(motion, &character.manifest.skeleton)?;
    std::fs::create_dir_all(out)
        .map_err(|e| RuntimeError::file(out, format!("cannot create the output directory: {e}")))?;
    let bar = if progress { ProgressBar::new(frames.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed} < {eta}]").expect("template"));
    bar.set_message("posing");
    let mut written = Vec::with_capacity(frames.len());
    for frame in &frames {
        let vertices = character.pose(&frame.pose)?;
        let path = out.join(format!("{:06}.ply", frame.frame));
        write_ply(&path, &vertices, &character.template.faces)?;
        written.push(path);
        bar.inc(1);
    }
    bar.finish();
    Ok(written)
}
