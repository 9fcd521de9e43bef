//! The `static` ablation of Tab. 2: free per-vertex weights, the same for every pose,
//! optimised with the same losses and schedule as SkinNet. `W = softmax(logits)`, with the
//! logits starting at `log(W_0 + eps)`.

use burn::module::{Module, Param};
use burn::tensor::activation::softmax;
use burn::tensor::{Tensor, TensorData};

use super::skin_net::{prior_logits, support_offsets};

#[derive(Module, Debug)]
pub struct StaticWeights {
    pub logits: Param<Tensor<2>>,
}

impl StaticWeights {
    /// From initial weights `[N, J]`.
    pub fn new(initial: Tensor<2>) -> StaticWeights {
        StaticWeights { logits: Param::from_tensor(prior_logits(initial)) }
    }

    /// Logits that give weight only to the joints in `support` (as `SkinNetConfig::support`).
    pub fn restricted_to(self, support: &[bool]) -> StaticWeights {
        let logits = self.logits.val();
        let [n, j] = logits.dims();
        let offsets = support_offsets(support);
        // Built from values, so that the new parameter is a leaf of the autodiff graph.
        let values: Vec<f32> = logits.to_data().iter::<f32>().enumerate().map(|(k, l)| l + offsets[k % j]).collect();
        StaticWeights {
            logits: Param::from_tensor(Tensor::from_data(TensorData::new(values, [n, j]), &logits.device())),
        }
    }

    /// Weights `[B, N, J]`, one copy per pose.
    pub fn forward(&self, poses: usize) -> Tensor<3> {
        let logits = self.logits.val();
        let [n, j] = logits.dims();
        softmax(logits, 1).reshape([1, n, j]).repeat_dim(0, poses)
    }
}
