//! Activations written in the ops burn-onnx 0.22's exporter lowers, for the graphs `export`
//! writes. burn's own `softmax` subtracts a detached plain `max_dim` and its `softplus` uses
//! ops the exporter has no ONNX form for (../shared notes, `UnsupportedOperation`); these are
//! the same functions, to float rounding, and the export tests compare them with the trained
//! forward passes.

use burn::tensor::Tensor;
use burn::tensor::activation::relu;

/// `softmax` over the last axis of `[N, J]`, with the max taken by `max_dim_with_indices`.
pub fn softmax_last_axis(logits: Tensor<2>) -> Tensor<2> {
    let (max, _) = logits.clone().max_dim_with_indices(1);
    let exponentials = (logits - max).exp();
    exponentials.clone() / exponentials.sum_dim(1)
}

/// `softplus(x) = ln(1 + e^x)`, as `relu(x) + ln(1 + e^-|x|)` so that large `x` cannot
/// overflow.
pub fn softplus_stable(x: Tensor<2>) -> Tensor<2> {
    relu(x.clone()) + (x.abs().neg().exp() + 1.0).log()
}
