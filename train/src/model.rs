//! The learnable character: a skinning model (SkinNet, or an ablation's replacement),
//! AlbedoNet and ShadowNet, with the constants they are evaluated on, and how a batch of
//! poses turns into posed meshes (Eq. 1-2).

use std::path::Path;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use vinecs_models::burn;
use vinecs_models::nets::skin_net::prior_logits;
use vinecs_models::nets::{
    AlbedoNet, AlbedoNetConfig, DisplacementNet, DisplacementNetConfig, MotionOffsetNet, MotionOffsetNetConfig,
    OffsetSpace, PositionalEncoding, ShadowNet, ShadowNetConfig, SkinNet, SkinNetConfig, StaticWeights,
    TemplateOffsets,
};
use vinecs_models::ops::lbs;

use crate::config::{MAX_BASIS_RANK, MAX_DEPTH, MAX_HIDDEN, TrainConfig};
use crate::data::FramePose;
use crate::optimizer::step_module;
use crate::pose_refinement::PoseCorrections;
use crate::update_stats::{ParameterSnapshot, UpdateStats};

/// The variants of Tab. 2 (`full` is the paper's method).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The paper's method (not an ablation: `train` without `--ablation`).
    #[value(skip)]
    Full,
    /// Free per-vertex weights, the same in every pose.
    Static,
    /// No rendering loss: no appearance stages, refinement without Eq. 5.
    NoRend,
    /// No ShadowNet: colour = albedo.
    AlbedoOnly,
    /// Per-vertex displacements on top of the initial weights instead of learned weights.
    Displacement,
}

impl Variant {
    pub fn name(self) -> &'static str {
        match self {
            Variant::Full => "full",
            Variant::Static => "static",
            Variant::NoRend => "no-rend",
            Variant::AlbedoOnly => "albedo-only",
            Variant::Displacement => "displacement",
        }
    }
}

/// The networks of a character, one optimised per stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Network {
    Skinning,
    Albedo,
    Shadow,
    /// The pose corrections (`crate::pose_refinement`).
    Poses,
    /// The motion offsets of loose garments.
    MotionOffsets,
}

/// Everything needed to rebuild the networks of a run (written as `RUN/model.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ModelSpec {
    pub variant: Variant,
    pub vertices: usize,
    pub joints: usize,
    pub skin_net: SkinNetConfig,
    pub displacement_net: DisplacementNetConfig,
    pub albedo_net: AlbedoNetConfig,
    pub shadow_net: ShadowNetConfig,
    /// The motion offsets' network, when the run learns one (absent from earlier runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_offset_net: Option<MotionOffsetNetConfig>,
}

impl ModelSpec {
    /// Reads `model.json` and checks that every network it describes can be built and gives
    /// finite values: sizes within the configuration's limits, encodings that divide by no
    /// zero, the pose length of the skeleton.
    pub fn read(path: &Path) -> anyhow::Result<ModelSpec> {
        let spec: ModelSpec = vinecs_datasets::error::read_json(path)?;
        spec.check().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(spec)
    }

    fn check(&self) -> Result<(), String> {
        if !(1..=100_000).contains(&self.joints) || !(1..=10_000_000).contains(&self.vertices) {
            return Err(format!(
                "{} joints and {} vertices: expected 1 to 100000 and 1 to 10000000",
                self.joints, self.vertices
            ));
        }
        if self.skin_net.joints != self.joints {
            return Err(format!(
                "field `skin_net.joints`: {}, but the model has {} joints",
                self.skin_net.joints, self.joints
            ));
        }
        self.skin_net.check()?;
        let d = &self.displacement_net;
        let (skin, albedo, shadow) = (&self.skin_net, &self.albedo_net, &self.shadow_net);
        // Name, encoding, width, depth and the pose length of those that take a pose.
        let networks = [
            ("skin_net", &skin.encoding, skin.hidden, skin.depth, Some(skin.pose_dims)),
            ("displacement_net", &d.encoding, d.hidden, d.depth, Some(d.pose_dims)),
            ("albedo_net", &albedo.encoding, albedo.hidden, albedo.depth, None),
            ("shadow_net", &shadow.encoding, shadow.hidden, shadow.depth, Some(shadow.pose_dims)),
        ];
        for (name, encoding, hidden, depth, pose_dims) in networks {
            encoding.check(&format!("{name}.encoding"))?;
            if !(1..=MAX_HIDDEN).contains(&hidden) || !(1..=MAX_DEPTH).contains(&depth) {
                return Err(format!(
                    "field `{name}`: hidden {hidden}, depth {depth}; expected 1 to {MAX_HIDDEN} and 1 to {MAX_DEPTH}"
                ));
            }
            if let Some(dims) = pose_dims
                && dims != 3 * self.joints
            {
                return Err(format!("field `{name}.pose_dims`: {dims}, expected 3 x {} joints", self.joints));
            }
        }
        if !(d.scale > 0.0 && d.scale <= 10.0) {
            return Err(format!("field `displacement_net.scale`: {}, expected a length in (0, 10] m", d.scale));
        }
        if let Some(offsets) = &self.motion_offset_net {
            offsets.encoding.check("motion_offset_net.encoding")?;
            if !(1..=MAX_HIDDEN).contains(&offsets.hidden) || !(1..=MAX_DEPTH).contains(&offsets.depth) {
                return Err(format!(
                    "field `motion_offset_net`: hidden {}, depth {}; expected 1 to {MAX_HIDDEN} and 1 to {MAX_DEPTH}",
                    offsets.hidden, offsets.depth
                ));
            }
            if offsets.pose_dims != 3 * self.joints {
                return Err(format!(
                    "field `motion_offset_net.pose_dims`: {}, expected 3 x {} joints",
                    offsets.pose_dims, self.joints
                ));
            }
            let expected = vinecs_kinematics::motion_feature_count(self.joints);
            if offsets.motion_scale.len() != expected {
                return Err(format!(
                    "field `motion_offset_net.motion_scale`: {} values, expected {expected} (6 x {} joints + 8)",
                    offsets.motion_scale.len(),
                    self.joints
                ));
            }
            if let Some(bad) = offsets.motion_scale.iter().find(|v| !(v.is_finite() && **v > 0.0 && **v <= 1e6)) {
                return Err(format!("field `motion_offset_net.motion_scale`: {bad}, expected factors in (0, 1e6]"));
            }
            if !(offsets.scale > 0.0 && offsets.scale <= 10.0) {
                return Err(format!(
                    "field `motion_offset_net.scale`: {}, expected a length in (0, 10] m",
                    offsets.scale
                ));
            }
            if offsets.basis_rank > MAX_BASIS_RANK {
                return Err(format!(
                    "field `motion_offset_net.basis_rank`: {}, expected 0 (per point) to {MAX_BASIS_RANK}",
                    offsets.basis_rank
                ));
            }
        }
        Ok(())
    }

    /// The spec with a motion offsets' network as `config.motion_offsets` describes it, its
    /// input scaled by the motion of the training `frames`.
    pub fn with_motion_offsets(
        mut self,
        config: &TrainConfig,
        template: &vinecs::TriMesh,
        frames: &[FramePose],
    ) -> ModelSpec {
        let offsets = &config.motion_offsets;
        let (lo, hi) = template.bounds();
        let motions: Vec<&[f32]> = frames.iter().map(|f| f.motion.as_slice()).collect();
        self.motion_offset_net = Some(MotionOffsetNetConfig {
            encoding: PositionalEncoding::for_bounds(lo.to_array(), hi.to_array(), offsets.net.frequencies),
            pose_dims: 3 * self.joints,
            motion_scale: MotionOffsetNetConfig::motion_scale_of(self.joints, &motions),
            hidden: offsets.net.hidden,
            depth: offsets.net.depth,
            scale: offsets.scale,
            pose_input: offsets.pose_input,
            zero_when_still: offsets.zero_when_still,
            space: offsets.space,
            basis_rank: offsets.basis_rank,
        });
        self
    }

    pub fn new(config: &TrainConfig, variant: Variant, template: &vinecs::TriMesh, joints: usize) -> ModelSpec {
        let (lo, hi) = template.bounds();
        let encoding = |f: usize| PositionalEncoding::for_bounds(lo.to_array(), hi.to_array(), f);
        let pose_dims = 3 * joints;
        ModelSpec {
            variant,
            vertices: template.vertex_count(),
            joints,
            skin_net: SkinNetConfig {
                encoding: encoding(config.skin_net.frequencies),
                joints,
                pose_dims,
                hidden: config.skin_net.hidden,
                depth: config.skin_net.depth,
                pose_conditioning: config.pose_conditioning,
                joint_groups: Vec::new(),
                support: Vec::new(),
            },
            displacement_net: DisplacementNetConfig {
                encoding: encoding(config.skin_net.frequencies),
                pose_dims,
                hidden: config.skin_net.hidden,
                depth: config.skin_net.depth,
                scale: config.displacement_scale,
            },
            albedo_net: AlbedoNetConfig {
                encoding: encoding(config.albedo_net.frequencies),
                hidden: config.albedo_net.hidden,
                depth: config.albedo_net.depth,
            },
            shadow_net: ShadowNetConfig {
                encoding: encoding(config.shadow_net.frequencies),
                pose_dims,
                hidden: config.shadow_net.hidden,
                depth: config.shadow_net.depth,
            },
            motion_offset_net: None,
        }
    }
}

/// Draws `module`'s parameters now. burn initialises a parameter lazily, at its first use;
/// drawing every network when the model is built keeps the random draws in one order
/// (skinning, albedo, shadow) however the stages use them.
fn initialise<M: Module>(module: &M) {
    struct Initialise;
    impl ModuleVisitor for Initialise {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Initialise);
}

/// A copy of `module` whose forward pass records no graph. (`no_grad` on a parameter not yet
/// initialised would change the lazy state that every clone shares, freezing the trained
/// network as well; [`CharacterModel::new`] initialises them all.)
fn frozen<M: Module>(module: &M) -> M {
    initialise(module);
    module.clone().no_grad()
}

/// Largest parameter magnitude a saved network may hold. Trained weights, offsets (metres)
/// and pose corrections (radians) stay far below it; a value beyond it (bytes of a file
/// overwritten, 3.4e38) is finite but turns every output into NaN.
pub const MAX_PARAMETER: f32 = 1.0e4;

/// `module`'s parameters read from the burnpack `file`, which must hold finite values of at
/// most [`MAX_PARAMETER`].
fn load_checked<M: Module>(module: M, file: &Path) -> anyhow::Result<M> {
    let loaded = module.try_load_file(file).map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", file.display()))?;
    if let Some((index, value)) = ParameterSnapshot::of(&loaded).first_beyond(MAX_PARAMETER) {
        anyhow::bail!(
            "{}: parameter {index} is {value}; expected finite numbers of at most {MAX_PARAMETER:e} (a damaged file?)",
            file.display()
        );
    }
    Ok(loaded)
}

/// The skinning model of a variant: a module like any other, so that one call initialises,
/// freezes or steps whichever it is. (Saving and loading go through the inner network, so
/// that `skinning.bpk` holds the same records as before it was an enum.)
#[derive(Module, Debug)]
pub enum Skinning {
    Net(SkinNet),
    Static(StaticWeights),
    Displacement(DisplacementNet),
}

/// Canonical points with what the skinning model needs at them (any resolution).
#[derive(Clone, Debug)]
pub struct QueryPoints {
    pub positions: Tensor<2>,
    pub encoded: Tensor<2>,
    pub initial: Tensor<2>,
    pub prior: Tensor<2>,
}

impl QueryPoints {
    /// Points `[N]` (a template's vertices, or any others) with their initial weights `[N, J]`.
    pub fn new(
        points: &[glam::Vec3],
        initial_weights: &[f32],
        joints: usize,
        encoding: &PositionalEncoding,
        device: &Device,
    ) -> QueryPoints {
        let n = points.len();
        let points: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let positions = Tensor::from_data(TensorData::new(points.concat(), [n, 3]), device);
        let initial = Tensor::<2>::from_data(TensorData::new(initial_weights.to_vec(), [n, joints]), device);
        QueryPoints {
            positions,
            encoded: encoding.encode(&points, device),
            prior: prior_logits(initial.clone()),
            initial,
        }
    }
}

/// The joints the learned skinning may use: the skeleton's skinning joints
/// (`vinecs::skinning_joints`) and every joint the initial weights `[N, J]` use (weights a
/// user gave on an inner joint of a chain stay reachable).
pub fn skinning_support(skeleton: &vinecs::Skeleton, initial: &[f32]) -> Vec<bool> {
    let j = skeleton.len();
    let mut support = vinecs::skinning_joints::skinning_joints(skeleton);
    for row in initial.chunks(j) {
        for (s, &w) in support.iter_mut().zip(row) {
            *s |= w > 0.0;
        }
    }
    support
}

#[derive(Clone)]
pub struct CharacterModel {
    pub spec: ModelSpec,
    pub skinning: Skinning,
    pub albedo: AlbedoNet,
    /// `None` for the `albedo-only` variant.
    pub shadow: Option<ShadowNet>,
    /// Corrections of a reconstructed template, learned with the skinning in stage 1 and then
    /// baked into the run's template (`crate::template_refinement`); `None` otherwise.
    pub template_offsets: Option<TemplateOffsets>,
    /// Corrections of the training frames' tracked poses (`crate::pose_refinement`); `None`
    /// when they are not refined.
    pub pose_corrections: Option<PoseCorrections>,
    /// Offsets of loose garments that follow the motion; `None` when the run learns none.
    pub motion_offsets: Option<MotionOffsetNet>,
}

const SKINNING_FILE: &str = "skinning.bpk";
/// Present in a checkpoint only while the template offsets are being learned.
pub const TEMPLATE_OFFSETS_FILE: &str = "template_offsets.bpk";
/// The pose corrections, in checkpoints and in the finished run.
pub const POSE_CORRECTIONS_FILE: &str = "pose_corrections.bpk";
const ALBEDO_FILE: &str = "albedo_net.bpk";
const SHADOW_FILE: &str = "shadow_net.bpk";
const MOTION_OFFSETS_FILE: &str = "motion_offset_net.bpk";

impl CharacterModel {
    pub fn new(spec: ModelSpec, initial_weights: &QueryPoints, device: &Device) -> CharacterModel {
        let skinning = match spec.variant {
            Variant::Static => {
                let weights = StaticWeights::new(initial_weights.initial.clone());
                let support = &spec.skin_net.support;
                Skinning::Static(if support.is_empty() { weights } else { weights.restricted_to(support) })
            }
            Variant::Displacement => Skinning::Displacement(spec.displacement_net.init(device)),
            _ => Skinning::Net(spec.skin_net.init(device)),
        };
        initialise(&skinning);
        let albedo = spec.albedo_net.init(device);
        initialise(&albedo);
        let shadow = (spec.variant != Variant::AlbedoOnly).then(|| spec.shadow_net.init(device));
        if let Some(shadow) = &shadow {
            initialise(shadow);
        }
        let motion_offsets = spec.motion_offset_net.as_ref().map(|c| c.init(device));
        if let Some(offsets) = &motion_offsets {
            initialise(offsets);
        }
        CharacterModel {
            spec,
            skinning,
            albedo,
            shadow,
            template_offsets: None,
            pose_corrections: None,
            motion_offsets,
        }
    }

    /// The model with zero corrections of `frames` training frames' poses to learn.
    pub fn with_pose_corrections(mut self, frames: usize, device: &Device) -> CharacterModel {
        self.pose_corrections = Some(PoseCorrections::zeros(frames, self.spec.joints, device));
        self
    }

    /// The model with zero template offsets to learn beside the skinning.
    pub fn with_template_offsets(mut self, device: &Device) -> CharacterModel {
        self.template_offsets = Some(TemplateOffsets::zeros(self.spec.vertices, device));
        self
    }

    /// A copy in which only `trained` records an autodiff graph. Tracked forward passes that no
    /// backward pass consumed stayed in memory (an albedo stage of 1000 steps grew past 18 GB),
    /// so each stage runs the networks it does not train without a graph: no memory grows
    /// over the appearance stages, and no backward pass computes gradients that no optimiser
    /// reads. Gradients still flow through frozen networks to their inputs.
    pub fn training_only(&self, trained: Network) -> CharacterModel {
        let freeze_skinning = trained != Network::Skinning;
        CharacterModel {
            spec: self.spec.clone(),
            skinning: if freeze_skinning { frozen(&self.skinning) } else { self.skinning.clone() },
            albedo: if trained == Network::Albedo { self.albedo.clone() } else { frozen(&self.albedo) },
            shadow: self.shadow.as_ref().map(|s| if trained == Network::Shadow { s.clone() } else { frozen(s) }),
            template_offsets: self
                .template_offsets
                .as_ref()
                .map(|o| if freeze_skinning { o.clone().no_grad() } else { o.clone() }),
            pose_corrections: self.pose_corrections.as_ref().map(|c| match trained {
                Network::Skinning | Network::Poses => c.clone(),
                _ => c.clone().no_grad(),
            }),
            motion_offsets: self
                .motion_offsets
                .as_ref()
                .map(|o| if trained == Network::MotionOffsets { o.clone() } else { frozen(o) }),
        }
    }

    /// Skinning weights `[B, N, J]` at `points` for normalised poses `[B, 3J]`.
    pub fn weights(&self, points: &QueryPoints, poses: Tensor<2>) -> Tensor<3> {
        let b = poses.dims()[0];
        match &self.skinning {
            Skinning::Net(net) => net.forward(points.encoded.clone(), poses, points.prior.clone()),
            Skinning::Static(weights) => weights.forward(b),
            Skinning::Displacement(_) => {
                let [n, j] = points.initial.dims();
                points.initial.clone().reshape([1, n, j]).repeat_dim(0, b)
            }
        }
    }

    /// Posed meshes `[B, N, 3]` (Eq. 2: LBS of the canonical points, corrected by the template
    /// offsets and the motion offsets when there are any, with the weights) and the weights
    /// used, for skinning transforms `[B, J, 3, 4]`, normalised poses `[B, 3J]` and motion
    /// features `[B, 6J + 8]`.
    pub fn pose(
        &self,
        points: &QueryPoints,
        transforms: Tensor<4>,
        poses: Tensor<2>,
        motion: Tensor<2>,
    ) -> (Tensor<3>, Tensor<3>) {
        let offsets = self.motion_offsets_at(points, poses.clone(), motion);
        self.pose_with_offsets(points, transforms, poses, offsets)
    }

    /// The motion offsets `[B, N, 3]` (metres, canonical) at `points` for normalised poses
    /// `[B, 3J]` and motion features `[B, 6J + 8]`; `None` without a motion offsets' network.
    pub fn motion_offsets_at(&self, points: &QueryPoints, poses: Tensor<2>, motion: Tensor<2>) -> Option<Tensor<3>> {
        let (net, config) = (self.motion_offsets.as_ref()?, self.spec.motion_offset_net.as_ref()?);
        let encoded = config.encoding.encode_tensor(points.positions.clone());
        Some(net.forward(encoded, poses, config.scaled_motion(motion)))
    }

    /// [`Self::pose`] with the motion offsets `[B, N, 3]` given (or none).
    pub fn pose_with_offsets(
        &self,
        points: &QueryPoints,
        transforms: Tensor<4>,
        poses: Tensor<2>,
        motion_offsets: Option<Tensor<3>>,
    ) -> (Tensor<3>, Tensor<3>) {
        let weights = self.weights(points, poses.clone());
        let positions = match &self.template_offsets {
            Some(offsets) => offsets.apply(points.positions.clone()),
            None => points.positions.clone(),
        };
        (self.skin(points, positions, weights.clone(), transforms, poses, motion_offsets), weights)
    }

    /// Canonical `positions` `[N, 3]` (at `points`), displaced by per-pose motion `offsets`
    /// `[B, N, 3]` when given, posed with `weights` `[B, N, J]`. The offsets are canonical
    /// (added before skinning), or with `OffsetSpace::Posed` in the root's posed frame (rotated
    /// by the root's skinning transform and added after it).
    pub fn skin(
        &self,
        points: &QueryPoints,
        positions: Tensor<2>,
        weights: Tensor<3>,
        transforms: Tensor<4>,
        poses: Tensor<2>,
        offsets: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let posed_space = self.spec.motion_offset_net.as_ref().is_some_and(|c| c.space == OffsetSpace::Posed);
        if let (true, Some(offsets)) = (posed_space, &offsets) {
            let [b, _, _] = offsets.dims();
            let root = transforms.clone().narrow(1, 0, 1).narrow(3, 0, 3).reshape([b, 3, 3]);
            let skinned = self.skin(points, positions, weights, transforms, poses, None);
            return skinned + offsets.clone().matmul(root.swap_dims(1, 2));
        }
        let displacement = match &self.skinning {
            Skinning::Displacement(net) => Some(net.forward(points.encoded.clone(), poses)),
            _ => None,
        };
        let offsets = match (displacement, offsets) {
            (Some(a), Some(b)) => Some(a + b),
            (a, b) => a.or(b),
        };
        let Some(offsets) = offsets else { return lbs(positions, weights, transforms) };
        let [b, n, _] = offsets.dims();
        let displaced = positions.reshape([1, n, 3]) + offsets;
        let per_pose: Vec<Tensor<3>> = (0..b)
            .map(|k| {
                lbs(
                    displaced.clone().narrow(0, k, 1).reshape([n, 3]),
                    weights.clone().narrow(0, k, 1),
                    transforms.clone().narrow(0, k, 1),
                )
            })
            .collect();
        Tensor::cat(per_pose, 0)
    }

    /// Eq. 4: the colour `[M, 3]` of canonical points `x [M, 3]` seen in poses `[M, 3J]` with
    /// posed unit normals and view directions `[M, 3]`: AlbedoNet(x) * ShadowNet(x, pose,
    /// normal, direction), or the albedo alone for the `albedo-only` variant.
    pub fn colour(&self, x: Tensor<2>, poses: Tensor<2>, normals: Tensor<2>, directions: Tensor<2>) -> Tensor<2> {
        let albedo = self.albedo_at(x.clone());
        match self.shading_at(x, poses, normals, directions) {
            Some(shading) => albedo * shading,
            None => albedo,
        }
    }

    /// AlbedoNet at canonical points `[M, 3]` -> `[M, 3]`.
    pub fn albedo_at(&self, x: Tensor<2>) -> Tensor<2> {
        self.albedo.forward(self.spec.albedo_net.encoding.encode_tensor(x))
    }

    /// ShadowNet's shading `[M, 1]` (Eq. 4's inputs as [`CharacterModel::colour`]'s); None for
    /// the variant without it, whose colour is the albedo.
    pub fn shading_at(
        &self,
        x: Tensor<2>,
        poses: Tensor<2>,
        normals: Tensor<2>,
        directions: Tensor<2>,
    ) -> Option<Tensor<2>> {
        let shadow = self.shadow.as_ref()?;
        Some(shadow.forward(self.spec.shadow_net.encoding.encode_tensor(x), poses, normals, directions))
    }

    pub fn save(&self, dir: &Path) -> Result<(), burn::store::RecordError> {
        match &self.skinning {
            Skinning::Net(m) => m.clone().save_file(dir.join(SKINNING_FILE))?,
            Skinning::Static(m) => m.clone().save_file(dir.join(SKINNING_FILE))?,
            Skinning::Displacement(m) => m.clone().save_file(dir.join(SKINNING_FILE))?,
        }
        self.albedo.clone().save_file(dir.join(ALBEDO_FILE))?;
        if let Some(shadow) = &self.shadow {
            shadow.clone().save_file(dir.join(SHADOW_FILE))?;
        }
        if let Some(offsets) = &self.template_offsets {
            offsets.clone().save_file(dir.join(TEMPLATE_OFFSETS_FILE))?;
        }
        if let Some(corrections) = &self.pose_corrections {
            corrections.clone().save_file(dir.join(POSE_CORRECTIONS_FILE))?;
        }
        if let Some(offsets) = &self.motion_offsets {
            offsets.clone().save_file(dir.join(MOTION_OFFSETS_FILE))?;
        }
        Ok(())
    }

    /// The networks saved in `dir` by [`CharacterModel::save`], each file checked to hold
    /// finite parameters of the shapes this model's spec gives.
    pub fn load(mut self, dir: &Path) -> anyhow::Result<CharacterModel> {
        let skinning = dir.join(SKINNING_FILE);
        self.skinning = match self.skinning {
            Skinning::Net(m) => Skinning::Net(load_checked(m, &skinning)?),
            Skinning::Static(m) => Skinning::Static(load_checked(m, &skinning)?),
            Skinning::Displacement(m) => Skinning::Displacement(load_checked(m, &skinning)?),
        };
        self.albedo = load_checked(self.albedo, &dir.join(ALBEDO_FILE))?;
        self.shadow = match self.shadow {
            Some(shadow) => Some(load_checked(shadow, &dir.join(SHADOW_FILE))?),
            None => None,
        };
        self.template_offsets = match self.template_offsets {
            Some(offsets) => Some(load_checked(offsets, &dir.join(TEMPLATE_OFFSETS_FILE))?),
            None => None,
        };
        self.pose_corrections = match self.pose_corrections {
            Some(corrections) => Some(load_checked(corrections, &dir.join(POSE_CORRECTIONS_FILE))?),
            None => None,
        };
        self.motion_offsets = match self.motion_offsets {
            Some(offsets) => Some(load_checked(offsets, &dir.join(MOTION_OFFSETS_FILE))?),
            None => None,
        };
        Ok(self)
    }

    /// One Adam step of the skinning model, and of the template offsets (at their own
    /// `offsets_rate`, metres per step) and the pose corrections (at `poses_rate`) when there
    /// are any.
    pub fn step_skinning(
        &mut self,
        optimizer: &mut ModuleOptimizer,
        learning_rate: f64,
        offsets_rate: f64,
        poses_rate: f64,
        grads: &mut burn::tensor::Gradients,
    ) -> UpdateStats {
        // The mean correction is logged instead of update statistics (they start at zero).
        if let Some(corrections) = self.pose_corrections.take() {
            let g = burn::optim::GradientsParams::from_module(grads, &corrections);
            self.pose_corrections = Some(optimizer.step(poses_rate, corrections, g));
        }
        // No update statistics for the offsets: they start at zero, so a relative update has
        // no meaning, and the bake reports how far they moved.
        if let Some(offsets) = self.template_offsets.take() {
            let g = burn::optim::GradientsParams::from_module(grads, &offsets);
            self.template_offsets = Some(optimizer.step(offsets_rate, offsets, g));
        }
        let (skinning, stats) = step_module(optimizer, learning_rate, self.skinning.clone(), grads);
        self.skinning = skinning;
        stats
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    fn triangle() -> vinecs::TriMesh {
        vinecs::TriMesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            faces: vec![[0, 1, 2]],
            colors: None,
            normals: None,
        }
    }

    /// `spec` (of [`triangle`], two joints) with a motion offsets' network, its input scaled by
    /// one frame whose motion is 0.1 everywhere.
    fn with_motion_offsets(spec: &ModelSpec) -> ModelSpec {
        let frame = FramePose {
            frame: 1,
            transforms: Vec::new(),
            affines: Vec::new(),
            normalized: vec![0.0; 6],
            slot: None,
            local_rotations: Vec::new(),
            local_translations: Vec::new(),
            motion: vec![0.1; vinecs_kinematics::motion_feature_count(2)],
        };
        spec.clone().with_motion_offsets(&TrainConfig::default(), &triangle(), &[frame])
    }

    /// A full-variant model of a single triangle with two joints, on an autodiff device.
    fn model_and_points() -> (CharacterModel, QueryPoints, Device) {
        let device = vinecs_models::ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
        let spec = ModelSpec::new(&TrainConfig::default(), Variant::Full, &triangle(), 2);
        let initial = [1.0, 0.0, 0.5, 0.5, 0.0, 1.0];
        let points = QueryPoints::new(&triangle().positions, &initial, 2, &spec.skin_net.encoding, &device);
        (CharacterModel::new(spec, &points, &device), points, device)
    }

    #[test]
    fn motion_offsets_start_at_zero_are_saved_and_checked_in_the_spec() {
        let (model, points, device) = model_and_points();
        let spec = with_motion_offsets(&model.spec);
        let motion = vec![0.1; vinecs_kinematics::motion_feature_count(2)];
        spec.check().unwrap();
        let with = CharacterModel::new(spec.clone(), &points, &device);
        let identity: Vec<f32> = [1.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0].repeat(2);
        let transforms = Tensor::<4>::from_data(TensorData::new(identity, [1, 2, 3, 4]), &device);
        let poses = Tensor::<2>::from_data(TensorData::new(vec![0.2f32; 6], [1, 6]), &device);
        let motion = Tensor::<2>::from_data(
            TensorData::new(motion, [1, spec.motion_offset_net.as_ref().unwrap().motion_dims()]),
            &device,
        );
        let (posed, _) = with.pose(&points, transforms.clone(), poses.clone(), motion.clone());
        let (alone, _) = with.pose_with_offsets(&points, transforms, poses.clone(), None);
        assert_eq!(posed.into_data().try_to_vec::<f32>().unwrap(), alone.into_data().try_to_vec::<f32>().unwrap());
        let dir = tempfile::tempdir().unwrap();
        with.save(dir.path()).unwrap();
        assert!(dir.path().join(MOTION_OFFSETS_FILE).is_file());
        let loaded = CharacterModel::new(spec.clone(), &points, &device).load(dir.path()).unwrap();
        assert!(loaded.motion_offsets_at(&points, poses, motion).is_some());
        // A network of the other form (per point against the shipped basis) is refused, not
        // loaded in part.
        let mut other = spec.clone();
        other.motion_offset_net.as_mut().unwrap().basis_rank = 0;
        let error = CharacterModel::new(other.clone(), &points, &device).load(dir.path()).err().expect("another form");
        assert!(error.to_string().contains(MOTION_OFFSETS_FILE), "{error}");
        let per_point = tempfile::tempdir().unwrap();
        CharacterModel::new(other, &points, &device).save(per_point.path()).unwrap();
        let error = CharacterModel::new(spec.clone(), &points, &device).load(per_point.path()).err();
        assert!(error.expect("another form").to_string().contains(MOTION_OFFSETS_FILE));
        let mut wrong = spec;
        wrong.motion_offset_net.as_mut().unwrap().motion_scale.pop();
        assert!(wrong.check().unwrap_err().contains("motion_offset_net.motion_scale"));
    }

    #[test]
    fn posed_offsets_turn_with_the_root_and_add_after_skinning() {
        let (model, points, device) = model_and_points();
        let mut spec = with_motion_offsets(&model.spec);
        spec.motion_offset_net.as_mut().unwrap().space = OffsetSpace::Posed;
        let model = CharacterModel::new(spec, &points, &device);
        // The root turned a quarter about z, the other joint still.
        let quarter = [0.0f32, -1.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let still = [1.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let transforms = Tensor::<4>::from_data(TensorData::new([quarter, still].concat(), [1, 2, 3, 4]), &device);
        let poses = Tensor::<2>::zeros([1, 6], &device);
        let offsets = Tensor::<3>::from_data(TensorData::new([0.1f32, 0.0, 0.0].repeat(3), [1, 3, 3]), &device);
        let weights = points.initial.clone().reshape([1, 3, 2]);
        let positions = points.positions.clone();
        let skin = |o| model.skin(&points, positions.clone(), weights.clone(), transforms.clone(), poses.clone(), o);
        let moved = (skin(Some(offsets)) - skin(None)).into_data().try_to_vec::<f32>().unwrap();
        for vertex in moved.chunks(3) {
            assert!((vertex[0]).abs() < 1e-6 && (vertex[1] - 0.1).abs() < 1e-6 && vertex[2].abs() < 1e-6, "{moved:?}");
        }
    }

    #[test]
    fn only_the_trained_network_records_a_graph() {
        let (model, points, device) = model_and_points();
        // Freezing copies before any parameter is used (they initialise lazily) must leave
        // the model itself trainable.
        let _ = model.training_only(Network::Skinning);
        let _ = model.training_only(Network::Albedo);
        let poses = Tensor::<2>::zeros([1, 6], &device);
        let x = Tensor::<2>::ones([4, 3], &device);
        let colour = |m: &CharacterModel| {
            let normals = Tensor::<2>::ones([4, 3], &device);
            m.colour(x.clone(), Tensor::zeros([4, 6], &device), normals.clone(), normals)
        };
        assert!(model.weights(&points, poses.clone()).is_tracked(), "a plain model is tracked");
        let albedo_stage = model.training_only(Network::Albedo);
        assert!(!albedo_stage.weights(&points, poses.clone()).is_tracked(), "skinning frozen while the albedo trains");
        assert!(colour(&albedo_stage).is_tracked(), "the albedo trains");
        assert!(
            !colour(&model.training_only(Network::Skinning)).is_tracked(),
            "appearance frozen while skinning trains"
        );
        assert!(model.training_only(Network::Skinning).weights(&points, poses).is_tracked());
        assert!(colour(&model).is_tracked(), "freezing a copy froze the model's own albedo");
        assert!(colour(&model.training_only(Network::Shadow)).is_tracked(), "the shadow trains");
        // Frozen networks still pass gradients to their inputs (the rendering loss reaches geometry).
        let tracked_x = x.clone().require_grad();
        let frozen = model.training_only(Network::Skinning);
        let normals = Tensor::<2>::ones([4, 3], &device);
        let c = frozen.colour(tracked_x.clone(), Tensor::zeros([4, 6], &device), normals.clone(), normals);
        let grads = c.sum().backward();
        assert!(tracked_x.grad(&grads).is_some(), "no gradient reached the canonical points");
    }
}
