//! Motion offsets learned from silhouettes: on a capture whose surfaces the initial skinning
//! cannot follow (dual-quaternion deformation, skinned here with bone heat's weights), the
//! offsets stage must lower the silhouette loss by moving its network, the run must keep the
//! network, and the same run without it must pose as the skinning alone.

use std::path::Path;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{Deformation, GeneratorOptions, generate};
use vinecs_models::ComputeDevice;
use vinecs_train::config::{LossTerm, StageConfig, TrainConfig};
use vinecs_train::data::{frame_pose, motion_window};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::loss_log::{LossRecord, parse_losses_csv};
use vinecs_train::model::Variant;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::run_dir::RunDir;
use vinecs_train::stage::Stage;

fn capture(dir: &Path) -> std::path::PathBuf {
    let options = GeneratorOptions {
        views: 4,
        resolution: 128,
        train_frames: 8,
        test_frames: 2,
        deform: Deformation::Dqs,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    dir.to_path_buf()
}

/// The offsets stage's losses of a run on `data` with the offsets stepping at `rate` (the
/// skinning stages have no iterations, so it starts from the initial weights).
fn offsets_run(data: &Path, out: &Path, rate: f64) -> Vec<LossRecord> {
    let mut config = TrainConfig {
        vertices: 1200,
        views_per_iteration: 2,
        skinning: StageConfig::new(0, 1e-3),
        refinement: StageConfig::new(0, 1e-3),
        ..TrainConfig::default()
    };
    config.motion_offsets.enabled = true;
    config.motion_offsets.fit = StageConfig { iterations: 120, learning_rate: rate, decay: 0.3 };
    let options = TrainOptions {
        variant: Variant::NoRend,
        device: ComputeDevice::default_compiled(),
        cache_bytes: 1 << 28,
        ..TrainOptions::new(data, out, config)
    };
    run_training(&options).unwrap();
    let losses = parse_losses_csv(&RunDir::new(out).losses_csv()).unwrap();
    losses.into_iter().filter(|r| r.stage == Stage::Offsets).collect()
}

#[test]
fn the_offsets_stage_lowers_the_silhouette_loss_and_the_run_keeps_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = capture(&dir.path().join("capture"));
    let out = dir.path().join("run");
    let learned = offsets_run(&data, &out, 3e-3);
    // The same frames and views in every iteration (one seed), with steps too small to move
    // anything: what the silhouettes are without learning.
    let still = offsets_run(&data, &dir.path().join("still"), 1e-9);
    assert_eq!(learned.len(), 120, "the offsets stage runs its iterations");
    let last = |rows: &[LossRecord]| rows[100..].iter().map(|r| r.term(LossTerm::Silhouette)).sum::<f32>() / 20.0;
    let (without, with) = (last(&still), last(&learned));
    println!("silhouette over the last 20 iterations: {without:.4e} without learning, {with:.4e} with");
    assert!(with < 0.85 * without, "the offsets did not lower the silhouette loss: {without} -> {with}");
    assert!(learned.iter().all(|r| r.update_ratio.is_finite()) && learned[60].gradient_norm > 0.0);

    // The run keeps the network; without it the run poses as its skinning alone.
    let capture = Capture::open(&data).unwrap();
    let run = LoadedRun::open(&out, &capture).unwrap();
    let alone = run.without_motion_offsets().expect("the run has motion offsets");
    // Each split is a clip of its own (the generator's test motion starts anew): the test
    // split's first frame has no past, its second only the first; a training frame has its two.
    let window = |f: u32| motion_window(&capture, f, capture.pose(f).unwrap()).map(|p| p.clone());
    let (first, second) = (capture.subject.test[0], capture.subject.test[1]);
    let pose_of = |f: u32| capture.pose(f).unwrap().clone();
    assert_eq!(window(first), [pose_of(first), pose_of(first), pose_of(first)]);
    assert_eq!(window(second), [pose_of(second), pose_of(first), pose_of(first)]);
    assert_eq!(window(5), [pose_of(5), pose_of(4), pose_of(3)]);
    // The test split's last frame: its first has no past in the split, so no motion.
    let frame = *capture.subject.test.last().unwrap();
    let pose = frame_pose(&capture, frame, capture.pose(frame).unwrap());
    let (with, without) = (run.pose(&pose), alone.pose(&pose));
    let moved = with.iter().zip(&without).map(|(a, b)| a.distance(*b)).fold(0.0f32, f32::max);
    assert!(moved > 1e-4, "the learned offsets move no vertex ({moved} m)");
    let initial = run.pose_initial(&pose);
    let skinning = without.iter().zip(&initial).map(|(a, b)| a.distance(*b)).fold(0.0f32, f32::max);
    assert!(skinning < 1e-3, "with no skinning iterations the skinning alone is the initial weights' ({skinning} m)");
}
