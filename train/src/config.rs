//! Training configuration: one TOML (or JSON) file, every field optional, defaults below.
//! The resolved configuration is written to `RUN/config.toml`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use vinecs_models::nets::PoseConditioning;
use vinecs_models::nets::encoding::MAX_FREQUENCIES;

/// Widest and deepest network the configuration (and a run's `model.json`) may ask for: far
/// beyond any useful setting, so that a typo cannot ask for an allocation the machine cannot
/// hold (a width of 1e9 is a 76 GB weight matrix).
pub const MAX_HIDDEN: usize = 4096;
pub const MAX_DEPTH: usize = 32;
/// Largest rank of the motion offsets' basis form (`motion_offsets.basis_rank`).
pub const MAX_BASIS_RANK: usize = 1024;

/// A loss term of Eq. 10 (and the scan term of `--supervision scans`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossTerm {
    Silhouette,
    Scan,
    Rendering,
    Laplacian,
    Geodesic,
    Part,
    /// Smoothness of the template offsets (`crate::template_refinement`).
    TemplateSmoothness,
    /// Prior of the pose corrections towards the tracked poses (`crate::pose_refinement`).
    PosePrior,
    /// Smoothness of the corrected motion (`crate::pose_refinement`).
    PoseSmoothness,
    /// Smoothness of the learned change of the weights over the template.
    WeightSmoothness,
    /// Smoothness of the motion offsets over the template (`crate::losses::offset_smoothness_loss`).
    OffsetSmoothness,
    /// Size of the motion offsets, far larger on skin (`crate::losses::offset_magnitude_loss`).
    OffsetMagnitude,
}

impl LossTerm {
    /// Every term, in the order of `losses.csv`'s columns: adding a term means adding it
    /// here, to [`LossTerm::name`], to [`TrainConfig::weight`] and its loss function.
    pub const ALL: [LossTerm; 12] = [
        LossTerm::Silhouette,
        LossTerm::Scan,
        LossTerm::Rendering,
        LossTerm::Laplacian,
        LossTerm::Geodesic,
        LossTerm::Part,
        LossTerm::TemplateSmoothness,
        LossTerm::PosePrior,
        LossTerm::PoseSmoothness,
        LossTerm::WeightSmoothness,
        LossTerm::OffsetSmoothness,
        LossTerm::OffsetMagnitude,
    ];

    /// The term's column in `losses.csv` and its key in `train_summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            LossTerm::Silhouette => "silhouette",
            LossTerm::Scan => "scan",
            LossTerm::Rendering => "rendering",
            LossTerm::Laplacian => "laplacian",
            LossTerm::Geodesic => "geodesic",
            LossTerm::Part => "part",
            LossTerm::TemplateSmoothness => "template_smoothness",
            LossTerm::PosePrior => "pose_prior",
            LossTerm::PoseSmoothness => "pose_smoothness",
            LossTerm::WeightSmoothness => "weight_smoothness",
            LossTerm::OffsetSmoothness => "offset_smoothness",
            LossTerm::OffsetMagnitude => "offset_magnitude",
        }
    }

    /// The term's place in [`LossTerm::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One optimisation stage of Sec. 3.4.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StageConfig {
    pub iterations: usize,
    /// Adam learning rate at the stage's first iteration.
    pub learning_rate: f64,
    /// The last iteration's rate as a fraction of the first; the rate decays geometrically
    /// in between (1 keeps it constant). Steps drawn from a few frames and views are noisy,
    /// and a decaying rate lets them settle.
    pub decay: f64,
}

impl Default for StageConfig {
    fn default() -> Self {
        StageConfig { iterations: 200, learning_rate: 1e-3, decay: 1.0 }
    }
}

impl StageConfig {
    pub fn new(iterations: usize, learning_rate: f64) -> StageConfig {
        StageConfig { iterations, learning_rate, decay: 1.0 }
    }

    /// The rate at `iteration` for a stage whose first rate is `base`.
    pub fn rate_at(&self, iteration: usize, base: f64) -> f64 {
        let progress = if self.iterations > 1 { iteration as f64 / (self.iterations - 1) as f64 } else { 0.0 };
        base * self.decay.powf(progress.min(1.0))
    }
}

/// Weights of the loss terms (Eq. 10); a term with weight 0 is not computed.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LossWeights {
    pub silhouette: f32,
    /// Scan supervision (used instead of the silhouette with `supervision = "scans"`). Dense
    /// 3D targets need the image-era regularisers far less: 10 against their weight of 1 was
    /// tuned on two generated DQS captures (README, Results).
    pub scan: f32,
    pub rendering: f32,
    pub laplacian: f32,
    pub geodesic: f32,
    pub part: f32,
    /// Smoothness of the template offsets (`template_refinement`).
    pub template_smoothness: f32,
    /// Smoothness of the learned change of the weights over the template
    /// (`losses::weight_smoothness_loss`).
    pub weight_smoothness: f32,
    /// The same under scan supervision, where dense 3D targets fix what the images leave open
    /// (0: at the images' 100 it held scan-supervised weights 16-20% above what the scans
    /// support, README, Blender captures);
    /// none: `weight_smoothness` (runs of builds before the field).
    pub scan_weight_smoothness: Option<f32>,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            silhouette: 1.0,
            scan: 10.0,
            rendering: 5.0,
            laplacian: 1.0,
            geodesic: 0.01,
            part: 1.0,
            template_smoothness: 1.0,
            weight_smoothness: 100.0,
            scan_weight_smoothness: Some(0.0),
        }
    }
}

impl TrainConfig {
    /// The field of `config.toml` that [`TrainConfig::weight`] reads for `term`.
    pub fn weight_field(&self, term: LossTerm) -> String {
        match (term, self.supervision, self.losses.scan_weight_smoothness) {
            (LossTerm::WeightSmoothness, Supervision::Scans, Some(_)) => "losses.scan_weight_smoothness".to_string(),
            (LossTerm::PosePrior, ..) => "pose_refinement.prior".to_string(),
            (LossTerm::PoseSmoothness, ..) => "pose_refinement.smoothness".to_string(),
            (LossTerm::OffsetSmoothness, ..) => "motion_offsets.smoothness".to_string(),
            (LossTerm::OffsetMagnitude, ..) => "motion_offsets.magnitude".to_string(),
            _ => format!("losses.{}", term.name()),
        }
    }

    /// The weight of one loss term: `[losses]` for the terms of Eq. 10, `[pose_refinement]`
    /// for the pose terms.
    pub fn weight(&self, term: LossTerm) -> f32 {
        let w = &self.losses;
        match term {
            LossTerm::Silhouette => w.silhouette,
            LossTerm::Scan => w.scan,
            LossTerm::Rendering => w.rendering,
            LossTerm::Laplacian => w.laplacian,
            LossTerm::Geodesic => w.geodesic,
            LossTerm::Part => w.part,
            LossTerm::TemplateSmoothness => w.template_smoothness,
            LossTerm::WeightSmoothness => match (self.supervision, w.scan_weight_smoothness) {
                (Supervision::Scans, Some(scans)) => scans,
                _ => w.weight_smoothness,
            },
            LossTerm::PosePrior => self.pose_refinement.prior,
            LossTerm::PoseSmoothness => self.pose_refinement.smoothness,
            LossTerm::OffsetSmoothness => self.motion_offsets.smoothness,
            LossTerm::OffsetMagnitude => self.motion_offsets.magnitude,
        }
    }
}

/// What supervises the skinning.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Supervision {
    /// Silhouettes and colours of the images (the paper's method).
    Images,
    /// Ground-truth surfaces of the training frames (the upper bound; no appearance stages).
    Scans,
}

/// What the Laplacian term (Eq. 6) measures the posed mesh against.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LaplacianReference {
    /// Plain smoothness of the posed mesh, as in the paper.
    None,
    /// The same pose skinned with the initial weights (keeps their local detail, but also
    /// pulls the weights back towards them).
    Initial,
}

/// When stage 1 learns template offsets beside the skinning (`crate::template_refinement`).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TemplateRefinementMode {
    /// When the template was reconstructed from the images (the capture has no template).
    Auto,
    /// Always, a capture's own template too.
    On,
    Off,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TemplateRefinementConfig {
    pub mode: TemplateRefinementMode,
    /// Adam's step (metres) for the offsets at the start of stage 1; it decays with stage 1's
    /// schedule.
    pub learning_rate: f64,
}

impl Default for TemplateRefinementConfig {
    fn default() -> Self {
        TemplateRefinementConfig { mode: TemplateRefinementMode::Auto, learning_rate: 2e-4 }
    }
}

/// Per-frame pose refinement (`crate::pose_refinement`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PoseRefinementConfig {
    /// Learn a correction of every training frame's tracked pose.
    pub enabled: bool,
    /// The `poses` stage before stage 1: the corrections alone, with the initial weights.
    /// Its learning rate is Adam's step in radians (and in tenths of a metre at the root).
    pub fit: StageConfig,
    /// Training frames per iteration of the `poses` stage.
    pub fit_frames_per_iteration: usize,
    /// Weight of the silhouette term in the `poses` stage, relative to `losses.silhouette`:
    /// the initial weights are wrong, and poses fitted to them absorb their errors.
    pub fit_silhouette: f32,
    /// The `refit` stage after stage 1: the corrections alone again, fitted with the skinning
    /// stage 1 learned (0 iterations: none). Poses fitted to the initial weights move towards
    /// what those weights explain; refitted to better weights, they move back.
    pub refit: StageConfig,
    /// Adam's step for the corrections at the start of the skinning stages (stage 1 and 4);
    /// it decays with each stage's schedule.
    pub learning_rate: f64,
    /// Weight of the prior towards the tracked pose.
    pub prior: f32,
    /// How much more the prior weighs the part of the corrections that the tracked pose
    /// predicts (`crate::pose_refinement::PosePredictable`): a tracker's errors do not repeat
    /// with the pose, while poses that explain the weights' errors do.
    pub prior_pose_predictable: f32,
    /// Weight of the smoothness of the corrected motion over consecutive frames.
    pub smoothness: f32,
    /// The rotation error, degrees per joint, that costs one unit of the prior.
    pub rotation_scale_degrees: f64,
    /// The root translation error, metres, that costs one unit of the prior.
    pub translation_scale_meters: f64,
}

impl Default for PoseRefinementConfig {
    fn default() -> Self {
        PoseRefinementConfig {
            enabled: false,
            fit: StageConfig { iterations: 800, learning_rate: 1e-2, decay: 0.1 },
            refit: StageConfig { iterations: 400, learning_rate: 3e-3, decay: 0.1 },
            fit_frames_per_iteration: 8,
            fit_silhouette: 1.0,
            learning_rate: 5e-4,
            prior: 0.05,
            prior_pose_predictable: 10.0,
            smoothness: 10.0,
            rotation_scale_degrees: 3.0,
            translation_scale_meters: 0.01,
        }
    }
}

/// Motion-dependent offsets of loose garments (`vinecs_models::nets::MotionOffsetNet`),
/// learned in their own stage after the skinning's.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MotionOffsetsConfig {
    /// Learn offsets that follow the motion of the last three frames.
    pub enabled: bool,
    /// The `offsets` stage after stage 4: the offsets alone, the skinning frozen, from the
    /// silhouette and rendering losses of the training frames.
    pub fit: StageConfig,
    pub net: NetworkConfig,
    /// Output scale of the network, metres.
    pub scale: f32,
    /// Weight of the offsets' smoothness over the template.
    pub smoothness: f32,
    /// Weight of the offsets' size (`magnitude_scale_meters` costs one unit).
    pub magnitude: f32,
    /// The offset, metres, that costs one unit of the size term.
    pub magnitude_scale_meters: f32,
    /// How many times more an offset costs on vertices labelled `skin` (skin does not swing).
    pub skin: f32,
    /// Standard deviation (radians) of Gaussian noise on the offsets' pose input in their
    /// stage, as `pose_noise` for SkinNet.
    pub pose_noise: f64,
    /// Standard deviation of Gaussian noise on the offsets' motion input in their stage, in
    /// units of each group's root mean square over the training frames.
    pub motion_noise: f64,
    /// Whether the offsets see the normalised pose besides the motion.
    pub pose_input: bool,
    /// Whether a still motion has no offsets (the skinning alone explains a still frame).
    pub zero_when_still: bool,
    /// Where the offsets apply: `canonical` (before skinning) or `posed` (after it, in the
    /// root's frame).
    pub space: vinecs_models::nets::OffsetSpace,
    /// 0: one MLP of point and frame at every point; K > 0: K basis offsets per point times
    /// coefficients of the frame (`vinecs_models::nets::motion_offset_net`), cheaper per frame.
    pub basis_rank: usize,
}

impl Default for MotionOffsetsConfig {
    fn default() -> Self {
        MotionOffsetsConfig {
            enabled: false,
            fit: StageConfig { iterations: 300, learning_rate: 1e-3, decay: 0.1 },
            net: NetworkConfig { hidden: 128, depth: 4, frequencies: 6 },
            scale: 0.1,
            smoothness: 100.0,
            magnitude: 0.1,
            magnitude_scale_meters: 0.05,
            skin: 1e4,
            pose_noise: 0.3,
            motion_noise: 0.5,
            pose_input: true,
            zero_when_still: true,
            space: vinecs_models::nets::OffsetSpace::Canonical,
            // As accurate as the per-point form on the skirt and a fraction of its cost per
            // frame (README, motion offsets).
            basis_rank: 16,
        }
    }
}

/// The frames the albedo stage fits AlbedoNet on.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AlbedoFrames {
    /// The canonical frame alone: any weights pose the template exactly there, so AlbedoNet
    /// learns the template's own colours, and the refinement's rendering loss then measures
    /// vertices that slide in the other frames instead of a texture fitted to where they slid.
    Canonical,
    /// The training frames, posed with the skinning stage's weights.
    Training,
}

/// Width, depth and positional-encoding frequencies of one network.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub hidden: usize,
    pub depth: usize,
    pub frequencies: usize,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Seeds network initialisation and the choice of frames, views and pixels.
    pub seed: u64,
    /// What supervises the skinning: the images, or scans of the training frames.
    pub supervision: Supervision,
    /// Template vertex count N of the prepared character.
    pub vertices: usize,
    /// Training frames (poses) per iteration.
    pub frames_per_iteration: usize,
    /// Camera views per frame and iteration.
    pub views_per_iteration: usize,
    /// Pixels per view sampled for the rendering loss.
    pub pixels_per_view: usize,
    /// Write a checkpoint every this many iterations.
    pub checkpoint_every: usize,
    /// Search radius of the silhouette loss's data-to-model term, as a fraction of the image
    /// height.
    pub silhouette_radius: f32,
    /// `lambda_d2m` of the silhouette loss.
    pub silhouette_data_to_model: f32,
    /// Huber threshold of the silhouette loss's residuals, pixels: beyond it a residual pulls
    /// with a constant force (a segmenter's gross errors), 0 keeps them squared.
    pub silhouette_robust_pixels: f32,
    /// Stage 1: SkinNet without the rendering loss.
    pub skinning: StageConfig,
    /// Stage 1 under scan supervision: dense 3D targets take larger and more steps than
    /// silhouettes (tuned on a generated capture like the other stages).
    pub scan_skinning: StageConfig,
    /// Stage 2: AlbedoNet alone (rendering loss).
    pub albedo: StageConfig,
    /// Stage 3: ShadowNet alone (rendering loss).
    pub shadow: StageConfig,
    /// Stage 4: SkinNet refined with every loss.
    pub refinement: StageConfig,
    pub losses: LossWeights,
    /// What the Laplacian term compares the posed mesh with.
    pub laplacian_reference: LaplacianReference,
    pub albedo_frames: AlbedoFrames,
    pub skin_net: NetworkConfig,
    /// How the pose reaches SkinNet's points (README, Results).
    pub pose_conditioning: PoseConditioning,
    /// Standard deviation (radians) of Gaussian noise added to the normalised pose SkinNet sees
    /// in the stages that train it (not to the pose that drives LBS): its weights must then hold
    /// for every pose near a training pose, which keeps a network fitted on a few hundred poses
    /// from learning corrections that do not carry over to novel ones (README, Results).
    pub pose_noise: f64,
    pub albedo_net: NetworkConfig,
    pub shadow_net: NetworkConfig,
    /// The `static` ablation's per-vertex logits step at this multiple of each skinning
    /// stage's learning rate: free logits need far larger steps than a network's weights
    /// (tuned on a generated capture like the networks' rates).
    pub static_learning_rate_scale: f64,
    /// Output scale (metres) of the `displacement` ablation's network.
    pub displacement_scale: f32,
    /// Per-vertex corrections of a reconstructed template learned in stage 1.
    pub template_refinement: TemplateRefinementConfig,
    /// Per-frame corrections of the tracked poses.
    pub pose_refinement: PoseRefinementConfig,
    /// Offsets of loose garments that follow the motion.
    pub motion_offsets: MotionOffsetsConfig,
    /// A joint that turns less than this (degrees) against its parent over the training
    /// frames shares its parent's learned correction (`crate::still_joints`): the images cannot
    /// tell their weights apart, so they keep the initial weights' split. 0 turns it off.
    pub still_joint_degrees: f32,
    /// Learn weights on the skeleton's skinning joints only (`vinecs::skinning_joints`: not on
    /// the inner members of one-axis chains), besides any joint the initial weights use. Off
    /// by default: measured worse on a real Skeletool rig (README, production skeletons).
    pub skinning_joints_only: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            supervision: Supervision::Images,
            vertices: 5000,
            frames_per_iteration: 2,
            views_per_iteration: 4,
            pixels_per_view: 1024,
            checkpoint_every: 50,
            silhouette_radius: 0.05,
            silhouette_data_to_model: 1.0,
            silhouette_robust_pixels: 0.0,
            skinning: StageConfig { iterations: 600, learning_rate: 1e-3, decay: 0.05 },
            scan_skinning: StageConfig { iterations: 3000, learning_rate: 1e-2, decay: 0.05 },
            albedo: StageConfig { iterations: 300, learning_rate: 6e-3, decay: 0.1 },
            shadow: StageConfig::new(50, 1e-3),
            refinement: StageConfig { iterations: 300, learning_rate: 1e-3, decay: 0.1 },
            losses: LossWeights::default(),
            laplacian_reference: LaplacianReference::None,
            albedo_frames: AlbedoFrames::Canonical,
            skin_net: NetworkConfig { hidden: 128, depth: 4, frequencies: 6 },
            pose_conditioning: PoseConditioning::Local,
            pose_noise: 0.3,
            albedo_net: NetworkConfig { hidden: 128, depth: 4, frequencies: 8 },
            shadow_net: NetworkConfig { hidden: 64, depth: 3, frequencies: 4 },
            // The logits' steps were tuned at 2e-2 (20 x the skinning stages' 1e-3).
            static_learning_rate_scale: 20.0,
            displacement_scale: 0.05,
            template_refinement: TemplateRefinementConfig::default(),
            pose_refinement: PoseRefinementConfig::default(),
            motion_offsets: MotionOffsetsConfig::default(),
            still_joint_degrees: 10.0,
            skinning_joints_only: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl TrainConfig {
    /// Reads a `.toml` or `.json` file; fields left out keep their defaults, unknown fields
    /// are errors (a misspelt field must not silently fall back to its default).
    pub fn read(path: &Path) -> Result<TrainConfig, ConfigError> {
        TrainConfig::read_over(path, TrainConfig::default())
    }

    /// A run's resolved `RUN/config.toml`, which holds every field of the build that wrote it.
    /// A field added since takes the value older builds trained with, not today's default, so
    /// that a resumed run goes on as it started.
    pub fn read_resolved(path: &Path) -> Result<TrainConfig, ConfigError> {
        let before_pose_fields = TrainConfig {
            pose_conditioning: PoseConditioning::Global,
            pose_noise: 0.0,
            template_refinement: TemplateRefinementConfig {
                mode: TemplateRefinementMode::Off,
                ..TemplateRefinementConfig::default()
            },
            // Runs refined before the pose-predictable prior existed keep the uniform one, and
            // those from before the refit stage have none.
            pose_refinement: PoseRefinementConfig {
                enabled: false,
                prior_pose_predictable: 0.0,
                refit: StageConfig { iterations: 0, ..PoseRefinementConfig::default().refit },
                ..PoseRefinementConfig::default()
            },
            // Runs from before production skeletons were handled learned every joint apart.
            still_joint_degrees: 0.0,
            // Runs from before the robust silhouette loss squared every residual.
            silhouette_robust_pixels: 0.0,
            // Runs from before the weight smoothness had none; those from before its scan
            // weight used the same one under scans.
            losses: LossWeights { weight_smoothness: 0.0, scan_weight_smoothness: None, ..LossWeights::default() },
            // Runs from before the basis form learned the per-point one.
            motion_offsets: MotionOffsetsConfig { basis_rank: 0, ..MotionOffsetsConfig::default() },
            ..TrainConfig::default()
        };
        TrainConfig::read_over(path, before_pose_fields)
    }

    /// `path`'s fields over `base`, validated.
    fn read_over(path: &Path, base: TrainConfig) -> Result<TrainConfig, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: name.clone(), source })?;
        let text = vinecs_datasets::error::without_byte_order_mark(&text);
        let invalid = |message: String| ConfigError::Invalid { path: name.clone(), message };
        let given: serde_json::Value = if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(text).map_err(|e| invalid(e.to_string()))?
        } else {
            toml::from_str(text).map_err(|e| invalid(e.to_string()))?
        };
        let config = TrainConfig::overlay(base, given).map_err(invalid)?;
        config.validate().map_err(invalid)?;
        Ok(config)
    }

    /// `base` with every field that `given` sets replaced, at any depth: a `[skinning]` table
    /// that sets only `learning_rate` keeps the base's skinning iteration count. Unknown fields
    /// are errors naming their path.
    fn overlay(base: TrainConfig, given: serde_json::Value) -> Result<TrainConfig, String> {
        fn overlay_value(base: &mut serde_json::Value, given: serde_json::Value) {
            match (base, given) {
                (serde_json::Value::Object(base), serde_json::Value::Object(given)) => {
                    for (key, value) in given {
                        overlay_value(base.entry(key).or_insert(serde_json::Value::Null), value);
                    }
                }
                (base, given) => *base = given,
            }
        }
        let mut merged = serde_json::to_value(base).expect("the configuration serialises");
        overlay_value(&mut merged, given);
        serde_path_to_error::deserialize(merged).map_err(|e| format!("field `{}`: {}", e.path(), e.inner()))
    }

    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("frames_per_iteration", self.frames_per_iteration),
            ("views_per_iteration", self.views_per_iteration),
            ("pixels_per_view", self.pixels_per_view),
            ("checkpoint_every", self.checkpoint_every),
            ("skin_net.hidden", self.skin_net.hidden),
            ("skin_net.depth", self.skin_net.depth),
            ("albedo_net.hidden", self.albedo_net.hidden),
            ("albedo_net.depth", self.albedo_net.depth),
            ("shadow_net.hidden", self.shadow_net.hidden),
            ("shadow_net.depth", self.shadow_net.depth),
            ("motion_offsets.net.hidden", self.motion_offsets.net.hidden),
            ("motion_offsets.net.depth", self.motion_offsets.net.depth),
        ];
        for (field, value) in positive {
            if value == 0 {
                return Err(format!("field `{field}` must be at least 1"));
            }
        }
        // Upper bounds far beyond any useful setting (see `MAX_HIDDEN`).
        let bounded = [
            ("vertices", self.vertices, 1_000_000),
            ("frames_per_iteration", self.frames_per_iteration, 64),
            ("views_per_iteration", self.views_per_iteration, 64),
            ("pixels_per_view", self.pixels_per_view, 1 << 20),
            ("skin_net.hidden", self.skin_net.hidden, MAX_HIDDEN),
            ("skin_net.depth", self.skin_net.depth, MAX_DEPTH),
            ("skin_net.frequencies", self.skin_net.frequencies, MAX_FREQUENCIES),
            ("albedo_net.hidden", self.albedo_net.hidden, MAX_HIDDEN),
            ("albedo_net.depth", self.albedo_net.depth, MAX_DEPTH),
            ("albedo_net.frequencies", self.albedo_net.frequencies, MAX_FREQUENCIES),
            ("shadow_net.hidden", self.shadow_net.hidden, MAX_HIDDEN),
            ("shadow_net.depth", self.shadow_net.depth, MAX_DEPTH),
            ("shadow_net.frequencies", self.shadow_net.frequencies, MAX_FREQUENCIES),
            ("skinning.iterations", self.skinning.iterations, 1_000_000),
            ("scan_skinning.iterations", self.scan_skinning.iterations, 1_000_000),
            ("albedo.iterations", self.albedo.iterations, 1_000_000),
            ("shadow.iterations", self.shadow.iterations, 1_000_000),
            ("refinement.iterations", self.refinement.iterations, 1_000_000),
            ("motion_offsets.fit.iterations", self.motion_offsets.fit.iterations, 1_000_000),
            ("motion_offsets.net.hidden", self.motion_offsets.net.hidden, MAX_HIDDEN),
            ("motion_offsets.net.depth", self.motion_offsets.net.depth, MAX_DEPTH),
            ("motion_offsets.net.frequencies", self.motion_offsets.net.frequencies, MAX_FREQUENCIES),
            ("motion_offsets.basis_rank", self.motion_offsets.basis_rank, MAX_BASIS_RANK),
        ];
        for (field, value, limit) in bounded {
            if value > limit {
                return Err(format!("field `{field}` is {value}, more than the {limit} this program accepts"));
            }
        }
        for (field, rate) in [
            ("skinning.learning_rate", self.skinning.learning_rate),
            ("scan_skinning.learning_rate", self.scan_skinning.learning_rate),
            ("albedo.learning_rate", self.albedo.learning_rate),
            ("shadow.learning_rate", self.shadow.learning_rate),
            ("refinement.learning_rate", self.refinement.learning_rate),
            ("template_refinement.learning_rate", self.template_refinement.learning_rate),
            ("pose_refinement.fit.learning_rate", self.pose_refinement.fit.learning_rate),
            ("pose_refinement.refit.learning_rate", self.pose_refinement.refit.learning_rate),
            ("pose_refinement.learning_rate", self.pose_refinement.learning_rate),
            ("motion_offsets.fit.learning_rate", self.motion_offsets.fit.learning_rate),
        ] {
            // Adam's steps are in the parameters' units (network weights, metres, radians):
            // beyond 1 every step throws the parameters across their whole range.
            if !(rate > 0.0 && rate <= 1.0) {
                return Err(format!("field `{field}` must be in (0, 1] (Adam's step), got {rate}"));
            }
        }
        let scale = self.static_learning_rate_scale;
        if !(scale > 0.0 && scale <= 1e4) {
            return Err(format!("field `static_learning_rate_scale` must be in (0, 10000], got {scale}"));
        }
        for (field, stage) in [
            ("skinning", &self.skinning),
            ("scan_skinning", &self.scan_skinning),
            ("albedo", &self.albedo),
            ("shadow", &self.shadow),
            ("refinement", &self.refinement),
            ("motion_offsets.fit", &self.motion_offsets.fit),
        ] {
            if !(stage.decay > 0.0 && stage.decay <= 1.0) {
                return Err(format!("field `{field}.decay` must be in (0, 1], got {}", stage.decay));
            }
        }
        for term in LossTerm::ALL {
            // Losses are in natural units of order one; a weight past 1e6 overflows them.
            let value = self.weight(term);
            if !(0.0..=1e6).contains(&value) {
                return Err(format!("field `{}` must be a number in [0, 1e6], got {value}", self.weight_field(term)));
            }
        }
        if let Some(value) = self.losses.scan_weight_smoothness.filter(|v| !(0.0..=1e6).contains(v)) {
            return Err(format!("field `losses.scan_weight_smoothness` must be a number in [0, 1e6], got {value}"));
        }
        let poses = &self.pose_refinement;
        if !(1..=64).contains(&poses.fit_frames_per_iteration) {
            return Err(format!(
                "field `pose_refinement.fit_frames_per_iteration` must be in [1, 64], got {}",
                poses.fit_frames_per_iteration
            ));
        }
        for (field, stage) in [("fit", &poses.fit), ("refit", &poses.refit)] {
            if stage.iterations > 1_000_000 {
                return Err(format!(
                    "field `pose_refinement.{field}.iterations` is {}, more than the 1000000 this program accepts",
                    stage.iterations
                ));
            }
            if !(stage.decay > 0.0 && stage.decay <= 1.0) {
                return Err(format!("field `pose_refinement.{field}.decay` must be in (0, 1], got {}", stage.decay));
            }
        }
        for (field, value, limit, unit) in [
            ("pose_refinement.rotation_scale_degrees", poses.rotation_scale_degrees, 180.0, "degrees"),
            ("pose_refinement.translation_scale_meters", poses.translation_scale_meters, 10.0, "metres"),
        ] {
            if !(value > 0.0 && value <= limit) {
                return Err(format!("field `{field}` must be in (0, {limit}] {unit}, got {value}"));
            }
        }
        for (field, value) in [
            ("pose_refinement.prior_pose_predictable", poses.prior_pose_predictable),
            ("pose_refinement.fit_silhouette", poses.fit_silhouette),
        ] {
            // Weights, like the loss weights: beyond 1e6 they overflow the objective.
            if !(0.0..=1e6).contains(&value) {
                return Err(format!("field `{field}` must be a number in [0, 1e6], got {value}"));
            }
        }
        if !(self.still_joint_degrees >= 0.0 && self.still_joint_degrees <= 180.0) {
            return Err(format!("field `still_joint_degrees` must be in [0, 180], got {}", self.still_joint_degrees));
        }
        if !(self.pose_noise >= 0.0 && self.pose_noise <= std::f64::consts::PI) {
            return Err(format!("field `pose_noise` must be in [0, pi] radians, got {}", self.pose_noise));
        }
        if !(self.silhouette_radius > 0.0 && self.silhouette_radius <= 1.0) {
            return Err(format!("field `silhouette_radius` must be in (0, 1], got {}", self.silhouette_radius));
        }
        if !(0.0..=1e6).contains(&self.silhouette_data_to_model) {
            return Err(format!(
                "field `silhouette_data_to_model` must be a number in [0, 1e6], got {}",
                self.silhouette_data_to_model
            ));
        }
        if !(self.silhouette_robust_pixels >= 0.0 && self.silhouette_robust_pixels <= 1000.0) {
            return Err(format!(
                "field `silhouette_robust_pixels` must be in [0, 1000] pixels, got {}",
                self.silhouette_robust_pixels
            ));
        }
        if !(self.displacement_scale > 0.0 && self.displacement_scale <= 10.0) {
            return Err(format!(
                "field `displacement_scale` must be in (0, 10] metres, got {}",
                self.displacement_scale
            ));
        }
        let offsets = &self.motion_offsets;
        for (field, value) in [
            ("motion_offsets.scale", offsets.scale),
            ("motion_offsets.magnitude_scale_meters", offsets.magnitude_scale_meters),
        ] {
            if !(value > 0.0 && value <= 10.0) {
                return Err(format!("field `{field}` must be in (0, 10] metres, got {value}"));
            }
        }
        for (field, value) in
            [("motion_offsets.pose_noise", offsets.pose_noise), ("motion_offsets.motion_noise", offsets.motion_noise)]
        {
            if !(0.0..=10.0).contains(&value) {
                return Err(format!("field `{field}` must be in [0, 10], got {value}"));
            }
        }
        if !(0.0..=1e6).contains(&offsets.skin) {
            return Err(format!("field `motion_offsets.skin` must be a number in [0, 1e6], got {}", offsets.skin));
        }
        if self.vertices < 100 {
            return Err(format!("field `vertices` must be at least 100, got {}", self.vertices));
        }
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("the configuration serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every numeric setting under `table` as (dotted key, value), as a user writes it in TOML.
    fn numeric_keys(table: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
        for (key, value) in table {
            let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
            match value {
                toml::Value::Table(inner) => numeric_keys(inner, &path, out),
                toml::Value::Integer(_) | toml::Value::Float(_) => out.push((path, value.clone())),
                _ => {}
            }
        }
    }

    fn set_key(table: &mut toml::Table, path: &str, value: toml::Value) {
        match path.split_once('.') {
            None => {
                table.insert(path.to_string(), value);
            }
            Some((head, rest)) => set_key(table[head].as_table_mut().expect("a table"), rest, value),
        }
    }

    #[test]
    fn every_refused_setting_is_named_by_its_own_key() {
        // `validate` spells the keys by hand; a key renamed in serde but not there would send
        // the user looking for a field that does not exist. So: set each numeric key to values
        // no setting accepts and check that a refusal names exactly that key.
        let defaults: toml::Table = toml::from_str(&TrainConfig::default().to_toml()).unwrap();
        let mut keys = Vec::new();
        numeric_keys(&defaults, "", &mut keys);
        let mut refused = Vec::new();
        for (path, default) in &keys {
            let bad: Vec<toml::Value> = match default {
                toml::Value::Integer(_) => vec![0.into(), 10_000_000_000i64.into()],
                _ => vec![(-1.0).into(), 0.0.into(), 1e30.into(), f64::NAN.into()],
            };
            for value in bad {
                let mut table = defaults.clone();
                set_key(&mut table, path, value.clone());
                // Values serde itself refuses (out of an integer's range) are named by serde.
                let Ok(config) = table.try_into::<TrainConfig>() else { continue };
                if let Err(message) = config.validate() {
                    assert!(message.contains(&format!("`{path}`")), "{path} = {value} was refused as: {message}");
                    refused.push(path.clone());
                }
            }
        }
        refused.dedup();
        // The checks must have fired for settings that validate guards, or this test checks nothing.
        for path in
            ["frames_per_iteration", "skinning.learning_rate", "losses.weight_smoothness", "pose_refinement.fit.decay"]
        {
            assert!(refused.iter().any(|p| p == path), "{path} was never refused; refused: {refused:?}");
        }
    }

    #[test]
    fn the_shipped_skinning_rate_is_the_one_skin_net_is_tested_at() {
        // models/tests/skin_net.rs shows SkinNet learning at this rate (`SHIPPED_SKINNING_RATE`):
        // change it there too.
        assert_eq!(TrainConfig::default().skinning.learning_rate, 1e-3);
    }

    /// Every numeric field, set far out of range: where `validate` refuses it, the message
    /// names that very field as the file spells it (the names in `validate` are written by
    /// hand, so this is what keeps them serde's).
    #[test]
    fn every_field_validate_names_is_a_real_key() {
        fn numeric_leaves(value: &serde_json::Value, path: String, out: &mut Vec<String>) {
            match value {
                serde_json::Value::Object(map) => {
                    for (key, value) in map {
                        let child = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
                        numeric_leaves(value, child, out);
                    }
                }
                serde_json::Value::Number(_) => out.push(path),
                _ => {}
            }
        }
        let default = serde_json::to_value(TrainConfig::default()).unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(&default, String::new(), &mut leaves);
        let mut refused = 0;
        for path in &leaves {
            let mut takes_floats = false;
            let mut refused_here = false;
            for bad in [-1e30, 1e30] {
                let mut given = serde_json::json!({});
                let mut slot = &mut given;
                for key in path.split('.') {
                    slot = slot.as_object_mut().unwrap().entry(key).or_insert(serde_json::json!({}));
                }
                *slot = serde_json::json!(bad);
                // Integers do not take these values: serde refuses them, naming the path itself.
                let Ok(config) = TrainConfig::overlay(TrainConfig::default(), given) else { continue };
                takes_floats = true;
                if let Err(message) = config.validate() {
                    (refused, refused_here) = (refused + 1, true);
                    let named = message.split('`').nth(1).unwrap_or_default();
                    assert_eq!(named, path, "{bad} in `{path}`: {message}");
                }
            }
            // No float field is unbounded both ways.
            assert!(!takes_floats || refused_here, "`{path}` takes both -1e30 and 1e30");
        }
        assert!(refused > 40, "only {refused} of {} out-of-range values were refused", 2 * leaves.len());
    }

    #[test]
    fn sizes_beyond_any_machine_are_refused() {
        let config = TrainConfig::overlay(
            TrainConfig::default(),
            toml::from_str("[skin_net]\nhidden = 1000000000\ndepth = 4\nfrequencies = 6\n").unwrap(),
        )
        .unwrap();
        let error = config.validate().unwrap_err();
        assert!(error.contains("skin_net.hidden") && error.contains("1000000000"), "{error}");
        assert!(TrainConfig::default().validate().is_ok());
    }

    #[test]
    fn defaults_round_trip_and_partial_files_keep_defaults() {
        let config = TrainConfig::default();
        assert_eq!(toml::from_str::<TrainConfig>(&config.to_toml()).unwrap(), config);
        let partial = TrainConfig::overlay(
            TrainConfig::default(),
            toml::from_str("seed = 7\n[skinning]\nlearning_rate = 3e-3\n").unwrap(),
        )
        .unwrap();
        assert_eq!(partial.seed, 7);
        assert_eq!(partial.skinning.learning_rate, 3e-3);
        // A stage table that sets one field keeps the stage's other defaults, not the generic ones.
        assert_eq!(partial.skinning.iterations, config.skinning.iterations);
        assert_ne!(config.skinning.iterations, StageConfig::default().iterations);
        assert_eq!(partial.albedo, config.albedo);
    }

    #[test]
    fn pose_refinement_fields_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "[pose_refinement]\nenabled = true\nfit_frames_per_iteration = 0\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("pose_refinement.fit_frames_per_iteration"), "{err}");
        std::fs::write(&path, "[pose_refinement]\nrotation_scale_degrees = -3.0\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("pose_refinement.rotation_scale_degrees"), "{err}");
        std::fs::write(&path, "[pose_refinement]\nsmothness = 1.0\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("smothness"), "{err}");
        std::fs::write(&path, "[pose_refinement.fit]\niterations = 10\n").unwrap();
        let config = TrainConfig::read(&path).unwrap();
        assert_eq!(config.pose_refinement.fit.learning_rate, PoseRefinementConfig::default().fit.learning_rate);
    }

    #[test]
    fn unknown_and_invalid_fields_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "sede = 3\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("c.toml") && err.contains("sede"), "{err}");
        std::fs::write(&path, "[losses]\nrendering = -1.0\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("losses.rendering"), "{err}");
        let json = dir.path().join("c.json");
        std::fs::write(&json, r#"{"skinning": {"iterations": "many"}}"#).unwrap();
        let err = TrainConfig::read(&json).unwrap_err().to_string();
        assert!(err.contains("skinning.iterations"), "{err}");
    }

    /// Writes `config` to `path` without the lines of `fields`: a file from a build before them.
    fn write_without(path: &Path, config: &TrainConfig, fields: &[&str]) {
        write_without_table(path, config, "", fields);
    }

    /// Writes `config` to `path` without the TOML table `table` (its header line, as in
    /// `[pose_refinement.refit]`) and the lines of `fields`; returns what it wrote.
    fn write_without_table(path: &Path, config: &TrainConfig, table: &str, fields: &[&str]) -> String {
        let mut in_table = false;
        let older: String = config
            .to_toml()
            .lines()
            .filter(|line| {
                if line.starts_with('[') {
                    in_table = *line == table;
                }
                !in_table && !fields.iter().any(|field| line.starts_with(field))
            })
            .map(|line| format!("{line}\n"))
            .collect();
        std::fs::write(path, &older).unwrap();
        older
    }

    #[test]
    fn a_resolved_file_from_before_the_pose_fields_resumes_as_it_was_trained() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let current = TrainConfig::default();
        std::fs::write(&path, current.to_toml()).unwrap();
        assert_eq!(TrainConfig::read_resolved(&path).unwrap(), current);
        write_without(&path, &current, &["pose_conditioning", "pose_noise"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!((resumed.pose_conditioning, resumed.pose_noise), (PoseConditioning::Global, 0.0));
        assert_eq!(TrainConfig::read(&path).unwrap(), current, "a user's file that omits them gets the defaults");
    }

    #[test]
    fn a_run_from_before_still_joints_resumes_learning_every_joint_apart() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        write_without(&path, &TrainConfig::default(), &["still_joint_degrees"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!(resumed.still_joint_degrees, 0.0);
        let fresh = TrainConfig::read(&path).unwrap();
        assert_eq!(fresh.still_joint_degrees, 10.0);
    }

    #[test]
    fn a_run_from_before_the_basis_form_resumes_with_per_point_offsets() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        write_without(&path, &TrainConfig::default(), &["basis_rank"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!(resumed.motion_offsets.basis_rank, 0);
        assert_eq!(resumed.motion_offsets.skin, MotionOffsetsConfig::default().skin, "the other fields are the file's");
        assert_eq!(TrainConfig::read(&path).unwrap().motion_offsets.basis_rank, 16, "a new config takes the default");
    }

    #[test]
    fn a_run_from_before_the_weight_smoothness_resumes_without_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        write_without(&path, &TrainConfig::default(), &["weight_smoothness"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!(resumed.losses.weight_smoothness, 0.0);
        assert_eq!(resumed.losses.part, LossWeights::default().part, "the other weights are the file's");
        assert_eq!(TrainConfig::read(&path).unwrap().losses.weight_smoothness, 100.0, "a new config takes the default");
    }

    #[test]
    fn scans_weigh_the_weight_smoothness_by_their_own_field_and_older_runs_by_the_images_one() {
        let images = TrainConfig::default();
        let scans = TrainConfig { supervision: Supervision::Scans, ..TrainConfig::default() };
        assert_eq!(images.weight(LossTerm::WeightSmoothness), 100.0);
        assert_eq!(scans.weight(LossTerm::WeightSmoothness), 0.0);
        // A scan run of a build before the field smoothed its weights as image runs did.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        write_without(&path, &scans, &["scan_weight_smoothness"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!(resumed.losses.scan_weight_smoothness, None);
        assert_eq!(resumed.weight(LossTerm::WeightSmoothness), 100.0);
        // Such a run's configuration is written again as it was read.
        std::fs::write(&path, resumed.to_toml()).unwrap();
        assert_eq!(TrainConfig::read_resolved(&path).unwrap(), resumed);
        assert_eq!(TrainConfig::read(&path).unwrap().weight(LossTerm::WeightSmoothness), 0.0, "a new config");
        // A bad value is refused by its own name, under either supervision.
        let bad = LossWeights { scan_weight_smoothness: Some(-1.0), ..LossWeights::default() };
        for supervision in [Supervision::Images, Supervision::Scans] {
            let err =
                TrainConfig { supervision, losses: bad.clone(), ..TrainConfig::default() }.validate().unwrap_err();
            assert!(err.contains("losses.scan_weight_smoothness"), "{err}");
        }
    }

    /// A folder for a run's `config.toml`, and today's defaults with pose refinement on.
    fn refined_run() -> (tempfile::TempDir, std::path::PathBuf, TrainConfig) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let mut current = TrainConfig::default();
        current.pose_refinement.enabled = true;
        (dir, path, current)
    }

    #[test]
    fn a_refined_run_from_before_the_pose_predictable_prior_resumes_with_the_uniform_one() {
        let (_dir, path, current) = refined_run();
        assert!(current.pose_refinement.prior_pose_predictable > 0.0);
        write_without(&path, &current, &["prior_pose_predictable"]);
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert!(resumed.pose_refinement.enabled);
        assert_eq!(resumed.pose_refinement.prior_pose_predictable, 0.0);
    }

    #[test]
    fn a_refined_run_from_before_the_refit_stage_resumes_without_it() {
        let (_dir, path, current) = refined_run();
        assert!(current.pose_refinement.refit.iterations > 0);
        let older = write_without_table(&path, &current, "[pose_refinement.refit]", &[]);
        assert!(!older.contains("refit"), "{older}");
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert!(resumed.pose_refinement.enabled);
        assert_eq!(resumed.pose_refinement.refit.iterations, 0);
        assert_eq!(TrainConfig::read(&path).unwrap(), current, "a user's file that omits it gets the default");
        std::fs::write(&path, "[pose_refinement.refit]\ndecay = 0.0\n").unwrap();
        let err = TrainConfig::read(&path).unwrap_err().to_string();
        assert!(err.contains("pose_refinement.refit.decay"), "{err}");
    }

    #[test]
    fn a_resolved_file_from_before_template_refinement_resumes_without_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let current = TrainConfig::default();
        let older = write_without_table(&path, &current, "[template_refinement]", &["template_smoothness"]);
        assert!(!older.contains("template"), "{older}");
        let resumed = TrainConfig::read_resolved(&path).unwrap();
        assert_eq!(resumed.template_refinement.mode, TemplateRefinementMode::Off);
        assert_eq!(TrainConfig::read(&path).unwrap(), current, "a user's file that omits it gets the default");
    }
}
