//! How far a run's training poses are from the truth, where a capture knows it (a capture
//! perturbed by `perturb`, whose `truth/motion.json` holds the true poses): the mean rotation
//! error of every joint and the root translation error, of the tracked poses the capture
//! gives and of the run's refined poses (`refined_motion.json`) when it refined them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vinecs::Pose;
use vinecs_datasets::Capture;
use vinecs_datasets::perturb::{read_perturbation, rotation_error};
use vinecs_train::run_dir::RunDir;

/// Mean errors over the perturbed training frames.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseErrors {
    pub frames: usize,
    pub joints: Vec<String>,
    /// Per joint, degrees.
    pub rotation_degrees: Vec<f64>,
    /// Over all joints, degrees.
    pub mean_rotation_degrees: f64,
    pub root_translation_cm: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PoseErrorReport {
    pub tracked: PoseErrors,
    /// None when the run did not refine its poses.
    pub refined: Option<PoseErrors>,
}

/// The errors of `poses` against `truth` over `frames`.
pub fn pose_errors(
    capture: &Capture,
    frames: &[u32],
    poses: &BTreeMap<u32, Pose>,
    truth: &BTreeMap<u32, Pose>,
) -> anyhow::Result<PoseErrors> {
    let j = capture.skeleton.len();
    let (mut rotation, mut root) = (vec![0f64; j], 0f64);
    for frame in frames {
        let (Some(pose), Some(true_pose)) = (poses.get(frame), truth.get(frame)) else {
            anyhow::bail!("frame {frame}: no pose to compare with the truth");
        };
        for (k, (a, b)) in pose.rotations.iter().zip(&true_pose.rotations).enumerate() {
            rotation[k] += rotation_error(*a, *b).to_degrees() as f64;
        }
        root += pose.root_translation.distance(true_pose.root_translation) as f64 * 100.0;
    }
    let n = frames.len().max(1) as f64;
    let rotation_degrees: Vec<f64> = rotation.iter().map(|r| r / n).collect();
    Ok(PoseErrors {
        frames: frames.len(),
        joints: capture.skeleton.joints.iter().map(|j| j.name.clone()).collect(),
        mean_rotation_degrees: rotation_degrees.iter().sum::<f64>() / j.max(1) as f64,
        rotation_degrees,
        root_translation_cm: root / n,
    })
}

/// The report for `run` on `capture`, or None when the capture does not know its true poses.
pub fn pose_error_report(capture: &Capture, run: &RunDir) -> anyhow::Result<Option<PoseErrorReport>> {
    let Some((perturbation, truth)) = read_perturbation(capture)? else { return Ok(None) };
    let tracked = pose_errors(capture, &perturbation.frames, &capture.motion, &truth)?;
    let refined = match run.refined_motion().exists() {
        true => {
            let refined = vinecs_datasets::capture::read_motion(&run.refined_motion(), &capture.skeleton)?;
            Some(pose_errors(capture, &perturbation.frames, &refined, &truth)?)
        }
        false => None,
    };
    Ok(Some(PoseErrorReport { tracked, refined }))
}

/// The report's lines for the terminal.
pub fn summary_lines(report: &PoseErrorReport) -> String {
    let line = |name: &str, e: &PoseErrors| {
        format!(
            "{name:>14} training poses: rotation error {:.2} deg per joint on average (largest joint mean {:.2}), root {:.2} cm, over {} frames\n",
            e.mean_rotation_degrees,
            e.rotation_degrees.iter().copied().fold(0.0, f64::max),
            e.root_translation_cm,
            e.frames
        )
    };
    let mut text = line("tracked", &report.tracked);
    if let Some(refined) = &report.refined {
        text.push_str(&line("refined", refined));
    }
    text
}

/// `joint,tracked_degrees,refined_degrees` rows, the root translation last.
pub fn csv(report: &PoseErrorReport) -> String {
    let mut text = String::from("joint,tracked,refined\n");
    for (k, name) in report.tracked.joints.iter().enumerate() {
        let refined = report.refined.as_ref().map(|r| format!("{:.4}", r.rotation_degrees[k])).unwrap_or_default();
        text.push_str(&format!("{name},{:.4},{refined}\n", report.tracked.rotation_degrees[k]));
    }
    let refined = report.refined.as_ref().map(|r| format!("{:.4}", r.root_translation_cm)).unwrap_or_default();
    text.push_str(&format!("root_translation_cm,{:.4},{refined}\n", report.tracked.root_translation_cm));
    text
}
