//! `character.json`, the description of an exported character: skeleton, canonical pose, the
//! pose the networks expect, the encodings and the inputs and outputs of every graph. The
//! exporter writes it and the runtime reads it; a Python or C++ user reads it by hand, so every
//! field is plain data with its meaning in the text below and in the README.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::RuntimeError;
use crate::limits::MAX_COORDINATE;

/// Most encoding frequencies a graph may take: 2^19 pi is already far below f32's resolution
/// of a template coordinate, so more are a damaged file (the trainer caps them at 20 too).
const MAX_FREQUENCIES: usize = 20;
/// Most point features (SkinNet's first-layer width) an export may declare: the trainer's
/// widest network.
const MAX_FEATURES: usize = 4096;
/// Most template vertices and triangles an export may declare.
const MAX_TEMPLATE_ELEMENTS: usize = 50_000_000;

pub const MANIFEST_FILE: &str = "character.json";
pub const FORMAT: &str = "vinecs-character";
/// Bumped whenever a reader of the previous version would misread a file (2: SkinNet in two
/// graphs, the point features computed once).
pub const FORMAT_VERSION: u32 = 2;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub subject: String,
    /// Length unit of every position (the capture's).
    pub units: String,
    /// World up axis; the normalised pose drops the root's twist about it.
    pub up: [f32; 3],
    pub skeleton: Vec<JointEntry>,
    /// The pose of the template (the capture's canonical frame).
    pub canonical_pose: PoseEntry,
    pub normalized_pose: NormalizedPoseSpec,
    pub template: TemplateSpec,
    pub skinning: SkinningSpec,
    pub albedo_net: GraphSpec,
    /// Absent for runs trained without ShadowNet.
    pub shadow_net: Option<GraphSpec>,
    /// Offsets of loose garments that follow the motion; absent for runs trained without them
    /// (and from earlier exports).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_offsets: Option<MotionOffsetsSpec>,
}

/// The motion offsets' network in two graphs, as SkinNet's: `point_graph` maps encoded points
/// to their first-layer features (once per point set), `graph` maps those, the frame's
/// normalised pose and its motion features to an offset of every point, in metres.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotionOffsetsSpec {
    pub point_graph: GraphSpec,
    pub graph: GraphSpec,
    pub space: OffsetSpace,
    pub motion_features: MotionFeaturesSpec,
    /// Whether a still motion (every motion feature zero) has no offsets, as the network was
    /// built (`o = f(x, pose, m) - f(x, pose, 0)`): a runtime may skip the graph then.
    pub zero_when_still: bool,
}

/// Where an offset moves a point.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum OffsetSpace {
    /// Added to the canonical point before skinning: `v = LBS(x + o, W)`.
    Canonical,
    /// Rotated by the root's skinning transform and added after skinning: `v = LBS(x, W) + R_root o`.
    Posed,
}

/// The motion input of [`MotionOffsetsSpec::graph`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotionFeaturesSpec {
    /// `6 J + 8`.
    pub length: usize,
    pub layout: String,
    pub window: String,
}

/// A joint in the capture format's convention (docs/DATASET.md): local transform
/// `T(offset [+ root translation]) * R(rotation) * R(pose)`, parents first.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointEntry {
    pub name: String,
    /// Index of the parent joint, -1 for the root.
    pub parent: i64,
    pub offset: [f32; 3],
    /// Rest orientation relative to the parent, unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
}

/// A skeletal pose: root translation and one local axis-angle rotation per joint (radians).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseEntry {
    pub root_translation: [f32; 3],
    pub rotations: Vec<[f32; 3]>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NormalizedPoseSpec {
    /// `3 J`.
    pub length: usize,
    pub layout: String,
    pub removed: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TemplateSpec {
    /// Binary PLY of the canonical template with normals and AlbedoNet's colours.
    pub file: String,
    pub vertices: usize,
    pub faces: usize,
    /// `.npy`, float32 `[N, J]`: the initial (bone-heat) weights at the template's vertices.
    pub initial_weights: String,
}

/// How the character's skinning weights are computed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SkinningSpec {
    /// Pose-dependent: SkinNet, `softmax(log(W_0 + prior_epsilon) + f(gamma(x), pose))`, in two
    /// graphs: `point_graph` maps encoded points to their pose-independent first-layer features
    /// (once per point set), `graph` maps those, a pose and the prior logits to weights.
    SkinNet { point_graph: GraphSpec, graph: GraphSpec, prior_epsilon: f32 },
    /// The same weights in every pose (the `static` variant): `.npy` float32 `[N, J]`.
    FixedWeights { file: String },
}

/// One ONNX graph: its file, the encoding its point inputs take, and its inputs and outputs
/// in order.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    pub file: String,
    pub encoding: EncodingSpec,
    pub inputs: Vec<TensorSpec>,
    pub outputs: Vec<TensorSpec>,
}

/// NeRF's positional encoding, computed outside the graphs (ONNX exporters do not lower
/// `sin` / `cos` everywhere, and template points are constants): `x' = (x - centre) /
/// half_extent`, then `[x', sin(2^0 pi x'), cos(2^0 pi x'), ..., sin(2^(L-1) pi x'),
/// cos(2^(L-1) pi x')]`, each `sin` / `cos` block over the three axes: `3 + 6 L` values.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EncodingSpec {
    pub centre: [f32; 3],
    pub half_extent: f32,
    pub frequencies: usize,
}

impl GraphSpec {
    /// The fixed second axis of the first output (`[points, C]`), if it has one.
    pub fn output_columns(&self) -> Option<usize> {
        match self.outputs.first().map(|o| o.shape.as_slice()) {
            Some([_, Dimension::Fixed(c)]) if *c > 0 => Some(*c),
            _ => None,
        }
    }
}

impl EncodingSpec {
    pub fn dims(&self) -> usize {
        3 + 6 * self.frequencies
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TensorSpec {
    pub name: String,
    /// Sizes; a string names a dynamic axis (for example "points").
    pub shape: Vec<Dimension>,
    pub dtype: String,
    pub description: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Dimension {
    Fixed(usize),
    Dynamic(String),
}

impl Manifest {
    /// Reads `DIR/character.json` and checks its format, version and internal consistency.
    pub fn read(dir: &Path) -> Result<Manifest, RuntimeError> {
        let path = dir.join(MANIFEST_FILE);
        let text =
            std::fs::read_to_string(&path).map_err(|e| RuntimeError::file(&path, format!("cannot read: {e}")))?;
        let value: serde_json::Value =
            // A leading byte-order mark (some editors write one) is ignored, as RFC 8259 allows.
            serde_json::from_str(text.strip_prefix('\u{feff}').unwrap_or(&text))
                .map_err(|e| RuntimeError::file(&path, format!("not JSON: {e}")))?;
        let format = value.get("format").and_then(|f| f.as_str());
        if format != Some(FORMAT) {
            return Err(RuntimeError::file(&path, format!("field `format`: expected \"{FORMAT}\", found {format:?}")));
        }
        let version = value.get("version").and_then(|v| v.as_u64());
        if version != Some(FORMAT_VERSION as u64) {
            return Err(RuntimeError::file(
                &path,
                format!(
                    "field `version`: this runtime reads version {FORMAT_VERSION}, the file is version {}; re-export the run with this release",
                    version.map_or("missing".to_string(), |v| v.to_string())
                ),
            ));
        }
        let manifest: Manifest =
            serde_json::from_value(value).map_err(|e| RuntimeError::file(&path, format!("invalid: {e}")))?;
        manifest.validate().map_err(|message| RuntimeError::file(&path, message))?;
        Ok(manifest)
    }

    pub fn write(&self, dir: &Path) -> Result<(), RuntimeError> {
        let path = dir.join(MANIFEST_FILE);
        let text = serde_json::to_string_pretty(self).expect("a manifest serialises");
        std::fs::write(&path, text + "\n").map_err(|e| RuntimeError::file(&path, format!("cannot write: {e}")))
    }

    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    fn validate(&self) -> Result<(), String> {
        let j = self.skeleton.len();
        if j == 0 {
            return Err("field `skeleton`: no joints".into());
        }
        for (i, joint) in self.skeleton.iter().enumerate() {
            let field = format!("field `skeleton[{i}]` ({})", joint.name);
            let parent_ok = if i == 0 { joint.parent == -1 } else { joint.parent >= 0 && (joint.parent as usize) < i };
            if !parent_ok {
                return Err(format!(
                    "{field}: parent {} (the first joint is the root, parent -1; the others name an earlier joint)",
                    joint.parent
                ));
            }
            if !joint.offset.iter().all(|v| v.abs() <= MAX_COORDINATE) || !joint.rotation.iter().all(|v| v.is_finite())
            {
                return Err(format!(
                    "{field}: offset and rotation must be finite, the offset within {MAX_COORDINATE} m"
                ));
            }
            let norm = joint.rotation.iter().map(|v| v * v).sum::<f32>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(format!("{field}: rotation {:?} is not a unit quaternion (norm {norm})", joint.rotation));
            }
        }
        if self.canonical_pose.rotations.len() != j {
            return Err(format!(
                "field `canonical_pose.rotations`: {} rotations for {j} joints",
                self.canonical_pose.rotations.len()
            ));
        }
        if self.normalized_pose.length != 3 * j {
            return Err(format!(
                "field `normalized_pose.length`: {} for {j} joints (expected {})",
                self.normalized_pose.length,
                3 * j
            ));
        }
        if let SkinningSpec::SkinNet { point_graph, .. } = &self.skinning
            && point_graph.output_columns().is_none_or(|h| h > MAX_FEATURES)
        {
            return Err(format!(
                "field `skinning.point_graph.outputs[0].shape`: expected [\"points\", H] with 0 < H <= {MAX_FEATURES}"
            ));
        }
        if !self.up.iter().all(|v| v.is_finite()) || self.up.iter().map(|v| v * v).sum::<f32>() < 1e-12 {
            return Err(format!("field `up`: {:?} is not a direction", self.up));
        }
        for (field, count) in [("template.vertices", self.template.vertices), ("template.faces", self.template.faces)] {
            if count == 0 || count > MAX_TEMPLATE_ELEMENTS {
                return Err(format!("field `{field}`: {count}, expected 1 to {MAX_TEMPLATE_ELEMENTS}"));
            }
        }
        let mut files = vec![
            ("template.file".to_string(), &self.template.file),
            ("template.initial_weights".to_string(), &self.template.initial_weights),
        ];
        let mut graphs = vec![("albedo_net", &self.albedo_net)];
        if let Some(shadow) = &self.shadow_net {
            graphs.push(("shadow_net", shadow));
        }
        match &self.skinning {
            SkinningSpec::SkinNet { point_graph, graph, prior_epsilon } => {
                // The prior is log(W_0 + epsilon): zero or negative makes it -inf or NaN.
                if !(*prior_epsilon > 0.0 && *prior_epsilon <= 1.0) {
                    return Err(format!(
                        "field `skinning.prior_epsilon`: {prior_epsilon}, expected a number in (0, 1]"
                    ));
                }
                graphs.push(("skinning.point_graph", point_graph));
                graphs.push(("skinning.graph", graph));
            }
            SkinningSpec::FixedWeights { file } => files.push(("skinning.file".to_string(), file)),
        }
        if let Some(offsets) = &self.motion_offsets {
            if offsets.point_graph.output_columns().is_none_or(|h| h > MAX_FEATURES) {
                return Err(format!(
                    "field `motion_offsets.point_graph.outputs[0].shape`: expected [\"points\", H] with 0 < H <= {MAX_FEATURES}"
                ));
            }
            if offsets.graph.output_columns() != Some(3) {
                return Err("field `motion_offsets.graph.outputs[0].shape`: expected [\"points\", 3]".into());
            }
            let expected = vinecs_kinematics::motion_feature_count(j);
            if offsets.motion_features.length != expected {
                return Err(format!(
                    "field `motion_offsets.motion_features.length`: {} for {j} joints (expected 6 x {j} + 8 = {expected})",
                    offsets.motion_features.length
                ));
            }
            graphs.push(("motion_offsets.point_graph", &offsets.point_graph));
            graphs.push(("motion_offsets.graph", &offsets.graph));
        }
        for (field, graph) in &graphs {
            let e = &graph.encoding;
            if !e.centre.iter().all(|v| v.abs() <= MAX_COORDINATE) {
                return Err(format!("field `{field}.encoding.centre`: {:?} is not a finite position", e.centre));
            }
            if !(e.half_extent > 0.0 && e.half_extent <= MAX_COORDINATE) {
                return Err(format!(
                    "field `{field}.encoding.half_extent`: {}, expected a positive length of at most {MAX_COORDINATE} m",
                    e.half_extent
                ));
            }
            if e.frequencies > MAX_FREQUENCIES {
                return Err(format!(
                    "field `{field}.encoding.frequencies`: {}, expected at most {MAX_FREQUENCIES}",
                    e.frequencies
                ));
            }
        }
        files.extend(graphs.iter().map(|(field, graph)| (format!("{field}.file"), &graph.file)));
        for (field, file) in files {
            // Every file of an export lies in its folder: a name, not a path.
            let plain = !file.is_empty() && file != "." && file != ".." && !file.contains(['/', '\\']);
            if !plain {
                return Err(format!("field `{field}`: {file:?} is not a file name inside the export folder"));
            }
        }
        Ok(())
    }
}
