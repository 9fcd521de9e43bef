//! `export --format gltf`: the learned character as a rigged, animated GLB that Blender,
//! three.js, Unity, Unreal and Godot play without a network: 4-joint skinning plus K morph
//! targets baked from the learned model (see [`crate::skin_bake`]), and a JSON report of how far
//! the GLB is from the learned model, per frame, with K targets and with none.

use std::path::Path;

use anyhow::Context;
use glam::{Affine3A, Quat, Vec3};
use serde::Serialize;
use vinecs::skeleton::{Pose, axis_angle_to_quat};
use vinecs_datasets::Capture;
use vinecs_train::data::{clip_window, frame_pose, frame_pose_in_motion};
use vinecs_train::loaded_run::LoadedRun;

use vinecs_datasets::generator::render::srgb_to_linear;

use crate::glb::{GlbCharacter, write_glb};
use crate::onnx_export::albedo_colours;
use crate::skin_bake::{
    BakedPoser, Correctives, INFLUENCES, correctives, distances, fit_influence_weights, joint_matrices, top_influences,
};

/// Most morph targets an export may hold: mobile viewers fail past about 240, filament
/// stops at 256.
pub const MAX_TARGETS: usize = 200;

#[derive(Clone, Debug, Serialize)]
pub struct FrameError {
    pub frame: u32,
    /// `train`, `test` or `motion` (a frame of a given motion that is in neither split).
    pub split: String,
    pub mean_mm: f64,
    pub max_mm: f64,
    pub mean_mm_without_targets: f64,
    pub max_mm_without_targets: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct BakeReport {
    pub file: String,
    pub vertices: usize,
    pub joints: usize,
    pub targets: usize,
    pub animated_frames: usize,
    /// Mean over frames of the per-frame mean distance (mm) to the learned model, per split.
    pub summary: Vec<SplitSummary>,
    pub frames: Vec<FrameError>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SplitSummary {
    pub split: String,
    pub frames: usize,
    pub mean_mm: f64,
    pub max_mm: f64,
    pub mean_mm_without_targets: f64,
    pub max_mm_without_targets: f64,
}

/// The learned skinning as glTF evaluates it: 4 influences per vertex and K correctives.
pub struct BakedSkin {
    pub influences: Vec<[(u16, f32); INFLUENCES]>,
    pub correctives: Correctives,
}

/// Influences from the learned weights averaged over the capture's training frames, and K
/// targets from the correctives of those frames.
pub fn bake_skin(run: &LoadedRun, capture: &Capture, k: usize) -> anyhow::Result<BakedSkin> {
    let rest = &run.character.template.positions;
    let j = run.character.joints;
    let canonical = capture.canonical_pose();
    let train: Vec<(u32, Pose)> =
        capture.subject.train.iter().map(|&f| (f, capture.pose(f).expect("split frames have poses").clone())).collect();
    let mut mean = vec![0.0f32; rest.len() * j];
    for (frame, pose) in &train {
        for (m, w) in mean.iter_mut().zip(run.weights(&frame_pose(capture, *frame, pose))) {
            *m += w / train.len() as f32;
        }
    }
    let frames: Vec<(Vec<Affine3A>, Vec<Vec3>)> = train
        .iter()
        .map(|(frame, pose)| {
            (joint_matrices(&capture.skeleton, canonical, pose), run.pose(&frame_pose(capture, *frame, pose)))
        })
        .collect();
    let influences = fit_influence_weights(rest, &top_influences(&mean, j), &frames);
    let training_correctives: Vec<Vec<Vec3>> =
        frames.iter().map(|(transforms, learned)| correctives(rest, &influences, transforms, learned)).collect();
    Ok(BakedSkin { influences, correctives: Correctives::fit(&training_correctives, k)? })
}

/// Bakes `run` on `motion` (frame numbers and poses; the capture's training and test frames
/// when `None`) with `k` morph targets into `file`; returns the report, also written beside
/// the file as `FILE.report.json`.
pub fn export_gltf(
    run: &LoadedRun,
    capture: &Capture,
    motion: Option<&[(u32, Pose)]>,
    k: usize,
    file: &Path,
) -> anyhow::Result<BakeReport> {
    anyhow::ensure!(
        k <= MAX_TARGETS,
        "--targets {k}: at most {MAX_TARGETS} morph targets (viewers fail past about 240)"
    );
    anyhow::ensure!(!file.is_dir(), "{}: --out is a folder; expected the .glb file to write", file.display());
    let template = &run.character.template;
    let rest = &template.positions;
    let j = run.character.joints;
    let canonical = capture.canonical_pose();
    let BakedSkin { influences, correctives: baked } = bake_skin(run, capture, k)?;

    let default_motion: Vec<(u32, Pose)>;
    let motion = match motion {
        Some(m) => m,
        None => {
            let mut frames: Vec<u32> = capture.subject.train.iter().chain(&capture.subject.test).copied().collect();
            frames.sort_unstable();
            default_motion =
                frames.iter().map(|&f| (f, capture.pose(f).expect("split frames have poses").clone())).collect();
            &default_motion
        }
    };
    let mut sorted: Vec<&(u32, Pose)> = motion.iter().collect();
    sorted.sort_by_key(|(f, _)| *f);
    anyhow::ensure!(!sorted.is_empty(), "the motion has no frames");
    // The learned surface of an animated frame follows the clip's own motion (the motion
    // offsets see the two frames before it), a test frame outside the clip the capture's.
    let clip: Vec<&Pose> = sorted.iter().map(|(_, p)| p).collect();
    let learned = |index: usize, frame: u32, pose: &Pose| match index < clip.len() {
        true => run.pose(&frame_pose_in_motion(capture, frame, clip_window(&clip, index))),
        false => run.pose(&frame_pose(capture, frame, pose)),
    };

    // Coefficients and errors of every animated frame, and of the test frames in any case.
    let split_of = |f: u32| {
        if capture.subject.train.contains(&f) {
            "train"
        } else if capture.subject.test.contains(&f) {
            "test"
        } else {
            "motion"
        }
    };
    let mut frames = Vec::new();
    let mut coefficients_of = Vec::new();
    let test: Vec<(u32, Pose)> =
        capture.subject.test.iter().map(|&f| (f, capture.pose(f).expect("split frames have poses").clone())).collect();
    let reported: Vec<&(u32, Pose)> =
        sorted.iter().copied().chain(test.iter().filter(|(f, _)| !sorted.iter().any(|(g, _)| g == f))).collect();
    let with_targets = BakedPoser::new(rest, &influences, &baked);
    let without_targets = BakedPoser::new(rest, &influences, &Correctives { targets: Vec::new() });
    for (index, (frame, pose)) in reported.iter().enumerate() {
        let transforms = joint_matrices(&capture.skeleton, canonical, pose);
        let target = learned(index, *frame, pose);
        let coefficients = baked.coefficients(&correctives(rest, &influences, &transforms, &target));
        let (mean_m, max_m) = distances(&with_targets.pose(&coefficients, &transforms), &target);
        let (mean0, max0) = distances(&without_targets.pose(&[], &transforms), &target);
        frames.push(FrameError {
            frame: *frame,
            split: split_of(*frame).into(),
            mean_mm: mean_m * 1e3,
            max_mm: max_m * 1e3,
            mean_mm_without_targets: mean0 * 1e3,
            max_mm_without_targets: max0 * 1e3,
        });
        if index < sorted.len() {
            coefficients_of.push(coefficients);
        }
    }

    let first = sorted[0].0;
    let fps = capture.subject.fps;
    let rest_local: Vec<(Vec3, Quat)> =
        capture.skeleton.joints.iter().map(|joint| (joint.offset, joint.rest_rotation)).collect();
    let normals = {
        let mut mesh = template.clone();
        mesh.compute_normals();
        mesh.normals.expect("computed")
    };
    // glTF's COLOR_0 is linear; AlbedoNet predicts the images' sRGB values.
    let colors: Vec<Vec3> =
        albedo_colours(run).iter().map(|c| c.clamp(Vec3::ZERO, Vec3::ONE).map(srgb_to_linear)).collect();
    let character = GlbCharacter {
        name: &capture.subject.name,
        positions: rest,
        normals: &normals,
        colors: &colors,
        faces: &template.faces,
        influences: &influences,
        joint_names: capture.skeleton.joints.iter().map(|joint| joint.name.clone()).collect(),
        parents: capture.skeleton.joints.iter().map(|joint| joint.parent).collect(),
        rest: rest_local.clone(),
        inverse_bind: capture.skeleton.forward_kinematics(canonical).iter().map(|g| g.inverse()).collect(),
        targets: &baked.targets,
        target_names: (0..baked.len()).map(|t| format!("corrective_{t:03}")).collect(),
        times: sorted.iter().map(|(f, _)| (*f - first) as f32 / fps).collect(),
        rotations: sorted
            .iter()
            .map(|(_, pose)| {
                pose.rotations.iter().zip(&rest_local).map(|(r, (_, rest))| *rest * axis_angle_to_quat(*r)).collect()
            })
            .collect(),
        root_translations: sorted.iter().map(|(_, pose)| pose.root_translation).collect(),
        morph_weights: coefficients_of,
    };
    if let Some(parent) = file.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("{}: cannot create the directory", parent.display()))?;
    }
    if let Some(what) = character.first_non_finite() {
        anyhow::bail!(
            "{}: not written: {what} is not finite (damaged networks in {}, or a motion out of range)",
            file.display(),
            run.dir.display()
        );
    }
    vinecs_output::write_file_whole(file, &write_glb(&character))?;

    let summary = ["train", "test", "motion"]
        .iter()
        .filter_map(|split| {
            let of: Vec<&FrameError> = frames.iter().filter(|f| f.split == *split).collect();
            (!of.is_empty()).then(|| {
                let mean = |v: fn(&FrameError) -> f64| of.iter().map(|f| v(f)).sum::<f64>() / of.len() as f64;
                let max = |v: fn(&FrameError) -> f64| of.iter().map(|f| v(f)).fold(0.0, f64::max);
                SplitSummary {
                    split: split.to_string(),
                    frames: of.len(),
                    mean_mm: mean(|f| f.mean_mm),
                    max_mm: max(|f| f.max_mm),
                    mean_mm_without_targets: mean(|f| f.mean_mm_without_targets),
                    max_mm_without_targets: max(|f| f.max_mm_without_targets),
                }
            })
        })
        .collect();
    let report = BakeReport {
        file: file.display().to_string(),
        vertices: rest.len(),
        joints: j,
        targets: baked.len(),
        animated_frames: sorted.len(),
        summary,
        frames,
    };
    let report_path = file.with_extension("report.json");
    vinecs_output::write_file_whole(&report_path, (serde_json::to_string_pretty(&report)? + "\n").as_bytes())?;
    Ok(report)
}
