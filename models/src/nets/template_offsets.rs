//! Corrections of a template in canonical space, `x' = x + d`, learned with the skinning when
//! the template was reconstructed from one frame: every training frame's silhouettes then
//! shape it, not that frame's alone. They start at zero (the template as given) and are a free
//! parameter `[N, 3]` in metres. (Offsets along the vertex normals only, as a displacement map,
//! measured worse on the test frames: 0.368 against 0.348 cm on the 12-view DQS capture.)

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};

#[derive(Module, Debug)]
pub struct TemplateOffsets {
    pub offsets: Param<Tensor<2>>,
}

impl TemplateOffsets {
    /// Zero offsets for `vertices` vertices.
    pub fn zeros(vertices: usize, device: &Device) -> TemplateOffsets {
        TemplateOffsets { offsets: Param::from_tensor(Tensor::zeros([vertices, 3], device)) }
    }

    /// The corrected positions `[N, 3]` of the template's vertices `[N, 3]`.
    pub fn apply(&self, positions: Tensor<2>) -> Tensor<2> {
        positions + self.offsets.val()
    }
}
