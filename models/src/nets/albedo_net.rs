//! AlbedoNet (Sec. 3.3): canonical point -> albedo in `[0, 1]^3` (sigmoid output), starting
//! at mid grey.

use burn::module::Module;
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::mlp::Mlp;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AlbedoNetConfig {
    pub encoding: PositionalEncoding,
    pub hidden: usize,
    pub depth: usize,
}

#[derive(Module, Debug)]
pub struct AlbedoNet {
    body: Mlp,
}

impl AlbedoNetConfig {
    pub fn init(&self, device: &Device) -> AlbedoNet {
        AlbedoNet { body: Mlp::new(self.encoding.dims(), self.hidden, self.depth, 3, device) }
    }
}

impl AlbedoNet {
    /// `[M, E]` encoded points -> `[M, 3]` albedo.
    pub fn forward(&self, points: Tensor<2>) -> Tensor<2> {
        sigmoid(self.body.forward(points))
    }
}
