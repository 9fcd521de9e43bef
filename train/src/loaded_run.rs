//! A finished run loaded for use (evaluation, export, posing): its character, its networks
//! rebuilt from `model.json` and loaded, checked against the capture it is used with. The
//! inference side of a run directory ([`crate::run_dir`]), shared by eval and export.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use glam::Vec3;
use vinecs::TriMesh;
use vinecs::decimate::{decimate, weld};
use vinecs_datasets::Capture;
use vinecs_datasets::error::read_json;
use vinecs_models::ComputeDevice;
use vinecs_models::burn;

use crate::character::{TrainingCharacter, check_character_frame, open_as_prepared};
use crate::config::{Supervision, TrainConfig};
use crate::data::{FramePose, motion_tensor, pose_tensors};
use crate::model::{CharacterModel, ModelSpec, QueryPoints, Variant};
use crate::run_dir::{RunDir, RunInfo, check_same_capture};

/// The name of a run's row scored by its skinning alone, without its motion offsets.
pub fn without_motion_offsets_name(name: &str) -> String {
    format!("{name} without motion offsets")
}

/// A trained run loaded for use (networks on the ndarray device, no autodiff).
#[derive(Clone)]
pub struct LoadedRun {
    pub dir: PathBuf,
    pub name: String,
    pub info: RunInfo,
    pub character: TrainingCharacter,
    pub model: CharacterModel,
    pub points: QueryPoints,
    pub device: Device,
}

/// The method name of a run in tables: `ours` for the full method, else its variant.
pub fn method_name(variant: Variant) -> String {
    match variant {
        Variant::Full => "ours".to_string(),
        other => other.name().to_string(),
    }
}

impl LoadedRun {
    pub fn open(dir: &Path, capture: &Capture) -> anyhow::Result<LoadedRun> {
        let run = RunDir::new(dir);
        anyhow::ensure!(
            run.is_complete(),
            "{}: not a finished training run ({} is missing)",
            dir.display(),
            run.summary().display()
        );
        let info: RunInfo = read_json(&run.info())?;
        let joint_names: Vec<String> = capture.skeleton.joints.iter().map(|j| j.name.clone()).collect();
        check_same_capture(&info, &run.info(), capture)?;
        let character = TrainingCharacter::read(&run.character(), capture.skeleton.len())?;
        check_character_frame(capture, &character.summary, &run.character().summary())?;
        anyhow::ensure!(
            character.summary.joints == joint_names,
            "{}: the run's skeleton joints {:?} differ from the capture's {:?}",
            run.character().summary().display(),
            character.summary.joints,
            joint_names
        );
        let spec = ModelSpec::read(&run.model())?;
        anyhow::ensure!(
            spec.joints == capture.skeleton.len() && spec.vertices == character.template.vertex_count(),
            "{}: networks for {} joints and {} vertices, but the skeleton has {} joints and the template {} vertices",
            run.model().display(),
            spec.joints,
            spec.vertices,
            capture.skeleton.len(),
            character.template.vertex_count()
        );
        let device = ComputeDevice::default_compiled().burn_device()?;
        let points = QueryPoints::new(
            &character.template.positions,
            &character.weights,
            spec.joints,
            &spec.skin_net.encoding,
            &device,
        );
        let model = CharacterModel::new(spec.clone(), &points, &device).load(dir)?;
        let mut name = method_name(spec.variant);
        let config = TrainConfig::read_resolved(&run.config())?;
        if config.supervision == Supervision::Scans {
            name = format!("{name} from scans");
        }
        if info.cameras.len() != capture.cameras.len() {
            name = format!("{name}, {} views", info.cameras.len());
        }
        Ok(LoadedRun { dir: dir.to_path_buf(), name, info, character, model, points, device })
    }

    /// Opens the capture the run was trained on (or `data`, which must be the same capture),
    /// as the run's character was prepared from it (its canonical frame and keying), and the run.
    pub fn open_with_capture(dir: &Path, data: Option<&Path>) -> anyhow::Result<(Capture, LoadedRun)> {
        let data = match data {
            Some(d) => d.to_path_buf(),
            None => read_json::<RunInfo>(&RunDir::new(dir).info())?.capture_path(dir),
        };
        // A run whose template was reconstructed may be in the pose of another frame.
        let capture = open_as_prepared(Capture::open(&data)?, &RunDir::new(dir).character())?;
        let run = LoadedRun::open(dir, &capture)?;
        Ok((capture, run))
    }

    /// The same run without its motion offsets (its skinning alone), named for it; `None`
    /// when it has none.
    pub fn without_motion_offsets(&self) -> Option<LoadedRun> {
        self.model.motion_offsets.as_ref()?;
        let mut alone = self.clone();
        alone.model.motion_offsets = None;
        alone.name = without_motion_offsets_name(&self.name);
        Some(alone)
    }

    /// The run's posed template at `pose`.
    pub fn pose(&self, pose: &FramePose) -> Vec<Vec3> {
        self.pose_points(&self.points, pose)
    }

    /// Any query points (for example another resolution's vertices) posed by the run.
    pub fn pose_points(&self, points: &QueryPoints, pose: &FramePose) -> Vec<Vec3> {
        let (transforms, poses) = pose_tensors(&[pose], self.character.joints, &self.device);
        let (posed, _) = self.model.pose(points, transforms, poses, motion_tensor(&[pose], &self.device));
        posed
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 tensor")
            .chunks(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect()
    }

    /// The run's weights at its template vertices in `pose`, `[N, J]`.
    pub fn weights(&self, pose: &FramePose) -> Vec<f32> {
        let (_, poses) = pose_tensors(&[pose], self.character.joints, &self.device);
        self.model.weights(&self.points, poses).into_data().try_into_vec::<f32>().expect("f32 tensor")
    }

    /// Initial weights `[M, J]` at `points` (another resolution's vertices), interpolated on
    /// the run's template.
    pub fn initial_weights_at(&self, points: &[Vec3]) -> anyhow::Result<Vec<f32>> {
        Ok(vinecs::weight_transfer::transfer_weights(
            &self.character.template,
            &self.character.weights,
            self.character.joints,
            points,
        )?)
    }

    /// The template posed with the initial weights.
    pub fn pose_initial(&self, pose: &FramePose) -> Vec<Vec3> {
        vinecs::lbs::linear_blend_skinning(&self.character.template.positions, &self.character.weights, &pose.affines)
    }
}

/// The capture's template at about `target` vertices (the resolutions a run is queried at).
pub fn template_at(capture: &Capture, target: usize) -> anyhow::Result<TriMesh> {
    let raw = capture
        .template()?
        .ok_or_else(|| anyhow::anyhow!("{}: the capture has no template", capture.template_path().display()))?;
    let mut mesh = weld(&raw).mesh;
    while mesh.vertex_count() < target {
        mesh = mesh.subdivided();
    }
    Ok(decimate(&mesh, target).mesh)
}
