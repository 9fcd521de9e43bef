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

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, softmax};

use super::export::softmax_last_axis;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::mlp::Mlp;

/// `eps` of the prior logits `log(W_0 + eps)`.
pub const PRIOR_EPSILON: f32 = 1e-6;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SkinNetConfig {
    pub encoding: PositionalEncoding,
    pub joints: usize,
    /// Length of the normalised pose, 3 J.
    pub pose_dims: usize,
    pub hidden: usize,
    pub depth: usize,
}

#[derive(Module, Debug)]
pub struct SkinNet {
    /// The first layer split in its point and pose halves, so that each half is computed
    /// once per point and once per pose rather than once per (pose, point) pair.
    point_in: Linear,
    pose_in: Linear,
    body: Mlp,
}

impl SkinNetConfig {
    pub fn init(&self, device: &Device) -> SkinNet {
        SkinNet {
            point_in: LinearConfig::new(self.encoding.dims(), self.hidden).init(device),
            pose_in: LinearConfig::new(self.pose_dims, self.hidden).with_bias(false).init(device),
            body: Mlp::new(self.hidden, self.hidden, self.depth.saturating_sub(1), self.joints, device)
                .with_constant_output(0.0),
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
        let [n, _] = points.dims();
        let [b, _] = poses.dims();
        let hidden_points = self.point_in.forward(points);
        let hidden_poses = self.pose_in.forward(poses);
        let h = hidden_points.dims()[1];
        let x = relu(hidden_points.reshape([1, n, h]) + hidden_poses.reshape([b, 1, h]));
        let correction = self.body.forward(x);
        let j = correction.dims()[2];
        softmax(correction + prior.reshape([1, n, j]), 2)
    }

    /// Weights `[N, J]` for one normalised pose `[1, 3J]`: [`SkinNet::forward`] with `B = 1`,
    /// written in ops ONNX exporters lower (no reshape of the point axis, which stays dynamic,
    /// and the softmax spelled out).
    pub fn forward_one_pose(&self, points: Tensor<2>, pose: Tensor<2>, prior: Tensor<2>) -> Tensor<2> {
        let x = relu(self.point_in.forward(points) + self.pose_in.forward(pose));
        softmax_last_axis(self.body.forward(x) + prior)
    }
}
