//! The JSON files of the capture format, version 1 (docs/DATASET.md), exactly as written
//! on disk. Unknown fields are rejected, so a misspelt key is an error rather than a
//! silently ignored setting. Semantic checks live in [`crate::validate`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub const FORMAT_NAME: &str = "vinecs-dataset";
pub const FORMAT_VERSION: u32 = 1;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubjectFile {
    pub format: String,
    pub version: u32,
    pub name: String,
    pub units: String,
    pub up: [f64; 3],
    pub fps: f64,
    pub canonical_frame: u32,
    pub splits: BTreeMap<String, Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<[u8; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parsing_labels: Option<Vec<String>>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CamerasFile {
    pub cameras: Vec<CameraEntry>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraEntry {
    pub name: String,
    pub width: u32,
    pub height: u32,
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    #[serde(rename = "R")]
    pub r: [[f64; 3]; 3],
    pub t: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f64; 5]>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SkeletonFile {
    pub joints: Vec<JointEntry>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointEntry {
    pub name: String,
    pub parent: i64,
    pub offset: [f64; 3],
    /// Unit quaternion `[x, y, z, w]`; identity when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f64; 4]>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotionFile {
    pub frames: Vec<FrameEntry>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FrameEntry {
    pub frame: u32,
    pub root_translation: [f64; 3],
    pub rotations: Vec<[f64; 3]>,
}

/// `images/<camera>/<frame>.png` with the frame as six digits.
pub fn frame_file_name(frame: u32) -> String {
    format!("{frame:06}.png")
}
