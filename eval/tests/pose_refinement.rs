//! Pose refinement must refine: on a generated capture whose training poses were perturbed
//! as a tracker gets them wrong (`perturb`), the `poses` stage alone (with the initial
//! weights) must bring the training poses closer to the truth, at the joints and at the root,
//! the `refit` after stage 1 must run, and the run must keep them (`refined_motion.json`) for `eval` to measure. Test-time fitting
//! (`eval --fit-test-poses`) must do the same for perturbed test poses with the run frozen.

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, MotionSource, generate};
use vinecs_datasets::perturb::{PerturbOptions, perturb_capture, read_perturbation};
use vinecs_eval::pose_error::{pose_error_report, pose_errors};
use vinecs_train::batch_losses::PosesSkinning;
use vinecs_train::config::{PoseRefinementConfig, StageConfig, TrainConfig};
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::run_dir::RunDir;
use vinecs_train::stage::Stage;
use vinecs_train::test_pose_fitting::fit_test_poses;

#[test]
fn the_poses_stage_brings_perturbed_training_poses_closer_to_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let exact = dir.path().join("exact");
    let options = GeneratorOptions {
        views: 6,
        resolution: 128,
        train_frames: 6,
        test_frames: 3,
        motion: MotionSource::Random,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, &exact, false).unwrap();
    let noisy = dir.path().join("noisy");
    let noise = PerturbOptions {
        pose_noise_degrees: 4.0,
        root_noise_meters: 0.02,
        mask_noise_pixels: 0.0,
        pose_noise_frames: 0.0,
        seed: 3,
        test_poses: true,
    };
    perturb_capture(&exact, &noisy, &noise).unwrap();
    let config = TrainConfig {
        vertices: 1500,
        views_per_iteration: 6,
        skinning: StageConfig::new(0, 1e-3),
        albedo: StageConfig::new(0, 1e-3),
        shadow: StageConfig::new(0, 1e-3),
        refinement: StageConfig::new(0, 1e-3),
        pose_refinement: PoseRefinementConfig {
            enabled: true,
            fit: StageConfig { iterations: 80, ..PoseRefinementConfig::default().fit },
            refit: StageConfig { iterations: 10, ..PoseRefinementConfig::default().refit },
            ..PoseRefinementConfig::default()
        },
        ..TrainConfig::default()
    };
    let out = dir.path().join("run");
    let summary = run_training(&TrainOptions::new(&noisy, &out, config)).unwrap();
    let stages: Vec<&str> = summary.stages.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(stages, ["poses", "skinning", "refit", "albedo", "shadow", "refinement"]);
    assert_eq!(summary.stages[2].iterations, 10, "the refit ran with the learned skinning");
    let capture = Capture::open(&noisy).unwrap();
    let report =
        pose_error_report(&capture, &RunDir::new(&out)).unwrap().expect("the perturbed capture knows its truth");
    let refined = report.refined.expect("the run refined its poses");
    println!(
        "rotation error {:.2} -> {:.2} deg, root {:.2} -> {:.2} cm",
        report.tracked.mean_rotation_degrees,
        refined.mean_rotation_degrees,
        report.tracked.root_translation_cm,
        refined.root_translation_cm
    );
    assert!(
        refined.mean_rotation_degrees < 0.85 * report.tracked.mean_rotation_degrees,
        "rotation error {:.2} -> {:.2} deg",
        report.tracked.mean_rotation_degrees,
        refined.mean_rotation_degrees
    );
    assert!(
        refined.root_translation_cm < 0.7 * report.tracked.root_translation_cm,
        "root error {:.2} -> {:.2} cm",
        report.tracked.root_translation_cm,
        refined.root_translation_cm
    );
    // The log shows the corrections growing and the silhouettes improving.
    let losses = parse_losses_csv(&RunDir::new(&out).losses_csv()).unwrap();
    let poses: Vec<_> = losses.iter().filter(|r| r.stage == Stage::Poses).collect();
    assert!(poses.last().unwrap().pose_correction > 0.5, "{:?}", poses.last());
    let mean = |rows: &[&vinecs_train::loss_log::LossRecord]| {
        rows.iter().map(|r| r.term(vinecs_train::config::LossTerm::Silhouette)).sum::<f32>() / rows.len() as f32
    };
    assert!(mean(&poses[poses.len() - 10..]) < 0.7 * mean(&poses[..10]), "silhouette did not improve");
    assert!(RunDir::new(&out).pose_corrections_png().exists());

    // The test poses, perturbed alike, fitted with the trained run frozen.
    let (_, truth) = read_perturbation(&capture).unwrap().unwrap();
    let test = &capture.subject.test;
    let given = pose_errors(&capture, test, &capture.motion, &truth).unwrap();
    for skinning in [PosesSkinning::Model, PosesSkinning::Initial] {
        let fitted = fit_test_poses(&RunDir::new(&out), &capture, skinning, false).unwrap();
        assert_eq!(fitted.keys().copied().collect::<Vec<_>>(), *test);
        let after = pose_errors(&capture, test, &fitted, &truth).unwrap();
        println!(
            "{skinning:?}: test poses {:.2} -> {:.2} deg, root {:.2} -> {:.2} cm",
            given.mean_rotation_degrees,
            after.mean_rotation_degrees,
            given.root_translation_cm,
            after.root_translation_cm
        );
        assert!(
            after.mean_rotation_degrees < 0.85 * given.mean_rotation_degrees,
            "{skinning:?}: test rotation error {:.2} -> {:.2} deg",
            given.mean_rotation_degrees,
            after.mean_rotation_degrees
        );
        assert!(after.root_translation_cm < 0.7 * given.root_translation_cm, "{skinning:?}: {after:?}");
    }
}
