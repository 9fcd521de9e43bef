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
//! a smaller rate. The canonical frame is never corrected: the template defines it.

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

/// The training frames' poses of `capture` with their corrections applied (host copies by slot,
/// [`PoseCorrections::to_host`]), by frame number; the canonical frame keeps its pose.
pub fn refined_poses(
    capture: &vinecs_datasets::Capture,
    rotations: &[Vec<Vec3>],
    shifts: &[Vec3],
) -> BTreeMap<u32, Pose> {
    let train = &capture.subject.train;
    train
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

/// Writes the run's `refined_motion.json` (the training frames' refined poses, in the format
/// of a capture's `motion.json`) and `pose_corrections.png` (the mean correction per joint).
pub fn write_refined_motion(
    run: &crate::run_dir::RunDir,
    capture: &vinecs_datasets::Capture,
    corrections: &PoseCorrections,
) -> anyhow::Result<()> {
    let train = &capture.subject.train;
    anyhow::ensure!(
        corrections.frames() == train.len(),
        "the pose corrections hold {} frames, the train split {}",
        corrections.frames(),
        train.len()
    );
    let (rotations, shifts) = corrections.to_host()?;
    vinecs_datasets::writer::write_motion(&run.refined_motion(), &refined_poses(capture, &rotations, &shifts))?;
    let names: Vec<&str> = capture.skeleton.joints.iter().map(|j| j.name.as_str()).collect();
    crate::figures::plot_pose_corrections(&names, &mean_correction_per_joint(&rotations), &run.pose_corrections_png())?;
    tracing::info!(
        "refined poses in {} (mean correction {:.2} deg; per joint in {})",
        run.refined_motion().display(),
        mean_correction_degrees(corrections),
        run.pose_corrections_png().display()
    );
    Ok(())
}
