//! Forward kinematics in tensors: the skinning transforms of a corrected pose against the
//! host skeleton's (`vinecs::Skeleton`), and their gradients in the corrections against
//! central finite differences of the host's, on every compiled device.

use burn::tensor::{Device, Tensor, TensorData};
use glam::{Quat, Vec3};
use vinecs::skeleton::{Joint, axis_angle_to_quat, quat_to_axis_angle};
use vinecs::{Pose, Skeleton};
use vinecs_models::ComputeDevice;
use vinecs_models::kinematics::{KinematicChain, affine_rows, local_frames};

/// A branching skeleton with rest rotations: root, spine, head, and an arm of two joints.
fn skeleton() -> Skeleton {
    let joint = |name: &str, parent, offset: [f32; 3], rest: Quat| Joint {
        name: name.into(),
        parent,
        offset: Vec3::from(offset),
        rest_rotation: rest,
    };
    Skeleton {
        joints: vec![
            joint("root", None, [0.1, -0.2, 0.9], Quat::from_rotation_z(0.4)),
            joint("spine", Some(0), [0.0, 0.0, 0.3], Quat::IDENTITY),
            joint("head", Some(1), [0.0, 0.05, 0.25], Quat::from_rotation_x(-0.2)),
            joint("arm", Some(1), [0.2, 0.0, 0.2], Quat::from_rotation_y(0.7)),
            joint("hand", Some(3), [0.0, 0.0, 0.3], Quat::IDENTITY),
        ],
    }
}

fn pose(seed: f32) -> Pose {
    let v = |k: f32| Vec3::new((seed * k).sin(), (seed * k * 1.3).cos(), (seed * k * 0.7).sin()) * 0.6;
    Pose { root_translation: v(9.0) * 0.3, rotations: (1..=5).map(|k| v(k as f32)).collect() }
}

/// The tracked pose with the corrections applied as the kinematics define them.
fn corrected(pose: &Pose, corrections: &[f32], shift: &[f32]) -> Pose {
    Pose {
        root_translation: pose.root_translation + Vec3::from_slice(shift),
        rotations: pose
            .rotations
            .iter()
            .zip(corrections.chunks(3))
            .map(|(&r, c)| quat_to_axis_angle(axis_angle_to_quat(r) * axis_angle_to_quat(Vec3::from_slice(c))))
            .collect(),
    }
}

fn host_transforms(skeleton: &Skeleton, canonical: &Pose, poses: &[Pose]) -> Vec<f32> {
    poses
        .iter()
        .flat_map(|p| skeleton.skinning_transforms(canonical, p).iter().flat_map(affine_rows).collect::<Vec<_>>())
        .collect()
}

struct Inputs {
    rotations: Tensor<4>,
    translations: Tensor<3>,
}

fn inputs(skeleton: &Skeleton, poses: &[Pose], device: &Device) -> Inputs {
    let (b, j) = (poses.len(), skeleton.len());
    let (mut rotations, mut translations) = (Vec::new(), Vec::new());
    for p in poses {
        let (r, t) = local_frames(skeleton, p);
        rotations.extend(r);
        translations.extend(t);
    }
    Inputs {
        rotations: Tensor::from_data(TensorData::new(rotations, [b, j, 3, 3]), device),
        translations: Tensor::from_data(TensorData::new(translations, [b, j, 3]), device),
    }
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

#[test]
fn corrected_transforms_match_the_host_skeleton_and_their_gradients_finite_differences() {
    let skeleton = skeleton();
    let (canonical, tracked) = (pose(0.3), vec![pose(1.1), pose(2.7)]);
    let (b, j) = (tracked.len(), skeleton.len());
    let corrections: Vec<f32> = (0..b * j * 3).map(|k| 0.05 * ((k as f32) * 0.37).sin()).collect();
    let shifts: Vec<f32> = (0..b * 3).map(|k| 0.01 * ((k as f32) * 1.7).cos()).collect();
    let probe: Vec<f32> = (0..b * j * 12).map(|k| ((k as f32) * 0.61).cos()).collect();
    let host = |corrections: &[f32], shifts: &[f32]| -> Vec<f32> {
        let poses: Vec<Pose> =
            (0..b).map(|i| corrected(&tracked[i], &corrections[i * j * 3..][..j * 3], &shifts[i * 3..][..3])).collect();
        host_transforms(&skeleton, &canonical, &poses)
    };
    let objective =
        |c: &[f32], s: &[f32]| -> f64 { host(c, s).iter().zip(&probe).map(|(a, p)| (*a * *p) as f64).sum() };
    for compute in ComputeDevice::compiled() {
        let device = compute.burn_device().unwrap().autodiff();
        let chain = KinematicChain::of_skeleton(&skeleton, &canonical, &device);
        let given = inputs(&skeleton, &tracked, &device);
        // Zero corrections reproduce the tracked poses' transforms.
        let zero = chain.skinning_transforms(
            given.rotations.clone(),
            given.translations.clone(),
            Tensor::zeros([b, j, 3], &device),
            Tensor::zeros([b, 3], &device),
        );
        for (a, e) in to_vec(zero).iter().zip(host_transforms(&skeleton, &canonical, &tracked)) {
            assert!((a - e).abs() < 1e-5, "{compute}: uncorrected {a} vs {e}");
        }
        let c = Tensor::<3>::from_data(TensorData::new(corrections.clone(), [b, j, 3]), &device).require_grad();
        let s = Tensor::<2>::from_data(TensorData::new(shifts.clone(), [b, 3]), &device).require_grad();
        let transforms = chain.skinning_transforms(given.rotations, given.translations, c.clone(), s.clone());
        for (a, e) in to_vec(transforms.clone()).iter().zip(host(&corrections, &shifts)) {
            assert!((a - e).abs() < 1e-5, "{compute}: corrected {a} vs {e}");
        }
        let weights = Tensor::<4>::from_data(TensorData::new(probe.clone(), [b, j, 3, 4]), &device);
        let grads = (transforms * weights).sum().backward();
        let (dc, ds) = (to_vec(c.grad(&grads).unwrap()), to_vec(s.grad(&grads).unwrap()));
        let eps = 1e-2f32;
        let numeric = |k: usize, of_shift: bool| -> f64 {
            let (mut cp, mut sp) = (corrections.clone(), shifts.clone());
            let (mut cm, mut sm) = (corrections.clone(), shifts.clone());
            if of_shift {
                sp[k] += eps;
                sm[k] -= eps;
            } else {
                cp[k] += eps;
                cm[k] -= eps;
            }
            (objective(&cp, &sp) - objective(&cm, &sm)) / (2.0 * eps as f64)
        };
        for (k, &a) in dc.iter().enumerate() {
            let n = numeric(k, false);
            // Central differences of a rotation are exact to O(eps^2).
            assert!((a as f64 - n).abs() <= 2e-3 * (1.0 + n.abs()), "{compute}: correction {k}: {a} vs {n}");
        }
        for (k, &a) in ds.iter().enumerate() {
            let n = numeric(k, true);
            assert!((a as f64 - n).abs() <= 2e-3 * (1.0 + n.abs()), "{compute}: root shift {k}: {a} vs {n}");
        }
    }
}

#[test]
fn gradients_at_zero_corrections_are_finite() {
    // Every correction starts at zero, where the rotation angle's own gradient is undefined.
    let skeleton = skeleton();
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    let chain = KinematicChain::of_skeleton(&skeleton, &pose(0.3), &device);
    let given = inputs(&skeleton, &[pose(1.1)], &device);
    let c = Tensor::<3>::zeros([1, 5, 3], &device).require_grad();
    let transforms =
        chain.skinning_transforms(given.rotations, given.translations, c.clone(), Tensor::zeros([1, 3], &device));
    let grads = (transforms.clone() * transforms).sum().backward();
    let gradient = to_vec(c.grad(&grads).unwrap());
    assert!(gradient.iter().all(|g| g.is_finite()) && gradient.iter().any(|g| g.abs() > 1e-3), "{gradient:?}");
}
