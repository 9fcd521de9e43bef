//! The `lbs` operator: fused ndarray forward against the composite formula, autodiff
//! gradients against central finite differences on every compiled device, and the operator
//! (ndarray loops, CubeCL kernel on wgpu) against the composite on every compiled device.

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use vinecs_models::ComputeDevice;
use vinecs_models::ops::lbs::lbs_forward_slices;
use vinecs_models::ops::{lbs, lbs_composite};

const B: usize = 2;
const N: usize = 7;
const J: usize = 4;

fn inputs(device: &Device) -> (Tensor<2>, Tensor<3>, Tensor<4>) {
    let v = Tensor::<2>::random([N, 3], Distribution::Uniform(-1.0, 1.0), device);
    let w = Tensor::<3>::random([B, N, J], Distribution::Uniform(0.0, 1.0), device);
    let t = Tensor::<4>::random([B, J, 3, 4], Distribution::Uniform(-1.0, 1.0), device);
    (v, w, t)
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

/// The reference device: ndarray when it is compiled in.
fn reference() -> Device {
    ComputeDevice::default_compiled().burn_device().unwrap()
}

#[test]
fn fused_forward_matches_the_composite() {
    let device = reference();
    let (v, w, t) = inputs(&device);
    let fused = to_vec(lbs(v.clone(), w.clone(), t.clone()));
    let composite = to_vec(lbs_composite(v, w, t));
    for (a, b) in fused.iter().zip(&composite) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

#[test]
fn gradients_match_finite_differences() {
    for compute in ComputeDevice::compiled() {
        gradients_match_finite_differences_on(compute);
    }
}

fn gradients_match_finite_differences_on(compute: ComputeDevice) {
    let device = compute.burn_device().unwrap().autodiff();
    let (v, w, t) = inputs(&device);
    let (v, w, t) = (v.require_grad(), w.require_grad(), t.require_grad());
    let probe = Tensor::<3>::random([B, N, 3], Distribution::Uniform(-1.0, 1.0), &device);
    let loss = (lbs(v.clone(), w.clone(), t.clone()) * probe.clone()).sum();
    let grads = loss.backward();
    let analytic = [to_vec(v.grad(&grads).unwrap()), to_vec(w.grad(&grads).unwrap()), to_vec(t.grad(&grads).unwrap())];
    let (mut x, p) = ([to_vec(v), to_vec(w), to_vec(t)], to_vec(probe));
    let objective = |x: &[Vec<f32>; 3]| -> f64 {
        let out = lbs_forward_slices(&x[0], &x[1], &x[2], (B, N, J));
        out.iter().zip(&p).map(|(a, b)| (*a as f64) * (*b as f64)).sum()
    };
    let eps = 1e-2f32;
    for input in 0..3 {
        for k in 0..x[input].len() {
            let original = x[input][k];
            x[input][k] = original + eps;
            let plus = objective(&x);
            x[input][k] = original - eps;
            let minus = objective(&x);
            x[input][k] = original;
            let numeric = (plus - minus) / (2.0 * eps as f64);
            let a = analytic[input][k] as f64;
            // LBS is linear in each input separately, so central differences are exact up to rounding.
            assert!(
                (a - numeric).abs() <= 1e-3 * (1.0 + numeric.abs()),
                "{compute}: input {input}, entry {k}: analytic {a}, numeric {numeric}"
            );
        }
    }
}

#[test]
fn operator_and_composite_agree_on_every_compiled_device() {
    // Enough vertices for the CubeCL kernel to span several cubes.
    let (b, n, j) = (3, 1000, 24);
    let reference = reference();
    let v = Tensor::<2>::random([n, 3], Distribution::Uniform(-1.0, 1.0), &reference);
    let w = Tensor::<3>::random([b, n, j], Distribution::Uniform(0.0, 1.0), &reference);
    let t = Tensor::<4>::random([b, j, 3, 4], Distribution::Uniform(-1.0, 1.0), &reference);
    let expected = to_vec(lbs(v.clone(), w.clone(), t.clone()));
    for device in ComputeDevice::compiled() {
        let d = device.burn_device().unwrap();
        let v2 = Tensor::<2>::from_data(TensorData::new(to_vec(v.clone()), [n, 3]), &d);
        let w2 = Tensor::<3>::from_data(TensorData::new(to_vec(w.clone()), [b, n, j]), &d);
        let t2 = Tensor::<4>::from_data(TensorData::new(to_vec(t.clone()), [b, j, 3, 4]), &d);
        let operator = to_vec(lbs(v2.clone(), w2.clone(), t2.clone()));
        let composite = to_vec(lbs_composite(v2, w2, t2));
        for ((a, c), e) in operator.iter().zip(&composite).zip(&expected) {
            assert!((a - e).abs() < 1e-4 && (c - e).abs() < 1e-4, "{device}: operator {a}, composite {c}, ndarray {e}");
        }
    }
}

#[test]
#[cfg(feature = "ndarray")]
fn the_extension_is_reached_through_dispatch_on_ndarray() {
    use vinecs_models::ops::lbs::LbsBackend;
    // Calling the trait directly proves the fused path is what `lbs` uses on ndarray.
    let device = ComputeDevice::Ndarray.burn_device().unwrap();
    let (v, w, t) = inputs(&device);
    let direct = Tensor::<3>::from_dispatch(<burn::backend::Dispatch as LbsBackend>::lbs(
        v.clone().into_dispatch(),
        w.clone().into_dispatch(),
        t.clone().into_dispatch(),
    ));
    assert_eq!(to_vec(direct), to_vec(lbs(v, w, t)));
    assert_eq!(ComputeDevice::of(&device), Some(ComputeDevice::Ndarray));
    assert_eq!(ComputeDevice::of(&device.autodiff()), Some(ComputeDevice::Ndarray));
}

#[test]
fn gradients_asked_for_alone_equal_those_computed_together() {
    // Training differentiates the weights only; the backward then skips dV and dT.
    let device = reference().autodiff();
    let (v, w, t) = inputs(&device);
    let probe = Tensor::<3>::random([B, N, 3], Distribution::Uniform(-1.0, 1.0), &device);
    let all = {
        let (v, w, t) = (v.clone().require_grad(), w.clone().require_grad(), t.clone().require_grad());
        let grads = (lbs(v, w.clone(), t) * probe.clone()).sum().backward();
        to_vec(w.grad(&grads).unwrap())
    };
    let w = w.require_grad();
    let grads = (lbs(v, w.clone(), t) * probe).sum().backward();
    assert_eq!(to_vec(w.grad(&grads).unwrap()), all);
}

#[test]
fn gradients_equal_the_composite_across_chunks_poses_and_subsets() {
    // Several chunks of vertices (2048 on the host, 256 in the wgpu kernel's partial sums), a
    // last block of fewer than four rows, two poses and CesiumMan's 19 joints; every subset of
    // inputs asked for, as the host backward skips the rest; on every compiled device.
    let (b, n, j) = (2, 2 * 2048 + 903, 19);
    let reference = reference();
    let values = [
        to_vec(Tensor::<2>::random([n, 3], Distribution::Uniform(-1.0, 1.0), &reference)),
        to_vec(Tensor::<3>::random([b, n, j], Distribution::Uniform(0.0, 1.0), &reference)),
        to_vec(Tensor::<4>::random([b, j, 3, 4], Distribution::Uniform(-1.0, 1.0), &reference)),
        to_vec(Tensor::<3>::random([b, n, 3], Distribution::Uniform(-1.0, 1.0), &reference)),
    ];
    for compute in ComputeDevice::compiled() {
        let device = compute.burn_device().unwrap().autodiff();
        let v = Tensor::<2>::from_data(TensorData::new(values[0].clone(), [n, 3]), &device);
        let w = Tensor::<3>::from_data(TensorData::new(values[1].clone(), [b, n, j]), &device);
        let t = Tensor::<4>::from_data(TensorData::new(values[2].clone(), [b, j, 3, 4]), &device);
        let probe = Tensor::<3>::from_data(TensorData::new(values[3].clone(), [b, n, 3]), &device);
        let gradients = |fused: bool, wanted: [bool; 3]| -> [Option<Vec<f32>>; 3] {
            let (v, w, t) = (
                if wanted[0] { v.clone().require_grad() } else { v.clone() },
                if wanted[1] { w.clone().require_grad() } else { w.clone() },
                if wanted[2] { t.clone().require_grad() } else { t.clone() },
            );
            let out = if fused {
                lbs(v.clone(), w.clone(), t.clone())
            } else {
                lbs_composite(v.clone(), w.clone(), t.clone())
            };
            let grads = (out * probe.clone()).sum().backward();
            [v.grad(&grads).map(to_vec), w.grad(&grads).map(to_vec), t.grad(&grads).map(to_vec)]
        };
        for wanted in
            [[true, true, true], [false, true, false], [false, false, true], [true, false, false], [true, true, false]]
        {
            let (fused, composite) = (gradients(true, wanted), gradients(false, wanted));
            for input in 0..3 {
                assert_eq!(
                    fused[input].is_some(),
                    wanted[input],
                    "{compute}, {wanted:?}: gradient {input} present exactly when asked for"
                );
                let (Some(a), Some(c)) = (&fused[input], &composite[input]) else {
                    continue;
                };
                assert_eq!(a.len(), c.len(), "{compute}, {wanted:?}: gradient {input}");
                let scale = c.iter().fold(1f32, |m, x| m.max(x.abs()));
                for (k, (x, y)) in a.iter().zip(c).enumerate() {
                    assert!(
                        (x - y).abs() <= 1e-5 * scale,
                        "{compute}, {wanted:?}: input {input}, entry {k}: fused {x}, composite {y}"
                    );
                }
            }
        }
    }
}
