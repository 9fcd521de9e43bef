//! The loss terms of Eq. 10 on one batch: the frames posed as the stage poses them, projected
//! and rasterised in the sampled views, and each term the stage optimises evaluated on them.

use std::sync::Arc;

use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;
use vinecs::Camera;
use vinecs_models::burn;
use vinecs_models::ops::{SilhouetteTargets, interpolate, lbs, rasterize, silhouette_loss};
use vinecs_models::projection::CameraTensors;

use crate::character::TrainingCharacter;
use crate::character_tensors::CharacterTensors;
use crate::config::TrainConfig;
use crate::config::{LaplacianReference, LossTerm};
use crate::data::ViewCache;
use crate::data::{FramePose, motion_tensor, normalized_poses, pose_tensors};
use crate::loss_log::LossRecord;
use crate::losses;
use crate::model::CharacterModel;
use crate::objective::Objective;
use crate::pose_refinement;
use crate::pose_refinement::{PosePredictable, TrackedMotion};
use crate::sampling::distinct;
use crate::scans::Scans;
use crate::stage::Stage;
use vinecs_models::kinematics::KinematicChain;
use vinecs_models::nets::PositionalEncoding;

/// A batch of frames posed with the skinning model.
pub(crate) struct PosedBatch {
    /// `[B, N, 3]`.
    posed: Tensor<3>,
    /// `[B, N, J]`.
    skin_weights: Tensor<3>,
    /// Normalised poses `[B, 3J]`.
    poses: Tensor<2>,
}

/// A posed batch projected and rasterised in the sampled views, with what the captures show
/// there; views are pose-major (`b * K + k`).
pub(crate) struct ViewedBatch<'a> {
    /// `[B K, N, 4]`.
    clip: Tensor<3>,
    /// `[B K, H, W, 4]`.
    raster: Tensor<4>,
    /// The `K` cameras.
    cameras: Vec<&'a Camera>,
    /// Silhouette target and image of each of the `B K` views.
    views: Vec<Arc<crate::data::ViewData>>,
}

/// A batch posed for one stage, with what its losses need besides the images.
pub(crate) struct Posing {
    /// `[B, J, 3, 4]`, corrected where the run refines the poses.
    transforms: Tensor<4>,
    /// The batch's pose corrections `[B, J, 3]` and root shifts `[B, 3]`.
    corrections: Option<(Tensor<3>, Tensor<2>)>,
    /// The normalised poses SkinNet sees `[B, 3J]` (with the stage's input noise).
    network_poses: Tensor<2>,
    /// `[B, N, 3]` where the stage poses with the motion offsets.
    motion_offsets: Option<Tensor<3>>,
    pub(crate) batch: PosedBatch,
}

/// Noise added to a trained network's inputs (not to the pose that drives LBS): its output
/// must then hold for every input near a training frame's, which keeps a network fitted on a
/// few hundred frames from memorising each.
pub struct InputNoise {
    /// `[B * 3J]`, radians, on the normalised pose.
    pub pose: Vec<f32>,
    /// `[B * (6J + 8)]` on the motion features (the offsets stage's).
    pub motion: Option<Vec<f32>>,
}

/// Near and far planes of the rasteriser's depth.
pub const NEAR: f32 = 0.05;
pub const FAR: f32 = 100.0;

/// The skinning that the `poses` stage fits the corrections with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PosesSkinning {
    /// The initial weights, which SkinNet starts from (training: nothing is learned yet).
    #[default]
    Initial,
    /// The model's own skinning, frozen (test-time fitting of a trained run).
    Model,
}

/// The loss terms of a batch, and what they need of the run on one device: the character's
/// tensors, the captured views (or the scans), and the constants of pose refinement.
pub struct BatchLosses<'a> {
    pub(crate) config: &'a TrainConfig,
    pub(crate) device: Device,
    pub(crate) character: CharacterTensors,
    pub(crate) views: &'a ViewCache<'a>,
    /// Scans of the training frames, when they supervise instead of the images.
    pub(crate) scans: Option<Scans>,
    /// The size of every training camera's image.
    pub(crate) height: usize,
    pub(crate) width: usize,
    /// The skeleton's kinematics, for poses with corrections.
    pub(crate) chain: KinematicChain,
    /// The frames' tracked motion, for the smoothness of the corrected motion.
    pub(crate) tracked: TrackedMotion,
    /// What the tracked poses predict of the corrections, for the prior.
    pub(crate) pose_predictable: Option<PosePredictable>,
    /// What the `poses` stage poses the template with.
    pub(crate) poses_skinning: PosesSkinning,
}

/// The prior's pose-predictable part, when pose refinement asks for it.
fn pose_predictable(
    config: &TrainConfig,
    capture: &vinecs_datasets::Capture,
    frames: &[FramePose],
    device: &Device,
) -> Option<PosePredictable> {
    let poses = &config.pose_refinement;
    if !poses.enabled || poses.prior_pose_predictable == 0.0 || poses.prior == 0.0 {
        return None;
    }
    let parents: Vec<Option<usize>> = capture.skeleton.joints.iter().map(|joint| joint.parent).collect();
    let predictable = PosePredictable::new(frames, &parents, device);
    if predictable.is_none() {
        tracing::warn!(
            "pose_refinement.prior_pose_predictable: {} training frames are too few to tell a tracker's errors from \
             pose-dependent ones at any joint (4 per feature); the prior weighs every correction alike",
            frames.len()
        );
    }
    predictable
}

impl<'a> BatchLosses<'a> {
    /// The losses of training `character` on `capture`'s `frames`, seen in images of `size`
    /// (width, height) read from `views`; supervised by the images until given scans.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        config: &'a TrainConfig,
        device: Device,
        character: TrainingCharacter,
        capture: &vinecs_datasets::Capture,
        frames: &[FramePose],
        (width, height): (usize, usize),
        views: &'a ViewCache<'a>,
        encoding: &PositionalEncoding,
    ) -> BatchLosses<'a> {
        BatchLosses {
            config,
            character: CharacterTensors::new(character, config, encoding, &device),
            views,
            scans: None,
            height,
            width,
            chain: KinematicChain::of_skeleton(&capture.skeleton, capture.canonical_pose(), &device),
            tracked: TrackedMotion::new(frames, &device),
            pose_predictable: pose_predictable(config, capture, frames, &device),
            poses_skinning: PosesSkinning::Initial,
            device,
        }
    }
}

impl BatchLosses<'_> {
    /// The loss terms of `stage` on `frames` seen from `views` (pixels for the rendering loss
    /// drawn from `rng`): the weighted total to differentiate and the unweighted terms.
    /// `pose_noise` (`[B * 3J]`) is added to the pose SkinNet sees, not to the one that poses
    /// the template.
    pub fn losses(
        &self,
        model: &CharacterModel,
        stage: Stage,
        frames: &[&FramePose],
        views: &[&(usize, Camera)],
        rng: &mut impl rand::Rng,
        noise: Option<&InputNoise>,
    ) -> anyhow::Result<(Tensor<1>, LossRecord)> {
        let config = self.config;
        let weights = &config.losses;
        let device = &self.device;
        let model = &model.training_only(stage.network());
        let Posing { transforms, corrections, network_poses, motion_offsets, batch } =
            self.posing(model, stage, frames, noise);
        let variant = model.spec.variant;
        let silhouette_weight = match stage.fits_poses_alone() {
            true => weights.silhouette * config.pose_refinement.fit_silhouette,
            false => weights.silhouette,
        };
        // Which of the terms of Eq. 10 this stage optimises is the stage's rule; the pose
        // and template terms below also need the model to carry what they regularise.
        let active = stage.active_terms(config, variant);
        let uses = |term: LossTerm| active.contains(&term);
        let silhouette = uses(LossTerm::Silhouette);
        let rendering = uses(LossTerm::Rendering);
        // Scan supervision and the regularisers look at no image: project and rasterise only
        // for the terms that do.
        let viewed = if silhouette || rendering { Some(self.view(&batch, frames, views)?) } else { None };

        let mut objective = Objective::new(stage, device);
        // The corrections learn from the images only (never from scans).
        let images = self.scans.is_none();
        if let (Some((rotations, shifts)), true) = (corrections, stage.refines_poses() && images) {
            let poses = &config.pose_refinement;
            if poses.prior > 0.0 {
                let mut prior = pose_refinement::prior_loss(rotations, shifts, poses);
                if let (Some(predictable), Some(c)) = (&self.pose_predictable, &model.pose_corrections) {
                    let part = pose_refinement::pose_predictable_loss(c, predictable, poses);
                    prior = prior + part * poses.prior_pose_predictable;
                }
                objective.add(LossTerm::PosePrior, prior, poses.prior);
            }
            let smoothness = model.pose_corrections.as_ref().and_then(|c| {
                pose_refinement::smoothness_loss(c, &self.tracked, poses).filter(|_| poses.smoothness > 0.0)
            });
            if let Some(l) = smoothness {
                objective.add(LossTerm::PoseSmoothness, l, poses.smoothness);
            }
        }
        if stage.fits_poses_alone() {
            if let (true, Some(viewed)) = (silhouette, &viewed) {
                let l = self.silhouette(viewed);
                objective.add(LossTerm::Silhouette, l, silhouette_weight);
            }
            return Ok(objective.finish());
        }
        if let (Stage::Offsets, Some(offsets)) = (stage, &motion_offsets) {
            if let (true, Some(viewed)) = (silhouette, &viewed) {
                objective.add(LossTerm::Silhouette, self.silhouette(viewed), weights.silhouette);
            }
            let settings = &config.motion_offsets;
            if uses(LossTerm::OffsetSmoothness) {
                let l = losses::offset_smoothness_loss(offsets.clone(), &self.character.laplacian);
                objective.add(LossTerm::OffsetSmoothness, l, settings.smoothness);
            }
            if uses(LossTerm::OffsetMagnitude) {
                let l = losses::offset_magnitude_loss(
                    offsets.clone(),
                    self.character.offset_costs.clone(),
                    settings.magnitude_scale_meters,
                );
                objective.add(LossTerm::OffsetMagnitude, l, settings.magnitude);
            }
        }
        if stage.trains_skinning() {
            if let (true, Some(scans)) = (uses(LossTerm::Scan), &self.scans) {
                let frame_ids: Vec<u32> = frames.iter().map(|f| f.frame).collect();
                let l =
                    crate::scans::scan_loss(batch.posed.clone(), &frame_ids, scans, self.character.template(), device)?;
                objective.add(LossTerm::Scan, l, weights.scan);
            }
            if let (true, Some(viewed)) = (silhouette, &viewed) {
                let l = self.silhouette(viewed);
                objective.add(LossTerm::Silhouette, l, weights.silhouette);
            }
            if uses(LossTerm::Laplacian) {
                let reference = match config.laplacian_reference {
                    LaplacianReference::Initial => Some(self.reference_deltas(frames)),
                    LaplacianReference::None => None,
                };
                // Eq. 6 regularises the weights, so it sees the template as prepared (the
                // template offsets have a smoothness term of their own) and the poses as they
                // are (a smoother mesh must not pull the corrections).
                let posed = match (&model.template_offsets, &model.pose_corrections) {
                    (None, None) => batch.posed.clone(),
                    _ => model.skin(
                        &self.character.points,
                        self.character.points.positions.clone(),
                        batch.skin_weights.clone(),
                        transforms.clone().detach(),
                        network_poses.clone(),
                        None,
                    ),
                };
                let l = losses::laplacian_loss(posed, reference, &self.character.laplacian);
                objective.add(LossTerm::Laplacian, l, weights.laplacian);
            }
            if let (true, Some(offsets)) = (weights.template_smoothness > 0.0, &model.template_offsets) {
                let n = offsets.offsets.dims()[0];
                let l =
                    losses::offset_smoothness_loss(offsets.offsets.val().reshape([1, n, 3]), &self.character.laplacian);
                objective.add(LossTerm::TemplateSmoothness, l, weights.template_smoothness);
            }
            if uses(LossTerm::Geodesic) {
                let l = losses::geodesic_loss(batch.skin_weights.clone(), self.character.geodesic_penalty.clone());
                objective.add(LossTerm::Geodesic, l, weights.geodesic);
            }
            if uses(LossTerm::WeightSmoothness) {
                let l = losses::weight_smoothness_loss(
                    batch.skin_weights.clone(),
                    self.character.points.initial.clone(),
                    &self.character.laplacian,
                );
                objective.add(LossTerm::WeightSmoothness, l, config.weight(LossTerm::WeightSmoothness));
            }
            if let (true, Some(rigid)) = (uses(LossTerm::Part), &self.character.rigid) {
                let l = losses::part_loss(batch.skin_weights.clone(), rigid);
                objective.add(LossTerm::Part, l, weights.part);
            }
        }
        if let (true, Some(viewed)) = (rendering, &viewed) {
            let l = self.rendering(model, &batch, viewed, rng)?;
            // The appearance stages optimise the rendering loss alone, at unit weight; the
            // stages that move geometry weigh it against the silhouettes.
            let weight = match stage.trains_skinning() || stage == Stage::Offsets {
                true => weights.rendering,
                false => 1.0,
            };
            objective.add(LossTerm::Rendering, l, weight);
        }
        Ok(objective.finish())
    }

    /// `frames` posed as `stage` poses them, by `model` (the stage's [`CharacterModel::training_only`]).
    pub(crate) fn posing(
        &self,
        model: &CharacterModel,
        stage: Stage,
        frames: &[&FramePose],
        noise: Option<&InputNoise>,
    ) -> Posing {
        let device = &self.device;
        let corrections = model.pose_corrections.as_ref().map(|c| c.of_batch(frames));
        let (transforms, poses) = match &corrections {
            Some((rotations, shifts)) => self.corrected_pose_tensors(frames, rotations.clone(), shifts.clone()),
            None => pose_tensors(frames, self.character.joints(), device),
        };
        let noisy_poses = match noise {
            Some(noise) => poses.clone() + Tensor::from_data(TensorData::new(noise.pose.clone(), poses.dims()), device),
            None => poses.clone(),
        };
        // The motion offsets start at exactly zero and only their own stage, the last, moves
        // them: before it they are not evaluated. Test-time fitting poses with them. In their
        // stage the noise reaches them alone, not the frozen SkinNet.
        let motion_offsets = match stage == Stage::Offsets || self.poses_skinning == PosesSkinning::Model {
            true => {
                let motion = motion_tensor(frames, device);
                let motion = match noise.and_then(|n| n.motion.clone()) {
                    Some(n) => motion.clone() + Tensor::from_data(TensorData::new(n, motion.dims()), device),
                    None => motion,
                };
                model.motion_offsets_at(&self.character.points, noisy_poses.clone(), motion)
            }
            false => None,
        };
        let network_poses = if stage == Stage::Offsets { poses.clone() } else { noisy_poses };
        let (posed, skin_weights) = match stage {
            // In training the corrections are fitted to the initial weights, which SkinNet
            // starts from; the refit poses with what stage 1 learned.
            Stage::Poses if self.poses_skinning == PosesSkinning::Initial => {
                let [n, j] = self.character.points.initial.dims();
                let weights = self.character.points.initial.clone().reshape([1, n, j]).repeat_dim(0, frames.len());
                (lbs(self.character.points.positions.clone(), weights.clone(), transforms.clone()), weights)
            }
            _ => model.pose_with_offsets(
                &self.character.points,
                transforms.clone(),
                network_poses.clone(),
                motion_offsets.clone(),
            ),
        };
        let batch = PosedBatch { posed, skin_weights, poses };
        Posing { transforms, corrections, network_poses, motion_offsets, batch }
    }

    /// The DDC silhouette loss of a viewed batch.
    fn silhouette(&self, viewed: &ViewedBatch<'_>) -> Tensor<1> {
        let targets = Arc::new(SilhouetteTargets {
            views: viewed.views.iter().map(|v| v.target.clone()).collect(),
            radius: self.config.silhouette_radius * self.height as f32,
            data_to_model_weight: self.config.silhouette_data_to_model,
            robust: self.config.silhouette_robust_pixels,
        });
        silhouette_loss(viewed.clip.clone(), viewed.raster.clone(), &self.character.topology, &targets)
    }

    /// Skinning transforms `[B, J, 3, 4]` of `frames` corrected by `rotations` `[B, J, 3]` and
    /// root `shifts` `[B, 3]` (metres), and the normalised poses `[B, 3J]` SkinNet sees: the
    /// tracked ones plus the corrections, detached (to first order; a correction must be
    /// learned from the images, not from what moves the weights).
    fn corrected_pose_tensors(
        &self,
        frames: &[&FramePose],
        rotations: Tensor<3>,
        shifts: Tensor<2>,
    ) -> (Tensor<4>, Tensor<2>) {
        let (b, j) = (frames.len(), self.character.joints());
        let device = &self.device;
        let local_rotations: Vec<f32> = frames.iter().flat_map(|f| f.local_rotations.iter().copied()).collect();
        let local_translations: Vec<f32> = frames.iter().flat_map(|f| f.local_translations.iter().copied()).collect();
        let transforms = self.chain.skinning_transforms(
            Tensor::from_data(TensorData::new(local_rotations, [b, j, 3, 3]), device),
            Tensor::from_data(TensorData::new(local_translations, [b, j, 3]), device),
            rotations.clone(),
            shifts,
        );
        let tracked = normalized_poses(frames, j, device);
        (transforms, tracked + rotations.detach().reshape([b, 3 * j]))
    }

    /// `batch` (of `frames`) projected and rasterised in `views`, with their captured data.
    pub(crate) fn view<'v>(
        &self,
        batch: &PosedBatch,
        frames: &[&FramePose],
        views: &[&'v (usize, Camera)],
    ) -> anyhow::Result<ViewedBatch<'v>> {
        let cameras: Vec<&Camera> = views.iter().map(|(_, c)| c).collect();
        let clip = CameraTensors::new(&cameras, NEAR, FAR, &self.device).clip(batch.posed.clone());
        let raster = rasterize(clip.clone(), &self.character.topology, self.height, self.width);
        let views = frames
            .iter()
            .flat_map(|f| views.iter().map(move |(c, _)| (f.frame, *c)))
            .map(|(f, c)| self.views.get(f, c))
            .collect::<Result<_, _>>()?;
        Ok(ViewedBatch { clip, raster, cameras, views })
    }

    /// Laplacian coordinates `[B, N, 3]` of the frames skinned with the initial weights.
    pub fn reference_deltas(&self, frames: &[&FramePose]) -> Tensor<3> {
        let n = self.character.template().vertex_count();
        let values: Vec<f32> = frames
            .iter()
            .flat_map(|f| {
                let posed = vinecs::lbs::linear_blend_skinning(
                    &self.character.template().positions,
                    self.character.initial_weights(),
                    &f.affines,
                );
                self.character.laplacian.apply_host(&posed).into_iter().flat_map(|d| d.to_array())
            })
            .collect();
        Tensor::from_data(TensorData::new(values, [frames.len(), n, 3]), &self.device)
    }

    /// Eq. 5 at sampled foreground pixels covered by the model: the pixels' canonical points
    /// (interpolated, so differentiable in the posed geometry) coloured by Eq. 4 against the
    /// captured colours.
    fn rendering(
        &self,
        model: &CharacterModel,
        batch: &PosedBatch,
        viewed: &ViewedBatch<'_>,
        rng: &mut impl rand::Rng,
    ) -> anyhow::Result<Tensor<1>> {
        let count = self.config.pixels_per_view;
        let pixels = self.rendered_pixels(batch, viewed, |candidates| distinct(rng, candidates, count))?;
        Ok(match pixels {
            Some(p) => losses::rendering_loss(model.colour(p.points, p.poses, p.normals, p.directions), p.captured),
            None => Tensor::zeros([1], &self.device),
        })
    }

    /// Eq. 4's inputs at the foreground pixels of each view of `viewed` that the model
    /// covers, of which `choose` picks by position in the view's ascending list (given its
    /// length); None when no view has one.
    pub(crate) fn rendered_pixels(
        &self,
        batch: &PosedBatch,
        viewed: &ViewedBatch<'_>,
        choose: impl FnMut(usize) -> Vec<usize>,
    ) -> anyhow::Result<Option<RenderedPixels>> {
        let (h, w, n) = (self.height, self.width, self.character.template().vertex_count());
        let v = viewed.views.len();
        let device = &self.device;
        let Some(sample) = self.covered_pixels(viewed, choose)? else { return Ok(None) };
        let m = sample.pixels.len();
        let canonical = self.character.points.positions.clone().reshape([1, n, 3]).repeat_dim(0, v);
        let attributes = Tensor::cat(vec![canonical, self.shading_constants(batch, viewed)?], 2);
        let image = interpolate(attributes, viewed.clip.clone(), viewed.raster.clone(), &self.character.topology)
            .reshape([v * h * w, 9]);
        let pixels = image.select(0, int_tensor(sample.pixels, device));
        let normals = pixels.clone().narrow(1, 3, 3);
        Ok(Some(RenderedPixels {
            points: pixels.clone().narrow(1, 0, 3),
            normals: normals.clone() / (normals.clone() * normals).sum_dim(1).sqrt().clamp_min(1e-6),
            directions: pixels.narrow(1, 6, 3),
            poses: batch.poses.clone().select(0, int_tensor(sample.poses, device)),
            captured: Tensor::from_data(TensorData::new(sample.colours, [m, 3]), device),
        }))
    }

    /// The pixels of each view of `viewed` that are foreground in the capture and covered by
    /// the model, of which `choose` picks by position in the view's ascending list (given its
    /// length); None when it picks none.
    fn covered_pixels(
        &self,
        viewed: &ViewedBatch<'_>,
        mut choose: impl FnMut(usize) -> Vec<usize>,
    ) -> anyhow::Result<Option<PixelSample>> {
        let (h, w) = (self.height, self.width);
        let k = viewed.cameras.len();
        // Only the triangle ids come back to the host: the whole raster is four times the data,
        // and its copy was a fifth of an appearance stage's time.
        let [_, _, _, channels] = viewed.raster.dims();
        let triangle_ids = read(viewed.raster.clone().narrow(3, channels - 1, 1))?;
        let mut sample = PixelSample { pixels: Vec::new(), poses: Vec::new(), colours: Vec::new() };
        for (view, data) in viewed.views.iter().enumerate() {
            let ids = &triangle_ids[view * h * w..][..h * w];
            let candidates: Vec<usize> = (0..h * w).filter(|&p| ids[p] > 0.0 && data.is_foreground(p)).collect();
            for i in choose(candidates.len()) {
                let p = candidates[i];
                sample.pixels.push((view * h * w + p) as i64);
                sample.poses.push((view / k) as i64);
                sample.colours.extend_from_slice(&data.rgb[p * 3..][..3]);
            }
        }
        Ok(if sample.pixels.is_empty() { None } else { Some(sample) })
    }

    /// ShadowNet's per-vertex inputs in each view of `viewed`, computed on the host from the
    /// posed vertices: the posed normal and the unit direction from the camera `[B K, N, 6]`.
    fn shading_constants(&self, batch: &PosedBatch, viewed: &ViewedBatch<'_>) -> anyhow::Result<Tensor<3>> {
        let n = self.character.template().vertex_count();
        let b = batch.poses.dims()[0];
        let posed_values = read(batch.posed.clone().detach())?;
        let mut constants = Vec::with_capacity(b * viewed.cameras.len() * n * 6);
        for pose in 0..b {
            let points: Vec<Vec3> =
                posed_values[pose * n * 3..][..n * 3].chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
            let normals = self.character.template().vertex_normals_of(&points);
            for cam in &viewed.cameras {
                let centre = cam.centre();
                for (p, normal) in points.iter().zip(&normals) {
                    constants.extend_from_slice(&normal.to_array());
                    constants.extend_from_slice(&(*p - centre).normalize_or_zero().to_array());
                }
            }
        }
        let v = b * viewed.cameras.len();
        Ok(Tensor::from_data(TensorData::new(constants, [v, n, 6]), &self.device))
    }
}

/// Pixels drawn for the rendering loss: their flat indices into the `[B K, H, W]` raster, the
/// pose of the batch each shows, and their captured colours.
struct PixelSample {
    pixels: Vec<i64>,
    poses: Vec<i64>,
    colours: Vec<f32>,
}

/// Eq. 4's inputs at `M` pixels, with what the capture shows there.
pub(crate) struct RenderedPixels {
    /// Canonical points `[M, 3]`.
    pub points: Tensor<2>,
    /// Normalised poses `[M, 3J]`.
    pub poses: Tensor<2>,
    /// Unit posed normals `[M, 3]`.
    pub normals: Tensor<2>,
    /// Directions from the camera `[M, 3]`.
    pub directions: Tensor<2>,
    /// sRGB `[M, 3]`.
    pub captured: Tensor<2>,
}

pub(crate) fn read<const D: usize>(t: Tensor<D>) -> anyhow::Result<Vec<f32>> {
    t.into_data().try_into_vec::<f32>().map_err(|e| anyhow::anyhow!("reading a tensor: {e:?}"))
}

fn int_tensor(values: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = values.len();
    Tensor::from_data(TensorData::new(values, [n]), device)
}
