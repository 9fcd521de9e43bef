//! The four-stage schedule of Sec. 3.4 and one optimisation step of each stage.
//!
//! 1. `skinning`: SkinNet with the silhouette, Laplacian, geodesic and part-wise losses.
//! 2. `albedo`: AlbedoNet alone with the rendering loss (geometry detached, shadow at 1), on
//!    the canonical frame by default (`albedo_frames`).
//! 3. `shadow`: ShadowNet alone with the rendering loss.
//! 4. `refinement`: SkinNet again with every loss; the rendering loss reaches geometry
//!    through the interpolated canonical points (`interpolate`'s position gradient).
//!
//! With pose refinement (`crate::pose_refinement`) a `poses` stage runs first: the training
//! frames' pose corrections alone, with the initial weights; stages 1 and 4 then refine the
//! corrections beside the skinning. With motion offsets an `offsets` stage runs last: their
//! network alone, SkinNet frozen (`vinecs_models::nets::MotionOffsetNet`).

use std::sync::OnceLock;

use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use vinecs::Camera;
use vinecs_models::burn;
use vinecs_models::nets::PositionalEncoding;

use crate::batch_losses::{BatchLosses, InputNoise, PosesSkinning};
use crate::batch_sampler::{BatchSampler, IterationDraws};
use crate::canonical_pixels::CanonicalPixels;
use crate::character::TrainingCharacter;
use crate::character_tensors::CharacterTensors;
use crate::config::LossTerm;
use crate::config::{AlbedoFrames, TrainConfig};
use crate::data::ViewCache;
use crate::loss_log::LossRecord;
use crate::model::{CharacterModel, Network, Skinning};
use crate::objective::Objective;
use crate::optimizer::{step_module, step_present};
use crate::pose_refinement::{TrackedMotion, mean_correction_degrees};
use crate::sampling::pose_noise;
use crate::scans::Scans;
use crate::stage::Stage;

/// What a run trains with on one device: the loss evaluation of a batch (the character's
/// tensors, the captured views, the constants of pose refinement), the frames and cameras its
/// iterations draw from, and the albedo stage's cached pixels.
pub struct Trainer<'a> {
    batch: BatchLosses<'a>,
    sampler: BatchSampler<'a>,
    /// The albedo stage's pixels of the canonical frame, computed at its first iteration.
    canonical_pixels: OnceLock<CanonicalPixels>,
}

/// Seeds the motion noise apart from the pose noise of the same iteration.
const MOTION_NOISE_STREAM: u64 = 0x6d6f_7469_6f6e;

/// Says that a step was skipped, at the 1st, 2nd, 4th, ... of a run (`skipped` so far).
pub fn warn_skipped(stage: Stage, iteration: usize, skipped: usize) {
    if skipped.is_power_of_two() {
        tracing::warn!(
            "stage {} iteration {iteration}: no loss term depends on the network (empty masks, or no covered pixels in the sampled views?); step skipped ({skipped} so far)",
            stage.name()
        );
    }
}

/// Whether a step changed the stage's network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    Stepped,
    /// Nothing the step saw depended on the network (every sampled pixel background, or
    /// empty masks): no step was taken.
    Skipped,
}

impl<'a> Trainer<'a> {
    /// The constants of training `character` on `capture`'s training frames with `cameras`
    /// (all of one size), its views read from `views`; supervised by the images (see
    /// [`Trainer::with_scans`]).
    pub fn new(
        config: &'a TrainConfig,
        device: Device,
        character: TrainingCharacter,
        capture: &vinecs_datasets::Capture,
        cameras: Vec<(usize, Camera)>,
        views: &'a ViewCache<'a>,
        encoding: &PositionalEncoding,
    ) -> Trainer<'a> {
        let frames = crate::data::frame_poses(capture, &capture.subject.train);
        let canonical = crate::data::frame_pose(capture, capture.subject.canonical_frame, capture.canonical_pose());
        let size = (cameras[0].1.width as usize, cameras[0].1.height as usize);
        Trainer {
            batch: BatchLosses::new(config, device, character, capture, &frames, size, views, encoding),
            sampler: BatchSampler::new(config, frames, canonical, cameras),
            canonical_pixels: OnceLock::new(),
        }
    }

    /// The same, supervised by `scans` of the training frames instead of the images.
    pub fn with_scans(mut self, scans: Option<Scans>) -> Trainer<'a> {
        self.batch.scans = scans;
        self
    }

    /// The same constants for other `frames` of the capture (the test frames, for test-time
    /// fitting), their poses fitted with `skinning`: each frame in the slot of its index, the
    /// canonical frame without one. The prior weighs every correction alike: which part of a
    /// correction the pose predicts is learned from many training frames, not from a few test
    /// frames.
    pub fn with_frames(
        mut self,
        capture: &vinecs_datasets::Capture,
        frames: &[u32],
        skinning: PosesSkinning,
    ) -> Trainer<'a> {
        self.sampler.frames = crate::data::frame_poses(capture, frames);
        self.batch.tracked = TrackedMotion::new(&self.sampler.frames, &self.batch.device);
        self.batch.pose_predictable = None;
        self.batch.poses_skinning = skinning;
        self
    }

    /// Trains `character` from here on: the template baked after stage 1 has new vertices,
    /// so its tensors are built again.
    pub fn replace_character(&mut self, character: TrainingCharacter, encoding: &PositionalEncoding) {
        self.batch.character = CharacterTensors::new(character, self.batch.config, encoding, &self.batch.device);
        self.canonical_pixels = OnceLock::new();
    }

    pub fn config(&self) -> &'a TrainConfig {
        self.batch.config
    }

    pub fn device(&self) -> &Device {
        &self.batch.device
    }

    /// The character and its tensors.
    pub fn character(&self) -> &CharacterTensors {
        &self.batch.character
    }

    /// The views the losses read.
    pub fn views(&self) -> &'a ViewCache<'a> {
        self.batch.views
    }

    /// The loss evaluation of a batch.
    pub fn batch_losses(&self) -> &BatchLosses<'a> {
        &self.batch
    }

    /// The frames and cameras the iterations draw from.
    pub fn sampler(&self) -> &BatchSampler<'a> {
        &self.sampler
    }

    /// The scans supervising the run, if any.
    pub fn scans(&self) -> Option<&Scans> {
        self.batch.scans.as_ref()
    }

    /// One iteration of `stage`: draws frames, views and pixels, evaluates the stage's losses,
    /// steps the stage's network and returns the loss terms with the step's gradient norm and
    /// relative update size, and whether it stepped.
    pub fn step(
        &self,
        model: &mut CharacterModel,
        optimizer: &mut ModuleOptimizer,
        stage: Stage,
        iteration: usize,
    ) -> anyhow::Result<(LossRecord, StepOutcome)> {
        let config = self.batch.config;
        let (total, mut record) = self.iteration_losses(model, stage, iteration)?;
        anyhow::ensure!(
            record.total.is_finite(),
            "stage {} iteration {iteration}: the loss is not finite ({record:?})",
            stage.name()
        );
        if !total.is_tracked() {
            // Nothing this step sees depends on the stage's network (for example every
            // sampled pixel is background, or the masks are empty): no step.
            return Ok((record, StepOutcome::Skipped));
        }
        let mut grads = total.backward();
        let schedule = stage.config(config);
        let base = match (&model.skinning, stage.trains_skinning()) {
            // Free per-vertex logits need far larger steps than a network's weights.
            (Skinning::Static(_), true) => schedule.learning_rate * config.static_learning_rate_scale,
            _ => schedule.learning_rate,
        };
        let rate = schedule.rate_at(iteration, base);
        let offsets_rate = schedule.rate_at(iteration, config.template_refinement.learning_rate);
        let poses_rate = schedule.rate_at(iteration, config.pose_refinement.learning_rate);
        let stats = match stage.network() {
            Network::Skinning => model.step_skinning(optimizer, rate, offsets_rate, poses_rate, &mut grads),
            Network::Poses => step_present(optimizer, rate, &mut model.pose_corrections, &mut grads),
            Network::Albedo => {
                let (albedo, stats) = step_module(optimizer, rate, model.albedo.clone(), &mut grads);
                model.albedo = albedo;
                stats
            }
            Network::Shadow => step_present(optimizer, rate, &mut model.shadow, &mut grads),
            Network::MotionOffsets => step_present(optimizer, rate, &mut model.motion_offsets, &mut grads),
        };
        record.gradient_norm = stats.gradient_norm;
        record.update_ratio = stats.update_ratio;
        record.pose_correction = model.pose_corrections.as_ref().map_or(0.0, mean_correction_degrees);
        Ok((record, StepOutcome::Stepped))
    }

    /// What iteration `iteration` of `stage` draws ([`BatchSampler::draws`]).
    pub fn draws(&self, stage: Stage, iteration: usize) -> IterationDraws<'_> {
        self.sampler.draws(stage, iteration)
    }

    /// The weighted total and the terms of iteration `iteration` of `stage`. The albedo stage
    /// on the canonical frame draws its pixels from [`CanonicalPixels`], computed at its first
    /// iteration from the model it sees then: its geometry and ShadowNet are frozen in that
    /// stage, so every iteration would pose, rasterise and shade the same frame again.
    pub fn iteration_losses(
        &self,
        model: &CharacterModel,
        stage: Stage,
        iteration: usize,
    ) -> anyhow::Result<(Tensor<1>, LossRecord)> {
        if stage != Stage::Albedo || self.batch.config.albedo_frames != AlbedoFrames::Canonical {
            return self.posed_losses(model, stage, iteration);
        }
        let IterationDraws { mut rng, views, .. } = self.draws(stage, iteration);
        let pixels = match self.canonical_pixels.get() {
            Some(pixels) => pixels,
            None => {
                let built = CanonicalPixels::new(&self.batch, &self.sampler, model)?;
                self.canonical_pixels.get_or_init(|| built)
            }
        };
        let l = pixels.rendering_loss(model, &views, &mut rng, self.batch.config.pixels_per_view)?;
        let mut objective = Objective::new(stage, &self.batch.device);
        objective.add(LossTerm::Rendering, l, 1.0);
        let (total, record) = objective.finish();
        Ok((total, LossRecord { iteration, ..record }))
    }

    /// [`Trainer::iteration_losses`] with the iteration's frames posed, projected and
    /// rasterised whatever the stage ([`Trainer::losses`] on its draws and input noise).
    pub fn posed_losses(
        &self,
        model: &CharacterModel,
        stage: Stage,
        iteration: usize,
    ) -> anyhow::Result<(Tensor<1>, LossRecord)> {
        let IterationDraws { mut rng, frames, views } = self.draws(stage, iteration);
        let views: Vec<&(usize, Camera)> = views.iter().map(|&i| &self.sampler.cameras[i]).collect();
        let noise = self.input_noise(model, stage, iteration, frames.len());
        let (total, record) = self.batch.losses(model, stage, &frames, &views, &mut rng, noise.as_ref())?;
        Ok((total, LossRecord { iteration, ..record }))
    }

    /// Noise of the trained network's inputs: `pose_noise` radians on SkinNet's pose in a
    /// stage that trains it; in the offsets stage `motion_offsets.pose_noise` on the offsets'
    /// pose and `motion_offsets.motion_noise` on their motion. None in the other stages or when
    /// the noise is off.
    fn input_noise(&self, model: &CharacterModel, stage: Stage, iteration: usize, frames: usize) -> Option<InputNoise> {
        let len = frames * 3 * self.batch.character.joints();
        let seed = self.batch.config.seed;
        if stage.trains_skinning() {
            let pose = pose_noise(self.batch.config.pose_noise, seed, stage.index(), iteration, len)?;
            return Some(InputNoise { pose, motion: None });
        }
        let offsets = &self.batch.config.motion_offsets;
        let scale = &model.spec.motion_offset_net.as_ref().filter(|_| stage == Stage::Offsets)?.motion_scale;
        let pose =
            pose_noise(offsets.pose_noise, seed, stage.index(), iteration, len).unwrap_or_else(|| vec![0.0; len]);
        // In units of each group's size: the noise before scaling is the noise over the scale.
        let motion = pose_noise(
            offsets.motion_noise,
            seed ^ MOTION_NOISE_STREAM,
            stage.index(),
            iteration,
            frames * scale.len(),
        )
        .map(|noise| noise.iter().zip(scale.iter().cycle()).map(|(n, s)| n / s).collect());
        Some(InputNoise { pose, motion })
    }
}
