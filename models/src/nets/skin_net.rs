//! SkinNet (Sec. 3.2, Eq. 3): canonical point and normalised pose -> skinning weights over J
//! joints.
//!
//! It predicts a correction on top of the initial bone-heat weights:
//! `W(x, theta) = softmax(log(W_0(x) + eps) + f(gamma(x), theta))`, with `f`'s last layer
//! zero at initialisation. So at iteration 0 the posed meshes are exactly those of the
//! initial weights (up to `eps`), without a fitting stage, and the learned part stays a
//! smooth field over canonical space. `W_0` is given per query point: the template's own
//! bone-heat weights at its vertices, or interpolated from the template's surface at the
//! points of another mesh resolution.
//!
//! How the pose enters is [`PoseConditioning`]: every joint's rotation at every point (Eq. 3
//! as written), or each joint's rotation weighted by its initial weight at the point, so that
//! a point's weights depend on the joints that move it and not on spurious correlations with
//! the rest of the body in a few hundred training poses (SCANimate's localised pose encoding).

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, softmax};

use super::export::softmax_last_axis;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::mlp::Mlp;

/// `eps` of the prior logits `log(W_0 + eps)`.
pub const PRIOR_EPSILON: f32 = 1e-6;

/// Logit offset of a joint outside a skeleton's skinning joints
/// (`vinecs::skinning_joints`): with the prior's `log(eps)` its weight `exp(-113.8)` underflows
/// to exactly zero in f32, so its gradient is zero too. Not larger: the exported softmax
/// ([`softmax_last_axis`]) stays exact while a row's largest logit is within 1400 of its mean.
pub const UNSUPPORTED_LOGIT: f32 = -100.0;

/// [`UNSUPPORTED_LOGIT`] for joints outside `support`, zero for the others.
pub fn support_offsets(support: &[bool]) -> Vec<f32> {
    support.iter().map(|&s| if s { 0.0 } else { UNSUPPORTED_LOGIT }).collect()
}

/// What part of the normalised pose reaches a point's hidden features.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PoseConditioning {
    /// The whole pose at every point. Runs saved before the choice existed used it.
    #[default]
    Global,
    /// Joint `j`'s rotation scaled by the point's initial weight `W_0j(x)`: the first layer's
    /// pose half becomes `sum_j W_0j(x) A_j theta_j`.
    Local,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SkinNetConfig {
    pub encoding: PositionalEncoding,
    pub joints: usize,
    /// Length of the normalised pose, 3 J.
    pub pose_dims: usize,
    pub hidden: usize,
    pub depth: usize,
    #[serde(default)]
    pub pose_conditioning: PoseConditioning,
    /// Joints whose learned correction is one (the group index of every joint, `[J]`), so that
    /// their weights keep the initial weights' ratios; empty: one correction per joint. Runs
    /// saved before the choice existed have none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_groups: Vec<usize>,
    /// The joints that may get weight (`[J]`; `vinecs::skinning_joints`); empty: all.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub support: Vec<bool>,
}

#[derive(Module, Debug)]
pub struct SkinNet {
    /// The first layer split in its point and pose halves, so that each half is computed
    /// once per point and once per pose rather than once per (pose, point) pair.
    point_in: Linear,
    pose_in: Linear,
    body: Mlp,
    /// `[G, J]`, one-hot rows: spreads the `G` group corrections over their joints (fixed).
    groups: Option<Param<Tensor<2>>>,
    /// `[J]` logit offsets, [`UNSUPPORTED_LOGIT`] outside the support (fixed).
    support: Option<Param<Tensor<1>>>,
    #[module(skip)]
    pose_conditioning: PoseConditioning,
}

/// Corrections `[N, G]` -> `[N, J]`: through the group spread, plus the support offsets. The
/// point axis is never reshaped (it stays dynamic in the one-pose graph).
fn joint_corrections(
    groups: &Option<Param<Tensor<2>>>,
    support: &Option<Param<Tensor<1>>>,
    correction: Tensor<2>,
) -> Tensor<2> {
    let correction = match groups {
        Some(groups) => correction.matmul(groups.val()),
        None => correction,
    };
    match support {
        Some(offsets) => {
            let j = offsets.val().dims()[0];
            correction + offsets.val().reshape([1, j])
        }
        None => correction,
    }
}

impl SkinNetConfig {
    /// What a `model.json` from elsewhere must satisfy before the network is built (sizes that
    /// would otherwise allocate from the file or panic): one group per joint, fewer groups
    /// than joints, one support flag per joint.
    pub fn check(&self) -> Result<(), String> {
        if !self.joint_groups.is_empty() {
            if self.joint_groups.len() != self.joints {
                return Err(format!(
                    "field `skin_net.joint_groups`: expected one group per joint ({}), found {}",
                    self.joints,
                    self.joint_groups.len()
                ));
            }
            if let Some(g) = self.joint_groups.iter().find(|&&g| g >= self.joints) {
                return Err(format!("field `skin_net.joint_groups`: expected groups below {}, found {g}", self.joints));
            }
        }
        if !self.support.is_empty() && self.support.len() != self.joints {
            return Err(format!(
                "field `skin_net.support`: expected one flag per joint ({}), found {}",
                self.joints,
                self.support.len()
            ));
        }
        Ok(())
    }

    pub fn init(&self, device: &Device) -> SkinNet {
        let groups = (!self.joint_groups.is_empty()).then(|| {
            let g = self.joint_groups.iter().max().map_or(0, |m| m + 1);
            let mut spread = vec![0f32; g * self.joints];
            for (joint, &group) in self.joint_groups.iter().enumerate() {
                spread[group * self.joints + joint] = 1.0;
            }
            Param::from_tensor(Tensor::from_data(TensorData::new(spread, [g, self.joints]), device))
                .set_require_grad(false)
        });
        let outputs = groups.as_ref().map_or(self.joints, |g| g.val().dims()[0]);
        SkinNet {
            point_in: LinearConfig::new(self.encoding.dims(), self.hidden).init(device),
            pose_in: LinearConfig::new(self.pose_dims, self.hidden).with_bias(false).init(device),
            body: Mlp::new(self.hidden, self.hidden, self.depth.saturating_sub(1), outputs, device)
                .with_constant_output(0.0),
            groups,
            support: (!self.support.is_empty()).then(|| {
                let offsets = Tensor::from_data(TensorData::new(support_offsets(&self.support), [self.joints]), device);
                Param::from_tensor(offsets).set_require_grad(false)
            }),
            pose_conditioning: self.pose_conditioning,
        }
    }
}

/// `log(W_0 + eps)`, `[N, J]`, from initial weights `[N, J]`.
pub fn prior_logits(initial: Tensor<2>) -> Tensor<2> {
    (initial + PRIOR_EPSILON).log()
}

impl SkinNet {
    /// Weights `[B, N, J]` for encoded points `[N, E]`, normalised poses `[B, 3J]` and prior
    /// logits `[N, J]`.
    pub fn forward(&self, points: Tensor<2>, poses: Tensor<2>, prior: Tensor<2>) -> Tensor<3> {
        let [n, j] = prior.dims();
        let [b, _] = poses.dims();
        let hidden_points = self.point_features(points);
        let h = hidden_points.dims()[1];
        let hidden_poses = match self.pose_conditioning {
            PoseConditioning::Global => self.pose_in.forward(poses).reshape([b, 1, h]),
            PoseConditioning::Local => {
                let mixed = local_pose_features(&self.pose_in, prior.clone(), poses.reshape([b, j, 3]).swap_dims(0, 1));
                mixed.reshape([n, b, h]).swap_dims(0, 1)
            }
        };
        let x = relu(hidden_points.reshape([1, n, h]) + hidden_poses);
        let correction = self.body.forward(x);
        let g = correction.dims()[2];
        let correction = joint_corrections(&self.groups, &self.support, correction.reshape([b * n, g]));
        softmax(correction.reshape([b, n, j]) + prior.reshape([1, n, j]), 2)
    }

    /// Weights `[N, J]` for one normalised pose `[1, 3J]`: [`SkinNet::forward`] with `B = 1`,
    /// written in ops ONNX exporters lower (no reshape of the point axis, which stays dynamic,
    /// and the softmax spelled out): [`SkinNet::point_layer`], then [`SkinNet::pose_half`].
    pub fn forward_one_pose(&self, points: Tensor<2>, pose: Tensor<2>, prior: Tensor<2>) -> Tensor<2> {
        self.pose_half().forward(self.point_features(points), pose, prior)
    }

    /// The point half of the first layer, `[N, H]` for encoded points `[N, E]`: it does not
    /// depend on the pose, so a runtime computes it once per point set.
    pub fn point_features(&self, points: Tensor<2>) -> Tensor<2> {
        self.point_in.forward(points)
    }

    /// The layer of [`SkinNet::point_features`].
    pub fn point_layer(&self) -> &Linear {
        &self.point_in
    }

    /// Everything after the point features, as a module of its own (its parameters are
    /// SkinNet's, shared): what the per-pose graph holds. An exporter embeds every parameter
    /// of the module it traces, so each graph is given only its own.
    pub fn pose_half(&self) -> SkinNetPoseHalf {
        SkinNetPoseHalf {
            pose_in: self.pose_in.clone(),
            body: self.body.clone(),
            groups: self.groups.clone(),
            support: self.support.clone(),
            pose_conditioning: self.pose_conditioning,
        }
    }
}

/// SkinNet for one pose from the points' [`SkinNet::point_features`] ([`SkinNet::pose_half`]).
#[derive(Module, Debug)]
pub struct SkinNetPoseHalf {
    pose_in: Linear,
    body: Mlp,
    groups: Option<Param<Tensor<2>>>,
    support: Option<Param<Tensor<1>>>,
    #[module(skip)]
    pose_conditioning: PoseConditioning,
}

impl SkinNetPoseHalf {
    /// Weights `[N, J]` for point features `[N, H]`, one normalised pose `[1, 3J]` and prior
    /// logits `[N, J]`.
    pub fn forward(&self, features: Tensor<2>, pose: Tensor<2>, prior: Tensor<2>) -> Tensor<2> {
        let hidden_pose = match self.pose_conditioning {
            PoseConditioning::Global => self.pose_in.forward(pose),
            PoseConditioning::Local => {
                let j = prior.dims()[1];
                local_pose_features(&self.pose_in, prior.clone(), pose.reshape([j, 1, 3]))
            }
        };
        let x = relu(features + hidden_pose);
        let correction = joint_corrections(&self.groups, &self.support, self.body.forward(x));
        softmax_last_axis(correction + prior)
    }
}

/// `sum_j W_0j(x) A_j theta_j`, `[N, B * H]`, for prior logits `[N, J]` and per-joint
/// rotations `[J, B, 3]`: the pose half of the first layer (`pose_in`) applied to one joint's
/// three inputs at a time (`[J, B, H]`), then mixed per point by its initial weights in one
/// matmul. The point axis is never reshaped, so the one-pose graph keeps it dynamic.
fn local_pose_features(pose_in: &Linear, prior: Tensor<2>, rotations: Tensor<3>) -> Tensor<2> {
    let [j, b, _] = rotations.dims();
    let weight = pose_in.weight.val();
    let h = weight.dims()[1];
    let per_joint = rotations.matmul(weight.reshape([j, 3, h]));
    initial_weights(prior).matmul(per_joint.reshape([j, b * h]))
}

/// `W_0 (+ eps)` back from the prior logits `log(W_0 + eps)`: the per-point joint influences of
/// [`PoseConditioning::Local`], which needs no input beyond the prior.
fn initial_weights(prior: Tensor<2>) -> Tensor<2> {
    prior.exp()
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::tensor::{Distribution, TensorData};

    use super::*;
    use crate::ComputeDevice;

    const JOINTS: usize = 4;

    /// A SkinNet whose last layer is random, so that its correction depends on its inputs.
    fn random_net(pose_conditioning: PoseConditioning, device: &Device) -> SkinNet {
        random_net_with_groups(pose_conditioning, Vec::new(), device)
    }

    fn random_net_with_groups(
        pose_conditioning: PoseConditioning,
        joint_groups: Vec<usize>,
        device: &Device,
    ) -> SkinNet {
        let support = if joint_groups.is_empty() { Vec::new() } else { vec![true, true, true, false] };
        device.seed(5);
        let encoding = PositionalEncoding::for_bounds([0.0; 3], [1.0; 3], 2);
        let config = SkinNetConfig {
            encoding,
            joints: JOINTS,
            pose_dims: 3 * JOINTS,
            hidden: 16,
            depth: 3,
            pose_conditioning,
            joint_groups,
            support,
        };
        let mut net = config.init(device);
        let last = net.body.layers.last_mut().unwrap();
        let shape = last.weight.val().dims();
        last.weight = Param::from_tensor(Tensor::random(shape, Distribution::Normal(0.0, 1.0), device));
        net
    }

    /// Encoded points and the prior of initial weights all on joint 0 (first half) or split
    /// between joints 1 and 2 (second half).
    fn inputs(device: &Device) -> (Tensor<2>, Tensor<2>) {
        let n = 8;
        let points: Vec<[f32; 3]> = (0..n).map(|i| [i as f32 / n as f32, 0.3, 0.6]).collect();
        let encoded = PositionalEncoding::for_bounds([0.0; 3], [1.0; 3], 2).encode(&points, device);
        let initial: Vec<f32> =
            (0..n).flat_map(|i| if i < n / 2 { [1.0, 0.0, 0.0, 0.0] } else { [0.0, 0.5, 0.5, 0.0] }).collect();
        (encoded, prior_logits(Tensor::from_data(TensorData::new(initial, [n, JOINTS]), device)))
    }

    fn pose_with(joint: usize, rotation: [f32; 3], device: &Device) -> Tensor<2> {
        let mut pose = vec![0.1f32; 3 * JOINTS];
        pose[3 * joint..3 * joint + 3].copy_from_slice(&rotation);
        Tensor::from_data(TensorData::new(pose, [1, 3 * JOINTS]), device)
    }

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }

    #[test]
    fn the_batched_and_the_exported_forward_agree_for_both_conditionings() {
        let device = ComputeDevice::default_compiled().burn_device().unwrap();
        let (encoded, prior) = inputs(&device);
        let grouped = |c| random_net_with_groups(c, vec![0, 1, 1, 2], &device);
        let nets = [PoseConditioning::Global, PoseConditioning::Local]
            .into_iter()
            .flat_map(|c| [(c, random_net(c, &device)), (c, grouped(c))]);
        for (conditioning, net) in nets {
            let poses = [pose_with(1, [0.4, -0.2, 0.3], &device), pose_with(3, [-0.7, 0.5, 0.1], &device)];
            let batched = net.forward(encoded.clone(), Tensor::cat(poses.to_vec(), 0), prior.clone());
            let [b, n, j] = batched.dims();
            for (k, pose) in poses.into_iter().enumerate() {
                let one = values(net.forward_one_pose(encoded.clone(), pose, prior.clone()));
                let from_batch = values(batched.clone().narrow(0, k, 1).reshape([n, j]));
                let gap = one.iter().zip(&from_batch).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
                assert!(gap < 1e-5, "{conditioning:?}, pose {k} of {b}: the two forwards differ by {gap}");
            }
        }
    }

    #[test]
    fn a_model_file_with_groups_or_support_of_another_size_is_refused() {
        let encoding = PositionalEncoding::for_bounds([0.0; 3], [1.0; 3], 2);
        let config = |joint_groups: Vec<usize>, support: Vec<bool>| SkinNetConfig {
            encoding: encoding.clone(),
            joints: JOINTS,
            pose_dims: 3 * JOINTS,
            hidden: 8,
            depth: 2,
            pose_conditioning: PoseConditioning::Local,
            joint_groups,
            support,
        };
        assert!(config(vec![0, 1, 1, 2], vec![true; 4]).check().is_ok());
        let err = config(vec![0, 1], Vec::new()).check().unwrap_err();
        assert!(err.contains("joint_groups") && err.contains("found 2"), "{err}");
        assert!(config(vec![0, 1, 1, 1_000_000_000], Vec::new()).check().unwrap_err().contains("below 4"));
        assert!(config(Vec::new(), vec![true]).check().unwrap_err().contains("skin_net.support"));
    }

    /// Joints 1 and 2 share one correction: points split evenly between them stay split evenly
    /// in every pose, and joint 3, outside the support, gets no weight.
    #[test]
    fn grouped_joints_keep_their_initial_ratio() {
        let device = ComputeDevice::default_compiled().burn_device().unwrap();
        let (encoded, prior) = inputs(&device);
        let net = random_net_with_groups(PoseConditioning::Local, vec![0, 1, 1, 2], &device);
        let ungrouped = random_net(PoseConditioning::Local, &device);
        for pose in [pose_with(1, [0.4, -0.2, 0.3], &device), pose_with(0, [-0.7, 0.5, 0.1], &device)] {
            let w = values(net.forward_one_pose(encoded.clone(), pose.clone(), prior.clone()));
            for row in w.chunks(JOINTS).skip(4) {
                assert!((row[1] - row[2]).abs() < 1e-6 && row[3] == 0.0, "{row:?}");
            }
            let free = values(ungrouped.forward_one_pose(encoded.clone(), pose, prior.clone()));
            assert!(free.chunks(JOINTS).skip(4).any(|row| (row[1] - row[2]).abs() > 1e-3), "the check cannot fail");
        }
    }

    #[test]
    fn local_conditioning_ignores_joints_that_do_not_move_a_point() {
        let device = ComputeDevice::default_compiled().burn_device().unwrap();
        let (encoded, prior) = inputs(&device);
        let weights = |net: &SkinNet, joint: usize, rotation: [f32; 3]| {
            values(net.forward_one_pose(encoded.clone(), pose_with(joint, rotation, &device), prior.clone()))
        };
        // Points 0..4 are moved by joint 0 alone, points 4..8 by joints 1 and 2.
        let change = |a: &[f32], b: &[f32], points: std::ops::Range<usize>| {
            points
                .flat_map(|i| (0..JOINTS).map(move |j| i * JOINTS + j))
                .map(|k| (a[k] - b[k]).abs())
                .fold(0.0f32, f32::max)
        };
        let local = random_net(PoseConditioning::Local, &device);
        let rest = weights(&local, 3, [0.0; 3]);
        let joint_3_turned = weights(&local, 3, [0.9, -0.6, 0.4]);
        assert!(
            change(&rest, &joint_3_turned, 0..8) < 1e-6,
            "joint 3 moves no point, yet its rotation changed the weights"
        );
        let joint_1_turned = weights(&local, 1, [0.9, -0.6, 0.4]);
        assert!(
            change(&rest, &joint_1_turned, 0..4) < 1e-6,
            "joint 1 changed the weights of points only joint 0 moves"
        );
        assert!(
            change(&rest, &joint_1_turned, 4..8) > 1e-3,
            "joint 1 did not change the weights of the points it moves"
        );
        // Global conditioning lets any joint reach any point.
        let global = random_net(PoseConditioning::Global, &device);
        let (rest, turned) = (weights(&global, 3, [0.0; 3]), weights(&global, 3, [0.9, -0.6, 0.4]));
        assert!(change(&rest, &turned, 0..8) > 1e-3);
    }
}
