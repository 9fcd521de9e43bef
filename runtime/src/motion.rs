//! Motions to animate a character with: a capture's `motion.json` (docs/DATASET.md) or a glTF
//! animation clip, each frame checked against the character's skeleton.

use std::path::Path;

use serde::Deserialize;

use crate::error::RuntimeError;
use crate::manifest::JointEntry;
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
        // A leading byte-order mark (some editors write one) is ignored, as RFC 8259 allows.
        serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text))
            .map_err(|e| RuntimeError::file(path, format!("invalid motion: {e}")))?;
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

/// Reads a motion for `skeleton`: a `motion.json`, or the first animation of a `.glb` /
/// `.gltf` whose nodes carry the skeleton's joint names (for example one written by `export
/// --format gltf`). A clip's keyframes become frames 0, 1, ... in time order; a joint's pose
/// rotation is `rest^-1 * node rotation` and the root translation `node translation -
/// offset`, the inverse of DATASET.md's local transform. Joints the clip does not animate
/// keep their node's rotation.
pub fn read_any_motion(path: &Path, skeleton: &[JointEntry]) -> Result<Vec<MotionFrame>, RuntimeError> {
    let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match extension.as_str() {
        "glb" | "gltf" => read_gltf_clip(path, skeleton),
        _ => read_motion(path, skeleton.len()),
    }
}

fn read_gltf_clip(path: &Path, skeleton: &[JointEntry]) -> Result<Vec<MotionFrame>, RuntimeError> {
    // The gltf crate (1.4) panics when it reads a value it accepted but cannot represent (an
    // unknown animation path): that panic is the file's error.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse_gltf_clip(path, skeleton))).unwrap_or_else(|_| {
        Err(RuntimeError::file(
            path,
            "the glTF reader stopped on a value it cannot represent (an unknown enum such as an animation path, or an invalid reference)",
        ))
    })
}

fn parse_gltf_clip(path: &Path, skeleton: &[JointEntry]) -> Result<Vec<MotionFrame>, RuntimeError> {
    use glam::{Quat, Vec3};
    let error = |message: String| RuntimeError::file(path, message);
    let (document, buffers, _) = gltf::import(path).map_err(|e| error(format!("not a readable glTF file: {e}")))?;
    let animation = document.animations().next().ok_or_else(|| error("no animation".into()))?;
    let node_of: Vec<gltf::Node> = skeleton
        .iter()
        .map(|joint| {
            document
                .nodes()
                .find(|n| n.name() == Some(joint.name.as_str()))
                .ok_or_else(|| error(format!("no node named `{}` (a joint of the character's skeleton)", joint.name)))
        })
        .collect::<Result<_, _>>()?;
    let mut times: Option<Vec<f32>> = None;
    let mut rotations: Vec<Option<Vec<Quat>>> = vec![None; skeleton.len()];
    let mut root_translation: Option<Vec<Vec3>> = None;
    for channel in animation.channels() {
        let node = channel.target().node().index();
        let Some(joint) = node_of.iter().position(|n| n.index() == node) else { continue };
        let reader = channel.reader(|b| Some(&buffers[b.index()]));
        let inputs: Vec<f32> =
            reader.read_inputs().ok_or_else(|| error("a channel without keyframe times".into()))?.collect();
        match &times {
            Some(t) if *t != inputs => {
                return Err(error(format!(
                    "joint `{}`: its keyframe times differ from the other channels' (one set of keyframes per clip is supported)",
                    skeleton[joint].name
                )));
            }
            None => times = Some(inputs),
            _ => {}
        }
        match reader.read_outputs() {
            Some(gltf::animation::util::ReadOutputs::Rotations(q)) => {
                rotations[joint] = Some(q.into_f32().map(Quat::from_array).collect())
            }
            Some(gltf::animation::util::ReadOutputs::Translations(t)) if joint == 0 => {
                root_translation = Some(t.map(Vec3::from).collect())
            }
            _ => {}
        }
    }
    let times = times.ok_or_else(|| error("the animation moves none of the skeleton's joints".into()))?;
    let mut frames = Vec::with_capacity(times.len());
    for k in 0..times.len() {
        let pose_rotations: Vec<[f32; 3]> = skeleton
            .iter()
            .enumerate()
            .map(|(j, joint)| {
                let rest = Quat::from_array(joint.rotation).normalize();
                let local =
                    rotations[j].as_ref().map_or(Quat::from_array(node_of[j].transform().decomposed().1), |r| r[k]);
                let q = rest.inverse() * local.normalize();
                let q = if q.w < 0.0 { -q } else { q };
                let (axis, angle) = q.to_axis_angle();
                (if angle.abs() < 1e-12 { Vec3::ZERO } else { axis * angle }).to_array()
            })
            .collect();
        let root = root_translation.as_ref().map_or(Vec3::ZERO, |t| t[k] - Vec3::from(skeleton[0].offset));
        let field = format!("keyframe {k}");
        let pose =
            Pose::new(&pose_rotations, root.to_array(), skeleton.len(), &field).map_err(|e| error(e.to_string()))?;
        frames.push(MotionFrame { frame: k as u32, pose });
    }
    Ok(frames)
}
