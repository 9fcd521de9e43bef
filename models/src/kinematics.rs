//! Forward kinematics as burn tensor ops, differentiable in a correction of every joint's
//! local rotation (axis-angle, composed on the right of the tracked one) and of the root
//! translation: what per-frame pose refinement learns. The convention is the capture
//! format's (docs/DATASET.md, `vinecs::skeleton`): a joint's local transform is
//! `T(offset [+ root translation]) R(rest) R(pose) R(correction)` and its world transform the
//! parent's times the local one; the skinning transforms are `G_j(theta) G_j(theta_c)^-1`.
//!
//! Shapes: `B` frames, `J` joints. The chain runs joint by joint (parents first), so a call
//! costs `O(J)` small batched matmuls: nothing next to a network's forward pass at J = 171.

use burn::tensor::{Device, Tensor, TensorData};

/// The rotation matrices `[B, J, 3, 3]` of axis-angle vectors `[B, J, 3]` (Rodrigues:
/// `I + sin(t)/t K + (1 - cos t)/t^2 K^2`, with the second coefficient written as
/// `sinc(t/2)^2 / 2` so that it stays accurate, and its gradient finite, at `t = 0`, where
/// every correction starts).
pub fn axis_angle_to_matrix(v: Tensor<3>) -> Tensor<4> {
    let [b, j, _] = v.dims();
    let device = v.device();
    let angle = ((v.clone() * v.clone()).sum_dim(2) + 1e-12).sqrt(); // [B, J, 1]
    let first = angle.clone().sin() / angle.clone();
    let half = angle / 2.0;
    let second = (half.clone().sin() / half).powf_scalar(2.0) / 2.0;
    let (x, y, z) = (v.clone().narrow(2, 0, 1), v.clone().narrow(2, 1, 1), v.narrow(2, 2, 1));
    let zero = Tensor::<3>::zeros([b, j, 1], &device);
    let skew = Tensor::cat(vec![zero.clone(), -z.clone(), y.clone(), z, zero.clone(), -x.clone(), -y, x, zero], 2)
        .reshape([b, j, 3, 3]);
    let identity =
        Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], [3, 3]), &device)
            .reshape([1, 1, 3, 3])
            .repeat_dim(0, b)
            .repeat_dim(1, j);
    let square = skew.clone().matmul(skew.clone());
    identity + skew * first.reshape([b, j, 1, 1]) + square * second.reshape([b, j, 1, 1])
}

/// Row-major `[3, 4]` of an affine transform.
pub fn affine_rows(t: &glam::Affine3A) -> [f32; 12] {
    let (m, c) = (t.matrix3, t.translation);
    [
        m.x_axis.x, m.y_axis.x, m.z_axis.x, c.x, m.x_axis.y, m.y_axis.y, m.z_axis.y, c.y, m.x_axis.z, m.y_axis.z,
        m.z_axis.z, c.z,
    ]
}

/// The tracked pose's inputs of [`KinematicChain::skinning_transforms`] for one frame: each
/// joint's local rotation `R(rest) R(pose)` row-major `[J, 3, 3]` and local translation
/// `[J, 3]` (the offset, the root's plus the root translation).
pub fn local_frames(skeleton: &vinecs::Skeleton, pose: &vinecs::Pose) -> (Vec<f32>, Vec<f32>) {
    let mut rotations = Vec::with_capacity(9 * skeleton.len());
    let mut translations = Vec::with_capacity(3 * skeleton.len());
    for (joint, rotation) in skeleton.joints.iter().zip(&pose.rotations) {
        let local = glam::Mat3::from_quat(joint.rest_rotation * vinecs::skeleton::axis_angle_to_quat(*rotation));
        rotations.extend_from_slice(&local.transpose().to_cols_array());
        let translation = match joint.parent {
            None => joint.offset + pose.root_translation,
            Some(_) => joint.offset,
        };
        translations.extend_from_slice(&translation.to_array());
    }
    (rotations, translations)
}

/// The constants of one skeleton's kinematics: each joint's parent and the inverse world
/// transforms of the canonical pose.
#[derive(Clone, Debug)]
pub struct KinematicChain {
    /// Parent of each joint, parents first; `None` for the root (joint 0).
    pub parents: Vec<Option<usize>>,
    /// `G_j(theta_c)^-1` as rotation `[1, J, 3, 3]` and translation `[1, J, 3, 1]`.
    canonical_inverse: (Tensor<4>, Tensor<4>),
}

impl KinematicChain {
    /// `parents` (parents first, the root first) and `canonical_inverse`, row-major `[J, 3, 4]`.
    pub fn new(parents: Vec<Option<usize>>, canonical_inverse: &[f32], device: &Device) -> KinematicChain {
        let j = parents.len();
        assert_eq!(canonical_inverse.len(), j * 12, "canonical_inverse must be [J, 3, 4]");
        assert!(
            parents.iter().enumerate().all(|(i, p)| match p {
                None => i == 0,
                Some(p) => *p < i,
            }),
            "joints must be listed parents first with the root first: {parents:?}"
        );
        let affine = Tensor::<3>::from_data(TensorData::new(canonical_inverse.to_vec(), [j, 3, 4]), device);
        let rotation = affine.clone().narrow(2, 0, 3).reshape([1, j, 3, 3]);
        let translation = affine.narrow(2, 3, 1).reshape([1, j, 3, 1]);
        KinematicChain { parents, canonical_inverse: (rotation, translation) }
    }

    /// The chain of `skeleton` with `canonical` as the pose its skinning transforms start from.
    pub fn of_skeleton(skeleton: &vinecs::Skeleton, canonical: &vinecs::Pose, device: &Device) -> KinematicChain {
        let inverse: Vec<f32> =
            skeleton.forward_kinematics(canonical).iter().flat_map(|g| affine_rows(&g.inverse())).collect();
        KinematicChain::new(skeleton.joints.iter().map(|j| j.parent).collect(), &inverse, device)
    }

    pub fn len(&self) -> usize {
        self.parents.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// Skinning transforms `[B, J, 3, 4]` of tracked poses corrected by `corrections`
    /// `[B, J, 3]` (axis-angle, on the right of each local rotation) and `root_shift` `[B, 3]`
    /// (added to the root translation, world frame). The tracked poses enter as each joint's
    /// local rotation `R(rest) R(pose)` `[B, J, 3, 3]` and local translation (its offset, the
    /// root's plus the tracked root translation) `[B, J, 3]`.
    pub fn skinning_transforms(
        &self,
        local_rotations: Tensor<4>,
        local_translations: Tensor<3>,
        corrections: Tensor<3>,
        root_shift: Tensor<2>,
    ) -> Tensor<4> {
        let [b, j, _, _] = local_rotations.dims();
        assert_eq!(j, self.len(), "local rotations for {j} joints, skeleton of {}", self.len());
        let local = local_rotations.matmul(axis_angle_to_matrix(corrections));
        let mut rotations: Vec<Tensor<4>> = Vec::with_capacity(j);
        let mut positions: Vec<Tensor<4>> = Vec::with_capacity(j);
        for (joint, parent) in self.parents.iter().enumerate() {
            let rotation = local.clone().narrow(1, joint, 1);
            let offset = local_translations.clone().narrow(1, joint, 1).reshape([b, 1, 3, 1]);
            let (rotation, position) = match parent {
                None => (rotation, offset + root_shift.clone().reshape([b, 1, 3, 1])),
                Some(p) => (
                    rotations[*p].clone().matmul(rotation),
                    rotations[*p].clone().matmul(offset) + positions[*p].clone(),
                ),
            };
            rotations.push(rotation);
            positions.push(position);
        }
        let (rotation, position) = (Tensor::cat(rotations, 1), Tensor::cat(positions, 1));
        let (inverse_rotation, inverse_translation) =
            (self.canonical_inverse.0.clone().repeat_dim(0, b), self.canonical_inverse.1.clone().repeat_dim(0, b));
        Tensor::cat(vec![rotation.clone().matmul(inverse_rotation), rotation.matmul(inverse_translation) + position], 3)
    }
}
