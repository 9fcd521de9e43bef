//! A character exported by `export --format onnx`, opened once and posed for any skeletal
//! pose: SkinNet through tract, then linear blend skinning (Eq. 1-3 of the paper).

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::encoding::encode;
use crate::error::RuntimeError;
use crate::graph::Graph;
use crate::manifest::{Manifest, SkinningSpec};
use crate::ply::{Mesh, read_ply};
use crate::skeleton::{Pose, Skeleton, linear_blend_skinning};

/// How weights are computed for a pose.
enum Skinning {
    /// SkinNet with the template's encoded points `[N, E]` and prior logits `[N, J]`, which
    /// do not depend on the pose and are computed at open.
    Net {
        graph: Graph,
        encoded: Vec<f32>,
        encoding_dims: usize,
        prior: Vec<f32>,
    },
    Fixed(Vec<f32>),
}

pub struct Character {
    dir: PathBuf,
    pub manifest: Manifest,
    skeleton: Skeleton,
    canonical: Pose,
    up: Vec3,
    /// The canonical template (with AlbedoNet's colours).
    pub template: Mesh,
    template_points: Vec<Vec3>,
    skinning: Skinning,
}

fn read_weights(path: &Path, shape: [usize; 2]) -> Result<Vec<f32>, RuntimeError> {
    let bytes = std::fs::read(path).map_err(|e| RuntimeError::file(path, format!("cannot read: {e}")))?;
    let file = npyz::NpyFile::new(&bytes[..]).map_err(|e| RuntimeError::file(path, format!("not a .npy file: {e}")))?;
    let expected = [shape[0] as u64, shape[1] as u64];
    if file.shape() != expected {
        return Err(RuntimeError::file(path, format!("expected shape {expected:?}, found {:?}", file.shape())));
    }
    let values: Vec<f32> =
        file.into_vec().map_err(|e| RuntimeError::file(path, format!("expected float32 values: {e}")))?;
    if let Some(i) = values.iter().position(|w| !w.is_finite() || *w < 0.0) {
        return Err(RuntimeError::file(path, format!("entry {i} ({}) is not a finite non-negative weight", values[i])));
    }
    Ok(values)
}

impl Character {
    /// Opens an export directory: reads and checks `character.json`, the template and the
    /// weights, and loads SkinNet into tract for the template's vertex count.
    pub fn open(dir: &Path) -> Result<Character, RuntimeError> {
        let manifest = Manifest::read(dir)?;
        let j = manifest.joint_count();
        let skeleton = Skeleton::new(&manifest.skeleton);
        let canonical = Pose::from_entry(&manifest.canonical_pose, j, "character.json: canonical_pose")?;
        let template_path = dir.join(&manifest.template.file);
        let template = read_ply(&template_path)?;
        let n = template.positions.len();
        if n != manifest.template.vertices || template.faces.len() != manifest.template.faces {
            return Err(RuntimeError::file(
                &template_path,
                format!(
                    "{n} vertices and {} faces, but character.json says {} and {}",
                    template.faces.len(),
                    manifest.template.vertices,
                    manifest.template.faces
                ),
            ));
        }
        let skinning = match &manifest.skinning {
            SkinningSpec::SkinNet { graph, prior_epsilon } => {
                let initial = read_weights(&dir.join(&manifest.template.initial_weights), [n, j])?;
                let encoding_dims = graph.encoding.dims();
                let encoded = encode(&graph.encoding, &template.positions);
                let prior = initial.iter().map(|w| (w + prior_epsilon).ln()).collect();
                let shapes = [vec![n, encoding_dims], vec![1, 3 * j], vec![n, j]];
                let graph = Graph::load(&dir.join(&graph.file), &shapes)?;
                Skinning::Net { graph, encoded, encoding_dims, prior }
            }
            SkinningSpec::FixedWeights { file } => Skinning::Fixed(read_weights(&dir.join(file), [n, j])?),
        };
        let template_points = template.positions.iter().map(|p| Vec3::from(*p)).collect();
        let up = Vec3::from(manifest.up);
        Ok(Character { dir: dir.to_path_buf(), manifest, skeleton, canonical, up, template, template_points, skinning })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    pub fn vertex_count(&self) -> usize {
        self.template_points.len()
    }

    /// Joint names in skeleton order (the order of a pose's rotations).
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.manifest.skeleton.iter().map(|j| j.name.as_str())
    }

    /// A pose checked against this character's skeleton.
    pub fn checked_pose(&self, rotations: &[[f32; 3]], root_translation: [f32; 3]) -> Result<Pose, RuntimeError> {
        Pose::new(rotations, root_translation, self.joint_count(), "pose")
    }

    /// The skinning weights of the template's vertices in `pose`, row-major `[N, J]`.
    pub fn weights(&self, pose: &Pose) -> Result<Vec<f32>, RuntimeError> {
        match &self.skinning {
            Skinning::Fixed(weights) => Ok(weights.clone()),
            Skinning::Net { graph, encoded, encoding_dims, prior } => {
                let (n, j) = (self.vertex_count(), self.joint_count());
                let normalized = self.skeleton.normalized_pose(pose, self.up);
                graph.run(&[(encoded, &[n, *encoding_dims]), (&normalized, &[1, 3 * j]), (prior, &[n, j])])
            }
        }
    }

    /// The template's vertices in `pose` (world space, the capture's units).
    pub fn pose(&self, pose: &Pose) -> Result<Vec<[f32; 3]>, RuntimeError> {
        let weights = self.weights(pose)?;
        let transforms = self.skeleton.skinning_transforms(&self.canonical, pose);
        Ok(linear_blend_skinning(&self.template_points, &weights, &transforms)
            .into_iter()
            .map(|v| v.to_array())
            .collect())
    }

    /// [`Character::pose`] from plain arrays: one axis-angle rotation per joint (skeleton
    /// order, radians) and the root translation.
    pub fn pose_from(&self, rotations: &[[f32; 3]], root_translation: [f32; 3]) -> Result<Vec<[f32; 3]>, RuntimeError> {
        self.pose(&self.checked_pose(rotations, root_translation)?)
    }
}
