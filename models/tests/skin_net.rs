//! SkinNet's parameterisation, `softmax(log(W_0 + eps) + f)`: it starts at the initial
//! weights, yet Adam at the shipped skinning learning rate ([`SHIPPED_SKINNING_RATE`]) moves
//! weight onto a joint whose initial weight is zero (`f` must reach about `log(0.5 / eps)`,
//! 13.8) within a few hundred steps, and the correction can depend on the pose, with the
//! shipped local pose conditioning.

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Tensor, TensorData};
use vinecs_models::ComputeDevice;
use vinecs_models::burn;
use vinecs_models::nets::skin_net::prior_logits;
use vinecs_models::nets::{PoseConditioning, PositionalEncoding, SkinNetConfig};

/// `[skinning] learning_rate` of train's default configuration (`vinecs_train::config`, which
/// this crate cannot depend on; train's `the_shipped_skinning_rate_is_the_one_skin_net_is_tested_at`
/// keeps the two equal).
pub const SHIPPED_SKINNING_RATE: f64 = 1e-3;

#[test]
fn skin_net_moves_weight_onto_a_joint_with_zero_initial_weight() {
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    device.seed(3);
    let (n, j) = (64usize, 4usize);
    let points: Vec<[f32; 3]> = (0..n).map(|i| [i as f32 / n as f32, (i % 7) as f32 / 7.0, 0.5]).collect();
    let encoding = PositionalEncoding::for_bounds([0.0; 3], [1.0; 3], 6);
    let encoded = encoding.encode(&points, &device);
    // Initial weights: all on joint 0. Target: half on joint 1 for pose A, all on joint 0 for
    // pose B (a pose-dependent change of support).
    let initial: Vec<f32> = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    let initial = Tensor::<2>::from_data(TensorData::new(initial, [n, j]), &device);
    let prior = prior_logits(initial.clone());
    let pose_dims = 3 * j;
    let poses = Tensor::<2>::from_data(
        TensorData::new([vec![0.8f32; pose_dims], vec![-0.8f32; pose_dims]].concat(), [2, pose_dims]),
        &device,
    );
    let target_a: Vec<f32> = (0..n).flat_map(|_| [0.5, 0.5, 0.0, 0.0]).collect();
    let target_b: Vec<f32> = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    let target = Tensor::<3>::from_data(TensorData::new([target_a, target_b].concat(), [2, n, j]), &device);
    let mut net = SkinNetConfig {
        encoding,
        joints: j,
        pose_dims,
        hidden: 128,
        depth: 4,
        pose_conditioning: PoseConditioning::Local,
        joint_groups: Vec::new(),
        support: Vec::new(),
    }
    .init(&device);
    let first = net.forward(encoded.clone(), poses.clone(), prior.clone());
    let start = (first - initial.reshape([1, n, j])).abs().max().into_scalar::<f32>();
    assert!(start < 1e-3, "SkinNet does not start at the initial weights: off by {start}");
    let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
    for _ in 0..400 {
        let weights = net.forward(encoded.clone(), poses.clone(), prior.clone());
        let difference = weights - target.clone();
        let loss = (difference.clone() * difference).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optimizer.step(SHIPPED_SKINNING_RATE, net, grads);
    }
    let weights = net.forward(encoded, poses, prior).into_data().try_into_vec::<f32>().unwrap();
    let (on_joint_1_a, on_joint_1_b): (f32, f32) = (
        (0..n).map(|i| weights[i * j + 1]).sum::<f32>() / n as f32,
        (0..n).map(|i| weights[(n + i) * j + 1]).sum::<f32>() / n as f32,
    );
    println!("mean weight on joint 1: pose A {on_joint_1_a:.3} (target 0.5), pose B {on_joint_1_b:.3} (target 0)");
    assert!(on_joint_1_a > 0.4, "pose A: only {on_joint_1_a} moved onto joint 1");
    assert!(on_joint_1_b < 0.1, "pose B: {on_joint_1_b} on joint 1");
}

/// A joint outside the support (`SkinNetConfig::support`) keeps exactly zero weight while
/// Adam pulls towards it; the supported joint still learns.
#[test]
fn a_restricted_skin_net_never_weights_unsupported_joints() {
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    device.seed(4);
    let (n, j) = (32usize, 3usize);
    let points: Vec<[f32; 3]> = (0..n).map(|i| [i as f32 / n as f32, 0.5, 0.5]).collect();
    let encoding = PositionalEncoding::for_bounds([0.0; 3], [1.0; 3], 4);
    let encoded = encoding.encode(&points, &device);
    let initial: Vec<f32> = (0..n).flat_map(|_| [1.0, 0.0, 0.0]).collect();
    let prior = prior_logits(Tensor::from_data(TensorData::new(initial, [n, j]), &device));
    let poses = Tensor::<2>::from_data(TensorData::new(vec![0.3f32; 3 * j], [1, 3 * j]), &device);
    let target_row = [0.2f32, 0.4, 0.4];
    let target = Tensor::<3>::from_data(TensorData::new(target_row.repeat(n), [1, n, j]), &device);
    let config = SkinNetConfig {
        encoding,
        joints: j,
        pose_dims: 3 * j,
        hidden: 32,
        depth: 2,
        pose_conditioning: PoseConditioning::Local,
        joint_groups: Vec::new(),
        support: vec![true, true, false],
    };
    let mut net = config.init(&device);
    let mut optimizer = AdamConfig::new().with_epsilon(1e-8).init();
    for _ in 0..150 {
        let difference = net.forward(encoded.clone(), poses.clone(), prior.clone()) - target.clone();
        let grads = GradientsParams::from_grads((difference.clone() * difference).mean().backward(), &net);
        net = optimizer.step(5e-3, net, grads);
    }
    let weights = net.forward(encoded, poses, prior).into_data().try_into_vec::<f32>().unwrap();
    let mean = |k: usize| (0..n).map(|i| weights[i * j + k]).sum::<f32>() / n as f32;
    assert!(weights.chunks(j).all(|row| row[2] == 0.0), "an unsupported joint got weight");
    assert!(mean(1) > 0.3, "the supported joint did not learn: {}", mean(1));
}
