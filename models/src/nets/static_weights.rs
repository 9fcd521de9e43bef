//! The `static` ablation of Tab. 2: free per-vertex weights, the same for every pose,
//! optimised with the same losses and schedule as SkinNet. `W = softmax(logits)`, with the
//! logits starting at `log(W_0 + eps)`.

use burn::module::{Module, Param};
use burn::tensor::Tensor;
use burn::tensor::activation::softmax;

use super::skin_net::prior_logits;

#[derive(Module, Debug)]
pub struct StaticWeights {
    pub logits: Param<Tensor<2>>,
}

impl StaticWeights {
    /// From initial weights `[N, J]`.
    pub fn new(initial: Tensor<2>) -> StaticWeights {
        StaticWeights { logits: Param::from_tensor(prior_logits(initial)) }
    }

    /// Weights `[B, N, J]`, one copy per pose.
    pub fn forward(&self, poses: usize) -> Tensor<3> {
        let logits = self.logits.val();
        let [n, j] = logits.dims();
        softmax(logits, 1).reshape([1, n, j]).repeat_dim(0, poses)
    }
}
