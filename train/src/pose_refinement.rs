//! Per-frame pose refinement: tracked poses are a few degrees off at every joint and a
//! centimetre at the root, and weights fitted to them bend to explain those errors. Each
//! training frame gets a correction of every joint's local rotation (axis-angle, composed on
//! the right of the tracked one) and of the root translation, zero at start, learned from the
//! same silhouette and rendering losses as the skinning (`vinecs_models::kinematics`), with a
//! prior towards the tracked pose and a smoothness term on the corrected motion.
//!
//! The schedule keeps the weights from absorbing the pose errors: the `poses` stage first fits
//! the corrections alone with the initial weights, on many frames per step, before SkinNet
//! learns anything; then the skinning stages refine poses and weights together, the poses at
//! a smaller rate, and the `refit` stage after stage 1 fits the corrections alone again with
//! the skinning stage 1 learned. Poses fitted to wrong weights still move towards what those
//! weights explain, and those moves repeat with the pose while a tracker's errors do not, so
//! the prior weighs the part of the corrections that the tracked pose predicts more
//! ([`PosePredictable`]).
//! The canonical frame is never corrected: the template defines it.

use std::collections::BTreeMap;

use burn::module::{Module, Param};
use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;
use vinecs::Pose;
use vinecs::skeleton::{axis_angle_to_quat, quat_to_axis_angle};
use vinecs_models::burn;
use vinecs_models::kinematics::axis_angle_to_matrix;

use crate::config::PoseRefinementConfig;
use crate::data::FramePose;

/// Metres of root translation per unit of [`PoseCorrections::translations`]. A rotation
/// step of r radians moves a limb half a metre away by r / 2 metres; at a tenth of a metre
/// per unit the same Adam step moves the root by r / 10: both stay within a segmenter's
/// pixel at the start, and neither dominates the other's step.
pub const ROOT_SHIFT_UNIT: f32 = 0.1;

/// The corrections of every training frame: `rotations [F, J, 3]` (axis-angle, radians) and
/// `translations [F, 3]` (units of [`ROOT_SHIFT_UNIT`]), row `f` for the training frame of
/// slot `f` ([`FramePose::slot`]).
#[derive(Module, Debug)]
pub struct PoseCorrections {
    pub rotations: Param<Tensor<3>>,
    pub translations: Param<Tensor<2>>,
}

impl PoseCorrections {
    pub fn zeros(frames: usize, joints: usize, device: &Device) -> PoseCorrections {
        PoseCorrections {
            rotations: Param::from_tensor(Tensor::zeros([frames, joints, 3], device)),
            translations: Param::from_tensor(Tensor::zeros([frames, 3], device)),
        }
    }

    pub fn frames(&self) -> usize {
        self.rotations.val().dims()[0]
    }

    /// The corrections of a batch of frames: rotations `[B, J, 3]` and root shifts `[B, 3]` in
    /// metres; zero for a frame without a slot (the canonical frame).
    pub fn of_batch(&self, frames: &[&FramePose]) -> (Tensor<3>, Tensor<2>) {
        let [_, j, _] = self.rotations.val().dims();
        let device = self.rotations.val().device();
        let (rotations, translations): (Vec<Tensor<3>>, Vec<Tensor<2>>) = frames
            .iter()
            .map(|f| match f.slot {
                Some(slot) => (
                    self.rotations.val().narrow(0, slot, 1),
                    self.translations.val().narrow(0, slot, 1) * ROOT_SHIFT_UNIT,
                ),
                None => (Tensor::zeros([1, j, 3], &device), Tensor::zeros([1, 3], &device)),
            })
            .unzip();
        (Tensor::cat(rotations, 0), Tensor::cat(translations, 0))
    }

    /// Host copies: rotations `[F][J]` and root shifts `[F]` in metres.
    pub fn to_host(&self) -> anyhow::Result<(Vec<Vec<Vec3>>, Vec<Vec3>)> {
        let [f, j, _] = self.rotations.val().dims();
        let read = |t: Tensor<2>| -> anyhow::Result<Vec<f32>> {
            t.into_data().try_into_vec::<f32>().map_err(|e| anyhow::anyhow!("reading the pose corrections: {e:?}"))
        };
        let r = read(self.rotations.val().detach().reshape([f * j, 3]))?;
        let t = read(self.translations.val().detach())?;
        let rotations =
            r.chunks(3 * j).map(|frame| frame.chunks(3).map(|v| Vec3::new(v[0], v[1], v[2])).collect()).collect();
        let shifts = t.chunks(3).map(|v| Vec3::new(v[0], v[1], v[2]) * ROOT_SHIFT_UNIT).collect();
        Ok((rotations, shifts))
    }
}

/// The tracked motion of the training frames as constants of the smoothness term: local
/// rotations `R(rest) R(pose)` `[F, J, 3, 3]` and root translations `[F, 3]` by slot, and the
/// slots of every run of three consecutive frame numbers.
#[derive(Clone, Debug)]
pub struct TrackedMotion {
    rotations: Tensor<4>,
    translations: Tensor<2>,
    /// Slots of frames `t - 1`, `t`, `t + 1`, each `[T]`; `None` when no three training frames
    /// are consecutive.
    triples: Option<[Tensor<1, Int>; 3]>,
}

impl TrackedMotion {
    /// `frames` are the training frames in slot order (their tracked poses included).
    pub fn new(frames: &[FramePose], device: &Device) -> TrackedMotion {
        let f = frames.len();
        let j = frames.first().map_or(0, |p| p.local_translations.len() / 3);
        let rotations: Vec<f32> = frames.iter().flat_map(|p| p.local_rotations.iter().copied()).collect();
        // The root's local translation is its offset plus the root translation.
        let translations: Vec<f32> = frames.iter().flat_map(|p| p.local_translations[..3].iter().copied()).collect();
        let slot_of: BTreeMap<u32, usize> = frames.iter().filter_map(|p| Some((p.frame, p.slot?))).collect();
        let mut columns = [Vec::new(), Vec::new(), Vec::new()];
        for (&frame, &slot) in &slot_of {
            let (Some(before), Some(after)) =
                (frame.checked_sub(1).and_then(|b| slot_of.get(&b)), slot_of.get(&(frame + 1)))
            else {
                continue;
            };
            for (column, s) in columns.iter_mut().zip([*before, slot, *after]) {
                column.push(s as i64);
            }
        }
        let triples = (!columns[0].is_empty()).then(|| {
            columns.map(|c| {
                let n = c.len();
                Tensor::<1, Int>::from_data(TensorData::new(c, [n]), device)
            })
        });
        TrackedMotion {
            rotations: Tensor::from_data(TensorData::new(rotations, [f, j, 3, 3]), device),
            translations: Tensor::from_data(TensorData::new(translations, [f, 3]), device),
            triples,
        }
    }
}

/// The prior towards the tracked pose for a batch's corrections (`[B, J, 3]` radians, `[B, 3]`
/// metres): the mean over the batch of `sum_j |delta_j|^2 / sigma_r^2 + |dt|^2 / sigma_t^2`,
/// divided by the joint count, so that one weight serves skeletons of any size.
pub fn prior_loss(rotations: Tensor<3>, shifts: Tensor<2>, config: &PoseRefinementConfig) -> Tensor<1> {
    let [b, j, _] = rotations.dims();
    let sigma_r = config.rotation_scale_degrees.to_radians() as f32;
    let sigma_t = config.translation_scale_meters as f32;
    let rotation = (rotations.clone() * rotations).sum() / (sigma_r * sigma_r * (b * j) as f32);
    let shift = (shifts.clone() * shifts).sum() / (sigma_t * sigma_t * (b * j) as f32);
    rotation + shift
}

/// Frames on either side over which the tracked pose is averaged before it serves as a
/// feature of [`PosePredictable`].
pub const FEATURE_SMOOTHING_FRAMES: u32 = 4;

/// What the tracked pose predicts of the corrections, for the prior's pose-dependent part.
/// Per joint `j`, an orthonormal basis `Q_j` `[k, F]` (over slots) of the span of the
/// training frames' features `1` and the normalised pose (SkinNet's input) of `j`, its parent
/// and its children: `|Q_j c_j|^2` is the part of joint `j`'s corrections `c_j` `[F, 3]` that
/// a linear function of that pose explains. A tracker's errors do not repeat with the pose,
/// and so are nearly orthogonal to it (`k / F` of their energy); corrections that explain what
/// the weights get wrong do repeat with it (on a generated capture with exact poses, 78% of the
/// corrections fitted to bone heat's weights lay in this span). The features are the tracked
/// pose averaged over the consecutive training frames within [`FEATURE_SMOOTHING_FRAMES`]: a
/// frame's own tracked rotation holds its error, which the correction cancels, so unsmoothed it
/// would call the correction of a joint that hardly moves predictable (measured: with 3
/// degrees of noise, the refined poses kept 2.33 degrees of error instead of 1.43).
#[derive(Clone, Debug)]
pub struct PosePredictable {
    /// `[J, K, F]`, rows beyond a joint's own `k` zero; a joint with too few frames to tell
    /// noise from pose dependence (`F < 4 k`) has none.
    basis: Tensor<3>,
}

impl PosePredictable {
    /// `frames` in slot order (the canonical frame, without a slot, takes no part), `parents`
    /// of the skeleton's joints. None without a joint that has enough frames.
    pub fn new(frames: &[FramePose], parents: &[Option<usize>], device: &Device) -> Option<PosePredictable> {
        let f = frames.len();
        let j = parents.len();
        let slotted: Vec<&FramePose> = frames.iter().filter(|p| p.slot.is_some()).collect();
        let by_number: BTreeMap<u32, &FramePose> = frames.iter().map(|p| (p.frame, p)).collect();
        let smoothed: Vec<Vec<f32>> = slotted
            .iter()
            .map(|p| {
                let window = p.frame.saturating_sub(FEATURE_SMOOTHING_FRAMES)..=p.frame + FEATURE_SMOOTHING_FRAMES;
                let near: Vec<&FramePose> = by_number.range(window).map(|(_, &q)| q).collect();
                (0..p.normalized.len())
                    .map(|k| near.iter().map(|q| q.normalized[k]).sum::<f32>() / near.len() as f32)
                    .collect()
            })
            .collect();
        // A column over slots: `value` of each slotted frame's features, zero elsewhere.
        let column = |value: &dyn Fn(&[f32]) -> f32| -> Vec<f32> {
            let mut column = vec![0f32; f];
            for (p, features) in slotted.iter().zip(&smoothed) {
                column[p.slot.expect("filtered")] = value(features);
            }
            column
        };
        let bases: Vec<Vec<Vec<f32>>> = (0..j)
            .map(|joint| {
                let mut neighbours = vec![joint];
                neighbours.extend(parents[joint]);
                neighbours.extend((0..j).filter(|&c| parents[c] == Some(joint)));
                let mut columns = vec![column(&|_| 1.0)];
                for &n in &neighbours {
                    columns.extend((0..3).map(|axis| column(&|features| features[3 * n + axis])));
                }
                if slotted.len() < 4 * columns.len() {
                    return Vec::new();
                }
                orthonormal_basis(columns)
            })
            .collect();
        let k = bases.iter().map(Vec::len).max().unwrap_or(0);
        if k == 0 {
            return None;
        }
        let mut data = vec![0f32; j * k * f];
        for (joint, basis) in bases.iter().enumerate() {
            for (row, q) in basis.iter().enumerate() {
                data[(joint * k + row) * f..][..f].copy_from_slice(q);
            }
        }
        Some(PosePredictable { basis: Tensor::from_data(TensorData::new(data, [j, k, f]), device) })
    }
}

/// Modified Gram-Schmidt over `columns` (each `[F]`), in f64; a column (nearly) in the span
/// of those before it adds nothing (a joint that never moves, features that repeat).
fn orthonormal_basis(columns: Vec<Vec<f32>>) -> Vec<Vec<f32>> {
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for column in columns {
        let mut v: Vec<f64> = column.iter().map(|&x| x as f64).collect();
        let norm0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for q in &basis {
            let d: f64 = q.iter().zip(&v).map(|(a, b)| a * b).sum();
            v.iter_mut().zip(q).for_each(|(x, q)| *x -= d * q);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-6 * norm0.max(1e-12) && norm > 1e-9 {
            basis.push(v.into_iter().map(|x| x / norm).collect());
        }
    }
    basis.into_iter().map(|q| q.into_iter().map(|x| x as f32).collect()).collect()
}

/// The prior's pose-dependent part over every training frame's corrections: the mean over
/// joints and frames of `|Q_j c_j|^2 / sigma_r^2` ([`PosePredictable`]), on the scale of
/// [`prior_loss`].
pub fn pose_predictable_loss(
    corrections: &PoseCorrections,
    predictable: &PosePredictable,
    config: &PoseRefinementConfig,
) -> Tensor<1> {
    let rotations = corrections.rotations.val();
    let [f, j, _] = rotations.dims();
    let sigma_r = config.rotation_scale_degrees.to_radians() as f32;
    let explained = predictable.basis.clone().matmul(rotations.swap_dims(0, 1));
    (explained.clone() * explained).sum() / (sigma_r * sigma_r * (f * j) as f32)
}

/// `x[t - 1] - 2 x[t] + x[t + 1]` over the triples, along the first axis.
fn second_difference<const D: usize>(x: Tensor<D>, triples: &[Tensor<1, Int>; 3]) -> Tensor<D> {
    x.clone().select(0, triples[0].clone()) - x.clone().select(0, triples[1].clone()) * 2.0
        + x.select(0, triples[2].clone())
}

/// Smoothness of the corrected motion: the mean squared second difference over consecutive
/// frames of every joint's corrected local rotation matrix (`|dR|_F^2 = 2 |d theta|^2` for
/// small steps, so that the scale is the prior's; matrices, not axis-angle vectors, so that a
/// root turning past pi is smooth too) and of the root translation. Tracker jitter is white
/// from frame to frame while the motion is smooth, so the corrected motion's acceleration,
/// not the corrections' own differences, is what a smoothness term should penalise. None
/// without three consecutive training frames.
pub fn smoothness_loss(
    corrections: &PoseCorrections,
    tracked: &TrackedMotion,
    config: &PoseRefinementConfig,
) -> Option<Tensor<1>> {
    let triples = tracked.triples.as_ref()?;
    let rotations = tracked.rotations.clone().matmul(axis_angle_to_matrix(corrections.rotations.val()));
    let translations = tracked.translations.clone() + corrections.translations.val() * ROOT_SHIFT_UNIT;
    let (a, t) = (second_difference(rotations, triples), second_difference(translations, triples));
    let [n, j, _, _] = a.dims();
    let sigma_r = config.rotation_scale_degrees.to_radians() as f32;
    let sigma_t = config.translation_scale_meters as f32;
    Some(
        (a.clone() * a).sum() / (2.0 * sigma_r * sigma_r * (n * j) as f32)
            + (t.clone() * t).sum() / (sigma_t * sigma_t * (n * j) as f32),
    )
}

/// The mean angle, degrees, of the corrections of the frames with a slot.
pub fn mean_correction_degrees(corrections: &PoseCorrections) -> f32 {
    let r = corrections.rotations.val().detach();
    let [f, j, _] = r.dims();
    let angles = (r.clone() * r).sum_dim(2).sqrt();
    let mean = angles.sum().into_data().iter::<f32>().next().unwrap_or(0.0) / (f * j).max(1) as f32;
    mean.to_degrees()
}

/// The poses of `frames` (in slot order) with their corrections applied (host copies by slot,
/// [`PoseCorrections::to_host`]), by frame number; the canonical frame keeps its pose.
pub fn refined_poses(
    capture: &vinecs_datasets::Capture,
    frames: &[u32],
    rotations: &[Vec<Vec3>],
    shifts: &[Vec3],
) -> BTreeMap<u32, Pose> {
    frames
        .iter()
        .enumerate()
        .map(|(slot, &frame)| {
            let pose = capture.pose(frame).expect("the reader checks the split");
            let refined = match frame == capture.subject.canonical_frame {
                true => pose.clone(),
                false => Pose {
                    root_translation: pose.root_translation + shifts[slot],
                    rotations: pose
                        .rotations
                        .iter()
                        .zip(&rotations[slot])
                        .map(|(&r, &c)| quat_to_axis_angle(axis_angle_to_quat(r) * axis_angle_to_quat(c)))
                        .collect(),
                },
            };
            (frame, refined)
        })
        .collect()
}

/// Mean correction per joint, degrees, over every slot (the figure's bars), from host copies.
pub fn mean_correction_per_joint(rotations: &[Vec<Vec3>]) -> Vec<f32> {
    let joints = rotations.first().map_or(0, |r| r.len());
    let mut sums = vec![0f32; joints];
    for frame in rotations {
        for (sum, r) in sums.iter_mut().zip(frame) {
            *sum += r.length().to_degrees();
        }
    }
    sums.into_iter().map(|s| s / rotations.len().max(1) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of three joints over 80 frames (the first the canonical, without a slot), each
    /// frame's normalised pose a smooth function of time.
    fn frames() -> Vec<FramePose> {
        (0..80u32)
            .map(|t| FramePose {
                frame: t,
                transforms: Vec::new(),
                affines: Vec::new(),
                normalized: (0..9).map(|k| (0.05 * t as f32 * (1.0 + k as f32 * 0.3) + k as f32).sin()).collect(),
                slot: (t > 0).then_some(t as usize),
                local_rotations: Vec::new(),
                local_translations: Vec::new(),
                motion: Vec::new(),
            })
            .collect()
    }

    fn loss_of(rotations: Vec<f32>, predictable: &PosePredictable, device: &Device) -> f32 {
        let corrections = PoseCorrections {
            rotations: Param::from_tensor(Tensor::from_data(TensorData::new(rotations, [80, 3, 3]), device)),
            translations: Param::from_tensor(Tensor::zeros([80, 3], device)),
        };
        let config = PoseRefinementConfig::default();
        pose_predictable_loss(&corrections, predictable, &config).into_scalar::<f32>()
    }

    #[test]
    fn corrections_that_repeat_with_the_pose_are_predictable_and_jitter_is_not() {
        let device = vinecs_models::ComputeDevice::default_compiled().burn_device().unwrap();
        let frames = frames();
        let parents = [None, Some(0), Some(1)];
        let predictable = PosePredictable::new(&frames, &parents, &device).expect("enough frames");
        let sigma = PoseRefinementConfig::default().rotation_scale_degrees.to_radians() as f32;
        let energy = |r: &[f32]| r.iter().map(|x| x * x).sum::<f32>() / (sigma * sigma * 80.0 * 3.0);
        // Joint 1's correction a constant plus a linear function of its parent's pose.
        let mut systematic = vec![0f32; 80 * 9];
        for f in &frames[1..] {
            let slot = f.slot.unwrap();
            for axis in 0..3 {
                systematic[slot * 9 + 3 + axis] = 0.01 + 0.02 * f.normalized[axis] - 0.01 * f.normalized[7];
            }
        }
        let (explained, total) = (loss_of(systematic.clone(), &predictable, &device), energy(&systematic));
        assert!((explained - total).abs() < 1e-3 * total, "{explained} of {total}");
        // Jitter: a fixed pseudo-random sequence, on the slotted frames only.
        let mut state = 12345u32;
        let mut jitter = vec![0f32; 80 * 9];
        for x in jitter.iter_mut().skip(9) {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            *x = 0.02 * ((state >> 8) as f32 / (1u32 << 24) as f32 - 0.5);
        }
        let (explained, total) = (loss_of(jitter.clone(), &predictable, &device), energy(&jitter));
        // k / F of white noise: 7 to 10 features (joint, parent, child) of 79 frames.
        assert!(explained < 0.3 * total && explained > 0.0, "{explained} of {total}");
        // A tracker's jitter on joint 1, which stands still, and corrections that cancel it:
        // the tracked rotation holds the error (unsmoothed, a feature equal to the correction),
        // so only its average over neighbouring frames is a feature.
        let mut noisy = frames.clone();
        let mut cancel = vec![0f32; 80 * 9];
        for (k, f) in noisy.iter_mut().enumerate().skip(1) {
            for axis in 0..3 {
                let e = jitter[k * 9 + axis];
                f.normalized[3 + axis] = 0.1 + e;
                cancel[k * 9 + 3 + axis] = -e;
            }
        }
        let predictable_noisy = PosePredictable::new(&noisy, &parents, &device).expect("enough frames");
        let (explained, total) = (loss_of(cancel.clone(), &predictable_noisy, &device), energy(&cancel));
        assert!(explained < 0.3 * total, "{explained} of {total}");
        // Too few frames for the features: nothing is called predictable.
        assert!(PosePredictable::new(&frames[..12], &parents, &device).is_none());
    }
}
