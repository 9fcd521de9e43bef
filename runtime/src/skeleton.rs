//! A manifest's skeleton and checked poses, posed with `vinecs-kinematics` (forward
//! kinematics, the normalised pose and linear blend skinning in the convention of
//! docs/DATASET.md), the crate the geometry core computes with too.

use glam::{Affine3A, Quat, Vec3};

use crate::error::RuntimeError;
use crate::manifest::{JointEntry, PoseEntry};

pub use vinecs_kinematics::axis_angle_to_quat;

pub use crate::limits::{MAX_COORDINATE, MAX_ROTATION_RADIANS};

/// A checked skeletal pose: one axis-angle rotation per joint and the root translation.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub root_translation: Vec3,
    pub rotations: Vec<Vec3>,
}

impl Pose {
    /// Checks the joint count and that every value is finite and in range
    /// ([`MAX_ROTATION_RADIANS`], [`MAX_COORDINATE`]); `field` names the pose in errors.
    pub fn new(
        rotations: &[[f32; 3]],
        root_translation: [f32; 3],
        joints: usize,
        field: &str,
    ) -> Result<Pose, RuntimeError> {
        if rotations.len() != joints {
            return Err(RuntimeError::input(
                format!("{field}.rotations"),
                format!("{} rotations, but the skeleton has {joints} joints", rotations.len()),
            ));
        }
        let angle = |r: &[f32; 3]| r.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        if let Some(i) = rotations.iter().position(|r| angle(r).is_nan() || angle(r) > MAX_ROTATION_RADIANS as f64) {
            return Err(RuntimeError::input(
                format!("{field}.rotations[{i}]"),
                format!(
                    "{:?} is not an axis-angle vector of at most {MAX_ROTATION_RADIANS} radians (finite numbers)",
                    rotations[i]
                ),
            ));
        }
        if !root_translation.iter().all(|v| v.abs() <= MAX_COORDINATE) {
            return Err(RuntimeError::input(
                format!("{field}.root_translation"),
                format!("{root_translation:?} is not a position within {MAX_COORDINATE} m of the origin"),
            ));
        }
        Ok(Pose {
            root_translation: Vec3::from(root_translation),
            rotations: rotations.iter().map(|r| Vec3::from(*r)).collect(),
        })
    }

    pub fn from_entry(entry: &PoseEntry, joints: usize, field: &str) -> Result<Pose, RuntimeError> {
        Pose::new(&entry.rotations, entry.root_translation, joints, field)
    }
}

/// The joint hierarchy of a manifest.
#[derive(Clone, Debug)]
pub struct Skeleton {
    parents: Vec<Option<usize>>,
    offsets: Vec<Vec3>,
    rest_rotations: Vec<Quat>,
}

impl Skeleton {
    /// From joints the manifest reader has checked (parents first, unit rotations).
    pub fn new(joints: &[JointEntry]) -> Skeleton {
        Skeleton {
            parents: joints.iter().map(|j| usize::try_from(j.parent).ok()).collect(),
            offsets: joints.iter().map(|j| Vec3::from(j.offset)).collect(),
            rest_rotations: joints.iter().map(|j| Quat::from_array(j.rotation).normalize()).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.parents.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// World transform of every joint (the pose has as many rotations as the skeleton joints).
    pub fn forward_kinematics(&self, pose: &Pose) -> Vec<Affine3A> {
        let joints = (0..self.len()).map(|i| (self.parents[i], self.offsets[i], self.rest_rotations[i]));
        vinecs_kinematics::forward_kinematics(joints, pose.root_translation, &pose.rotations)
    }

    /// `G_j(pose) G_j(canonical)^-1`: carries the template from its canonical pose to `pose`.
    pub fn skinning_transforms(&self, canonical: &Pose, pose: &Pose) -> Vec<Affine3A> {
        vinecs_kinematics::skinning_transforms(&self.forward_kinematics(canonical), &self.forward_kinematics(pose))
    }

    /// The pose SkinNet takes: no root translation and no root twist about `up`,
    /// `[alpha' (3), rho (3 (J - 1))]`.
    pub fn normalized_pose(&self, pose: &Pose, up: Vec3) -> Vec<f32> {
        vinecs_kinematics::normalized_pose(self.rest_rotations[0], &pose.rotations, up)
    }

    /// The motion features of frame `window[0]` after `window[1]` and `window[2]`
    /// (`vinecs_kinematics::motion_features`): what the motion offsets' graph takes.
    pub fn motion_features(&self, window: [&Pose; 3], up: Vec3) -> Vec<f32> {
        let frames = window
            .map(|p| vinecs_kinematics::MotionFrame { rotations: &p.rotations, root_translation: p.root_translation });
        vinecs_kinematics::motion_features(self.rest_rotations[0], up, frames)
    }
}

/// Eq. 1 of the paper, `v' = sum_j w_j G_j v`, with `weights` row-major `[N, J]`.
pub fn linear_blend_skinning(vertices: &[Vec3], weights: &[f32], transforms: &[Affine3A]) -> Vec<Vec3> {
    let joints = transforms.len();
    vertices
        .iter()
        .zip(weights.chunks_exact(joints))
        .map(|(&v, w)| vinecs_kinematics::blend_point(v, w, transforms))
        .collect()
}
