//! Activations written in the ops burn-onnx 0.22's exporter lowers, for the graphs `export`
//! writes. burn's own `softmax` subtracts a detached plain `max_dim` and its `softplus` uses
//! ops the exporter has no ONNX form for (../shared notes, `UnsupportedOperation`); these are
//! the same functions, to float rounding, and the export tests compare them with the trained
//! forward passes.

use burn::tensor::Tensor;
use burn::tensor::activation::relu;

/// `softmax` over the last axis of `[N, J]`, shifted by a bound on each row's max that needs
/// no max. The max itself lowers only as ONNX TopK (`max_dim_with_indices`), which took 14% of
/// SkinNet's time in tract (`cargo bench --workspace --bench runtime_pose`); float gathers and
/// column slices of a dynamic-row tensor do not lower at all. With `y = x - mean(x)` (so
/// `max(y) >= 0`), `s = 16 ln sum exp(y / 16)` lies in `[max(y), max(y) + 16 ln J]`, so
/// `exp(y - s + 16 ln J)` neither overflows (every exponent is at most `16 ln J`) nor sums to
/// zero (the largest is at least 0). Exact to rounding while a row's largest logit is less than
/// 1400 above its mean (`exp(y / 16)` stays finite), far beyond what a trained SkinNet gives.
pub fn softmax_last_axis(logits: Tensor<2>) -> Tensor<2> {
    let j = logits.dims()[1] as f32;
    let centred = logits.clone() - logits.sum_dim(1) / j;
    let bound = (centred.clone() / SHIFT_SCALE).exp().sum_dim(1).log() * SHIFT_SCALE;
    let exponentials = (centred - bound + SHIFT_SCALE * j.ln()).exp();
    exponentials.clone() / exponentials.sum_dim(1)
}

/// The temperature of [`softmax_last_axis`]'s shift.
const SHIFT_SCALE: f32 = 16.0;

/// `softplus(x) = ln(1 + e^x)`, as `relu(x) + ln(1 + e^-|x|)` so that large `x` cannot
/// overflow.
pub fn softplus_stable(x: Tensor<2>) -> Tensor<2> {
    relu(x.clone()) + (x.abs().neg().exp() + 1.0).log()
}

#[cfg(test)]
mod tests {
    use burn::tensor::TensorData;
    use burn::tensor::activation::softmax;

    use super::*;
    use crate::ComputeDevice;

    /// Rows that are ordinary, shifted far up or down, widely spread, or flat: the shifted
    /// softmax equals burn's max-subtracting one to rounding, and never overflows.
    #[test]
    fn the_shifted_softmax_equals_softmax_far_from_zero() {
        let device = ComputeDevice::default_compiled().burn_device().unwrap();
        let rows: [[f32; 4]; 6] = [
            [0.1, -2.0, 3.0, 0.5],
            [1000.0, 1003.0, 998.0, 1001.0],
            [-5000.0, -5002.0, -4999.0, -5010.0],
            [0.0, 500.0, -300.0, 480.0],
            [-13.8, 0.0, -13.8, -13.8],
            [7.0, 7.0, 7.0, 7.0],
        ];
        let values: Vec<f32> = rows.iter().flatten().copied().collect();
        let logits = Tensor::<2>::from_data(TensorData::new(values, [rows.len(), 4]), &device);
        let ours = softmax_last_axis(logits.clone()).into_data().try_into_vec::<f32>().unwrap();
        let burn = softmax(logits, 1).into_data().try_into_vec::<f32>().unwrap();
        for (k, (a, b)) in ours.iter().zip(&burn).enumerate() {
            assert!(a.is_finite() && (a - b).abs() < 1e-6, "row {}, joint {}: {a} vs {b}", k / 4, k % 4);
        }
    }
}
