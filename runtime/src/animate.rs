//! What the `animate` binary does: pose a character on every frame of a motion and write one
//! PLY per frame, named by the motion's own frame number in six digits (frame 120 ->
//! `OUT/000120.ply`, as in docs/DATASET.md).

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use vinecs_output::{Existing, StagedDir};

use crate::character::Character;
use crate::error::RuntimeError;
use crate::motion::read_any_motion;
use crate::ply::write_ply;

/// What an output folder of posed meshes may already hold: an earlier one, replaced.
pub const POSED_MESHES: Existing<'static> = Existing::Replace {
    what: "posed meshes of an earlier `animate` or `pose` (NNNNNN.ply files only)",
    is_own: &holds_only_posed_meshes,
};

/// Poses the export in `export` on `motion` (a motion.json or a glTF clip) into `out`;
/// returns the written files. A character with motion offsets follows the motion: each frame
/// after the two listed before it. `out` must be absent, empty or an earlier `animate` output
/// (posed meshes only), which is replaced; nothing appears there unless every frame is posed.
pub fn animate(export: &Path, motion: &Path, out: &Path, progress: bool) -> Result<Vec<PathBuf>, RuntimeError> {
    let staged = StagedDir::begin(out, "--out", POSED_MESHES)?;
    let character = Character::open(export)?;
    let frames = read_any_motion(motion, &character.manifest.skeleton)?;
    let bar = if progress { ProgressBar::new(frames.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed} < {eta}]").expect("template"));
    bar.set_message("posing");
    let mut names = Vec::with_capacity(frames.len());
    for (k, frame) in frames.iter().enumerate() {
        // The motion offsets see each frame after the two before it in the motion's order, the
        // first frames repeating the first.
        let window = vinecs_kinematics::clip_window(&frames, k).map(|f| &f.pose);
        // Finite by construction (poses, template and weights are checked where they are read);
        // `write_ply` refuses anything else.
        let vertices = character.pose_in_motion(window)?;
        let name = format!("{:06}.ply", frame.frame);
        write_ply(&staged.path().join(&name), &vertices, &character.template.faces)?;
        names.push(name);
        bar.inc(1);
    }
    bar.finish();
    let out = staged.commit()?;
    Ok(names.into_iter().map(|name| out.join(name)).collect())
}

/// Whether `dir` holds nothing but `NNNNNN.ply` files, as `animate` (and `pose`) write.
pub fn holds_only_posed_meshes(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else { return false };
    entries.into_iter().all(|entry| {
        entry.is_ok_and(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            e.path().is_file()
                && name.len() > 4
                && name.ends_with(".ply")
                && name[..name.len() - 4].bytes().all(|b| b.is_ascii_digit())
        })
    })
}
