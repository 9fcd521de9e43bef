//! Writing the JSON files of a capture from in-memory data, for the generator and for
//! converters from other capture formats. Images are written by the caller.

use std::collections::BTreeMap;
use std::path::Path;

use vinecs::{Camera, Pose, Skeleton};

use crate::capture::Subject;
use crate::error::{CaptureError, write_json};
use crate::format::*;

fn f64s<const N: usize>(v: [f32; N]) -> [f64; N] {
    v.map(|x| x as f64)
}

pub fn camera_entry(c: &Camera) -> CameraEntry {
    CameraEntry {
        name: c.name.clone(),
        width: c.width,
        height: c.height,
        k: [[c.fx as f64, c.skew as f64, c.cx as f64], [0.0, c.fy as f64, c.cy as f64], [0.0, 0.0, 1.0]],
        // Rows of R are the columns of its transpose.
        r: c.rotation.transpose().to_cols_array_2d().map(f64s),
        t: f64s(c.translation.to_array()),
        distortion: c.has_distortion().then(|| f64s(c.distortion)),
    }
}

/// Writes `subject.json`, `cameras.json`, `skeleton.json` and `motion.json` into `dir`
/// (each atomically).
pub fn write_metadata(
    dir: &Path,
    subject: &Subject,
    cameras: &[Camera],
    skeleton: &Skeleton,
    motion: &BTreeMap<u32, Pose>,
) -> Result<(), CaptureError> {
    let mut splits = BTreeMap::new();
    splits.insert("train".to_string(), subject.train.clone());
    if !subject.test.is_empty() {
        splits.insert("test".to_string(), subject.test.clone());
    }
    write_json(
        &dir.join("subject.json"),
        &SubjectFile {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            name: subject.name.clone(),
            units: "meters".into(),
            up: f64s(subject.up.to_array()),
            fps: subject.fps as f64,
            canonical_frame: subject.canonical_frame,
            splits,
            background: subject.background,
            parsing_labels: subject.parsing_labels.clone(),
        },
    )?;
    write_json(&dir.join("cameras.json"), &CamerasFile { cameras: cameras.iter().map(camera_entry).collect() })?;
    let joints = skeleton
        .joints
        .iter()
        .map(|j| JointEntry {
            name: j.name.clone(),
            parent: j.parent.map_or(-1, |p| p as i64),
            offset: f64s(j.offset.to_array()),
            rotation: Some(f64s(j.rest_rotation.to_array())),
        })
        .collect();
    write_json(&dir.join("skeleton.json"), &SkeletonFile { joints })?;
    write_motion(&dir.join("motion.json"), motion)
}

/// Writes `motion` to `file` (atomically) in the format of `motion.json`.
pub fn write_motion(file: &Path, motion: &BTreeMap<u32, Pose>) -> Result<(), CaptureError> {
    let frames = motion
        .iter()
        .map(|(&frame, p)| FrameEntry {
            frame,
            root_translation: f64s(p.root_translation.to_array()),
            rotations: p.rotations.iter().map(|r| f64s(r.to_array())).collect(),
        })
        .collect();
    write_json(file, &MotionFile { frames })
}
