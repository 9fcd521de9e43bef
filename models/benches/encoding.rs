//! `PositionalEncoding::encode_tensor` (octaves by doubling) against the direct form (a sine
//! and a cosine per frequency, written here as the baseline) on the pixels of one refinement
//! iteration (16384 points, AlbedoNet's 8 frequencies and ShadowNet's 4), forward and
//! backward on ndarray with autodiff: medians of alternating rounds and their ratio.
//!
//! cargo bench --workspace --bench encoding

use std::time::Instant;

use burn::tensor::{Distribution, Tensor};
use vinecs_models::ComputeDevice;
use vinecs_models::burn;
use vinecs_models::nets::PositionalEncoding;

const POINTS: usize = 16384;
const ROUNDS: usize = 9;
const CALLS: usize = 10;

fn direct(encoding: &PositionalEncoding, points: Tensor<2>) -> Tensor<2> {
    let device = points.device();
    let centre = Tensor::<2>::from_data(burn::tensor::TensorData::new(encoding.centre.to_vec(), [1, 3]), &device);
    let x = (points - centre) / encoding.half_extent;
    let mut parts = vec![x.clone()];
    for f in 0..encoding.frequencies {
        let scaled = x.clone() * ((1u32 << f) as f32 * std::f32::consts::PI);
        parts.push(scaled.clone().sin());
        parts.push(scaled.cos());
    }
    Tensor::cat(parts, 1)
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    for frequencies in [8, 4] {
        let encoding = PositionalEncoding::for_bounds([-0.4, 0.0, -0.3], [0.5, 1.8, 0.2], frequencies);
        let points = Tensor::<2>::random([POINTS, 3], Distribution::Uniform(-0.3, 0.4), &device);
        let time = |encode: &dyn Fn(Tensor<2>) -> Tensor<2>| {
            let started = Instant::now();
            for _ in 0..CALLS {
                let x = points.clone().require_grad();
                let _ = encode(x).sum().backward();
            }
            started.elapsed().as_secs_f64() / CALLS as f64
        };
        let (mut doubled, mut baseline) = (Vec::new(), Vec::new());
        for _ in 0..ROUNDS {
            baseline.push(time(&|x| direct(&encoding, x)));
            doubled.push(time(&|x| encoding.encode_tensor(x)));
        }
        let (d, b) = (median(doubled), median(baseline));
        println!(
            "{frequencies} frequencies, {POINTS} points, forward + backward: direct {:.2} ms, by doubling {:.2} ms ({:.2} x as fast)",
            b * 1e3,
            d * 1e3,
            b / d
        );
    }
}
