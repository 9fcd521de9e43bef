//! The run directory, the contract between `train` and `eval`:
//!
//! ```text
//! RUN/config.toml          resolved training configuration
//! RUN/model.json           variant and network sizes (rebuilds the networks)
//! RUN/run.json             capture path, device, variant, training cameras
//! RUN/character/           the prepared template (template.obj, weights.npy, ...)
//! RUN/checkpoint/          the latest checkpoint (state.json, networks, optimiser, losses.csv)
//! RUN/skinning.bpk, RUN/albedo_net.bpk, RUN/shadow_net.bpk   final networks (burnpack)
//! RUN/losses.csv, RUN/losses.png, RUN/train_summary.json
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::character_dir::CharacterDir;
use crate::model::Variant;

pub struct RunDir {
    pub root: PathBuf,
}

/// What a run was trained on (`run.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunInfo {
    /// The capture, absolute (in runs of earlier builds, as given: relative to the folder
    /// `train` ran in).
    pub capture: PathBuf,
    /// The capture relative to the run folder, where both lie under one root: followed first
    /// ([`RunInfo::capture_path`]), so that a run and its capture moved or copied together
    /// still find each other.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub capture_from_run: Option<PathBuf>,
    pub subject: String,
    pub device: String,
    pub variant: Variant,
    /// Indices of the cameras used for training (all unless `--views`).
    pub cameras: Vec<usize>,
    /// Identifies the capture independently of where it lies: see [`capture_fingerprint`].
    pub capture_fingerprint: String,
}

impl RunInfo {
    /// The capture of the run in `run`: beside it where `capture_from_run` finds one, else
    /// `capture`.
    pub fn capture_path(&self, run: &Path) -> PathBuf {
        match &self.capture_from_run {
            Some(relative) if run.join(relative).join("subject.json").is_file() => run.join(relative),
            _ => self.capture.clone(),
        }
    }
}

/// `to` relative to the folder `from` (both absolute, without `..`), when they share a root.
pub fn relative_path(from: &Path, to: &Path) -> Option<PathBuf> {
    use std::path::Component;
    let plain = |p: &Path| {
        p.components().all(|c| matches!(c, Component::RootDir | Component::Prefix(_) | Component::Normal(_)))
    };
    if !from.is_absolute() || !to.is_absolute() || !plain(from) || !plain(to) {
        return None;
    }
    let (from, to): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut relative: PathBuf = std::iter::repeat_n(Component::ParentDir, from.len() - common).collect();
    relative.extend(&to[common..]);
    Some(if relative.as_os_str().is_empty() { PathBuf::from(".") } else { relative })
}

/// An error unless `info` (a run's `run.json`, at `path`) was trained on `capture`.
pub fn check_same_capture(info: &RunInfo, path: &Path, capture: &vinecs_datasets::Capture) -> anyhow::Result<()> {
    anyhow::ensure!(
        info.capture_fingerprint == capture_fingerprint(capture),
        "{}: the run was trained on another capture ({}, subject `{}`) than {} (subject `{}`): subject, skeleton or cameras differ",
        path.display(),
        info.capture.display(),
        info.subject,
        capture.root.display(),
        capture.subject.name
    );
    Ok(())
}

/// Subject name, skeleton (joint names, parents, offsets to 0.1 mm) and camera names of a
/// capture, hashed: two folders with the same fingerprint hold the same actor, rig and
/// skeleton, so a run trained on one can be evaluated on the other.
pub fn capture_fingerprint(capture: &vinecs_datasets::Capture) -> String {
    use std::hash::{Hash, Hasher};
    // FNV-1a: stable across runs and platforms, unlike std's randomly keyed hasher.
    struct Fnv(u64);
    impl Hasher for Fnv {
        fn finish(&self) -> u64 {
            self.0
        }
        fn write(&mut self, bytes: &[u8]) {
            for b in bytes {
                self.0 = (self.0 ^ *b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    capture.subject.name.hash(&mut h);
    for joint in &capture.skeleton.joints {
        joint.name.hash(&mut h);
        joint.parent.hash(&mut h);
        joint.offset.to_array().map(|x| (x * 1e4).round() as i64).hash(&mut h);
    }
    for camera in &capture.cameras {
        camera.name.hash(&mut h);
    }
    format!("{:016x}", h.finish())
}

/// Seconds and final loss terms of one stage.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct StageSummary {
    pub name: String,
    pub iterations: usize,
    pub seconds: f64,
    pub final_losses: Option<crate::loss_log::LossRecord>,
}

/// `train_summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrainSummary {
    pub backend: String,
    pub variant: Variant,
    pub stages: Vec<StageSummary>,
    pub total_seconds: f64,
    pub total_iterations: usize,
    pub resumed: bool,
    /// Steps the run skipped (before a resume too, since states record them) because no loss term they saw depended
    /// on the network: empty masks, or no covered foreground pixel in the sampled views.
    #[serde(default)]
    pub skipped_steps: usize,
    /// How far stage 1's template offsets moved the template, when it was refined.
    #[serde(default)]
    pub template_refinement: Option<crate::template_refinement::RefinementReport>,
    /// Mean angle, degrees, of the training poses' corrections, when they were refined.
    #[serde(default)]
    pub mean_pose_correction_degrees: Option<f32>,
}

impl RunDir {
    pub fn new(root: &Path) -> RunDir {
        RunDir { root: root.to_path_buf() }
    }
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }
    pub fn model(&self) -> PathBuf {
        self.root.join("model.json")
    }
    pub fn info(&self) -> PathBuf {
        self.root.join("run.json")
    }
    pub fn character(&self) -> CharacterDir {
        CharacterDir { root: self.root.join("character") }
    }
    pub fn checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint")
    }
    pub fn losses_csv(&self) -> PathBuf {
        self.root.join("losses.csv")
    }
    pub fn losses_png(&self) -> PathBuf {
        self.root.join("losses.png")
    }
    pub fn summary(&self) -> PathBuf {
        self.root.join("train_summary.json")
    }
    /// The training frames' refined poses, in the format of a capture's `motion.json`.
    pub fn refined_motion(&self) -> PathBuf {
        self.root.join("refined_motion.json")
    }
    pub fn pose_corrections_png(&self) -> PathBuf {
        self.root.join("pose_corrections.png")
    }
    /// True once training has written its final networks.
    pub fn is_complete(&self) -> bool {
        self.summary().exists()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn relative_paths_lead_from_the_run_to_the_capture() {
        let relative = |a: &str, b: &str| super::relative_path(a.as_ref(), b.as_ref()).map(|p| p.display().to_string());
        assert_eq!(relative("/w/runs/a", "/w/captures/x").as_deref(), Some("../../captures/x"));
        assert_eq!(relative("/w/run", "/w/run/capture").as_deref(), Some("capture"));
        assert_eq!(relative("/w", "/w").as_deref(), Some("."));
        assert_eq!(relative("/w/../run", "/w/capture"), None);
        assert_eq!(relative("run", "/w/capture"), None);
    }
}
