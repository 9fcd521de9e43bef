//! ShadowNet (Sec. 3.3, Eq. 4): canonical point, normalised pose, posed normal and view
//! direction -> a positive shading factor (softplus output), so that the rendered colour is
//! `albedo * shadow`. It starts at exactly 1 (zero last layer, bias softplus^-1(1)), which
//! lets AlbedoNet train alone first.

use burn::module::Module;
use burn::tensor::activation::softplus;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::export::softplus_stable;
use super::mlp::Mlp;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ShadowNetConfig {
    pub encoding: PositionalEncoding,
    pub pose_dims: usize,
    pub hidden: usize,
    pub depth: usize,
}

#[derive(Module, Debug)]
pub struct ShadowNet {
    body: Mlp,
}

impl ShadowNetConfig {
    pub fn init(&self, device: &Device) -> ShadowNet {
        let input = self.encoding.dims() + self.pose_dims + 6;
        // softplus(ln(e - 1)) = 1
        ShadowNet {
            body: Mlp::new(input, self.hidden, self.depth, 1, device)
                .with_constant_output((std::f32::consts::E - 1.0).ln()),
        }
    }
}

impl ShadowNet {
    /// `[M, E]` encoded points, `[M, 3J]` poses, `[M, 3]` normals and `[M, 3]` view
    /// directions -> `[M, 1]` shading.
    pub fn forward(
        &self,
        points: Tensor<2>,
        poses: Tensor<2>,
        normals: Tensor<2>,
        view_directions: Tensor<2>,
    ) -> Tensor<2> {
        softplus(self.logits(points, poses, normals, view_directions), 1.0)
    }

    /// The body's output before the positive activation.
    fn logits(&self, points: Tensor<2>, poses: Tensor<2>, normals: Tensor<2>, view_directions: Tensor<2>) -> Tensor<2> {
        self.body.forward(Tensor::cat(vec![points, poses, normals, view_directions], 1))
    }

    /// [`ShadowNet::forward`] in ops ONNX exporters lower (softplus spelled out).
    pub fn forward_exportable(
        &self,
        points: Tensor<2>,
        poses: Tensor<2>,
        normals: Tensor<2>,
        view_directions: Tensor<2>,
    ) -> Tensor<2> {
        softplus_stable(self.logits(points, poses, normals, view_directions))
    }
}
