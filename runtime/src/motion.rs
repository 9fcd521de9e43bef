//! Motions to animate a character with: a capture's `motion.json` (docs/DATASET.md), each
//! frame checked against the character's skeleton.

use std::path::Path;

use serde::Deserialize;

use crate::error::RuntimeError;
use crate::skeleton::Pose;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionFile {
    frames: Vec<FrameEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameEntry {
    frame: u32,
    root_translation: [f64; 3],
    rotations: Vec<[f64; 3]>,
}

/// One frame of a motion: its own frame number and the pose.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionFrame {
    pub frame: u32,
    pub pose: Pose,
}

/// Reads `motion.json` for a skeleton of `joints` joints; frame numbers must be unique.
pub fn read_motion(path: &Path, joints: usize) -> Result<Vec<MotionFrame>, RuntimeError> {
    let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::file(path, format!("cannot read: {e}")))?;
    let motion: MotionFile =
        serde_json::from_str(&text).map_err(|e| RuntimeError::file(path, format!("invalid motion: {e}")))?;
    let mut seen = std::collections::HashSet::new();
    let mut frames = Vec::with_capacity(motion.frames.len());
    for (i, entry) in motion.frames.iter().enumerate() {
        if !seen.insert(entry.frame) {
            return Err(RuntimeError::file(path, format!("frames[{i}]: frame {} appears twice", entry.frame)));
        }
        let to_f32 = |v: [f64; 3]| v.map(|x| x as f32);
        let rotations: Vec<[f32; 3]> = entry.rotations.iter().map(|r| to_f32(*r)).collect();
        let field = format!("frames[{i}] (frame {})", entry.frame);
        let pose = Pose::new(&rotations, to_f32(entry.root_translation), joints, &field)
            .map_err(|e| RuntimeError::file(path, e.to_string()))?;
        frames.push(MotionFrame { frame: entry.frame, pose });
    }
    if frames.is_empty() {
        return Err(RuntimeError::file(path, "field `frames`: no frames"));
    }
    Ok(frames)
}
