//! The `displacement` ablation of Tab. 2: instead of weights, a network predicts a canonical
//! per-point displacement from the same inputs as SkinNet, skinned with the initial weights:
//! `v(theta) = LBS(x + d(gamma(x), theta), W_0)`. The last layer starts at zero, so the
//! variant also starts from the initial weights' meshes.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::mlp::Mlp;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DisplacementNetConfig {
    pub encoding: PositionalEncoding,
    pub pose_dims: usize,
    pub hidden: usize,
    pub depth: usize,
    /// Output scale in metres (the network's raw output is multiplied by it).
    pub scale: f32,
}

#[derive(Module, Debug)]
pub struct DisplacementNet {
    point_in: Linear,
    pose_in: Linear,
    body: Mlp,
    scale: f32,
}

impl DisplacementNetConfig {
    pub fn init(&self, device: &Device) -> DisplacementNet {
        DisplacementNet {
            point_in: LinearConfig::new(self.encoding.dims(), self.hidden).init(device),
            pose_in: LinearConfig::new(self.pose_dims, self.hidden).with_bias(false).init(device),
            body: Mlp::new(self.hidden, self.hidden, self.depth.saturating_sub(1), 3, device).with_constant_output(0.0),
            scale: self.scale,
        }
    }
}

impl DisplacementNet {
    /// Canonical displacements `[B, N, 3]` for encoded points `[N, E]` and poses `[B, 3J]`.
    pub fn forward(&self, points: Tensor<2>, poses: Tensor<2>) -> Tensor<3> {
        let [n, _] = points.dims();
        let [b, _] = poses.dims();
        let hidden_points = self.point_in.forward(points);
        let h = hidden_points.dims()[1];
        let x = relu(hidden_points.reshape([1, n, h]) + self.pose_in.forward(poses).reshape([b, 1, h]));
        self.body.forward(x) * self.scale
    }
}
