//! Fused `lbs` forward + backward against the same maths written as composite burn tensor
//! ops, on ndarray with autodiff: N = 20k vertices, J = 24 joints, B = 1 and 8 poses, all
//! three gradients. Timed in one process, interleaved call by call (as ops interleave in
//! training) and in alternating blocks (an op called repeatedly); prints medians and ratios.
//!
//! Each is timed twice: with the calls made from a thread of rayon's pool, as our binaries
//! make them (`vinecs_datasets::cli::run_main`), and from a thread outside it, where each
//! parallel loop that follows serial work first waits for a sleeping worker to wake.
//!
//! cargo bench --workspace --bench lbs

use std::time::Instant;

use burn::tensor::{Distribution, Tensor};
use vinecs_models::ComputeDevice;
use vinecs_models::ops::{lbs, lbs_composite};

const N: usize = 20_000;
const J: usize = 24;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    for b in [1usize, 8] {
        rayon::scope(|_| measure(b, "inside rayon's pool"));
        measure(b, "outside rayon's pool");
    }
}

fn measure(b: usize, caller: &str) {
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    let repeats = if b == 1 { 41 } else { 11 };
    let v = Tensor::<2>::random([N, 3], Distribution::Uniform(-1.0, 1.0), &device).require_grad();
    let w = Tensor::<3>::random([b, N, J], Distribution::Uniform(0.0, 1.0), &device).require_grad();
    let t = Tensor::<4>::random([b, J, 3, 4], Distribution::Uniform(-1.0, 1.0), &device).require_grad();
    let probe = Tensor::<3>::random([b, N, 3], Distribution::Uniform(-1.0, 1.0), &device);
    let step = |fused: bool| {
        let s = Instant::now();
        let out =
            if fused { lbs(v.clone(), w.clone(), t.clone()) } else { lbs_composite(v.clone(), w.clone(), t.clone()) };
        let grads = (out * probe.clone()).sum().backward();
        // Reading the gradients waits for the work to finish.
        let g = w.grad(&grads).unwrap().sum().into_scalar::<f32>()
            + t.grad(&grads).unwrap().sum().into_scalar::<f32>()
            + v.grad(&grads).unwrap().sum().into_scalar::<f32>();
        std::hint::black_box(g);
        s.elapsed().as_secs_f64()
    };
    step(true);
    step(false);
    let (mut fused, mut composite) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        fused.push(step(true));
        composite.push(step(false));
    }
    report(b, caller, "interleaved", median(fused), median(composite));
    let (mut fused, mut composite) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        for (fused_variant, times) in [(true, &mut fused), (false, &mut composite)] {
            step(fused_variant);
            for _ in 0..repeats / 3 {
                times.push(step(fused_variant));
            }
        }
    }
    report(b, caller, "blocked", median(fused), median(composite));
}

fn report(b: usize, caller: &str, order: &str, fused: f64, composite: f64) {
    println!(
        "B = {b}, N = {N}, J = {J}, {order}, {caller}: fused {:.2} ms, composite {:.2} ms, ratio {:.1}x",
        fused * 1e3,
        composite * 1e3,
        composite / fused
    );
}
