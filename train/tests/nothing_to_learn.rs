//! Steps and stages with nothing to learn never panic: a configuration whose rendering weight
//! is 0 skips the appearance stages with a warning, and a capture whose masks are all empty
//! trains to the end, skipping the steps that see no foreground.

use std::path::Path;

use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, generate};
use vinecs_train::config::{LossWeights, StageConfig, TrainConfig};
use vinecs_train::run::{TrainOptions, run_training};

fn small_capture(dir: &Path) {
    let options =
        GeneratorOptions { views: 3, resolution: 64, train_frames: 3, test_frames: 1, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
}

fn short(losses: LossWeights) -> TrainConfig {
    let stage = |iterations| StageConfig::new(iterations, 1e-3);
    TrainConfig {
        vertices: 800,
        skinning: stage(3),
        albedo: stage(2),
        shadow: stage(2),
        refinement: stage(2),
        losses,
        ..TrainConfig::default()
    }
}

#[test]
fn zero_rendering_weight_skips_the_appearance_stages() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    let config = short(LossWeights { rendering: 0.0, ..LossWeights::default() });
    let summary = run_training(&TrainOptions::new(&data, &dir.path().join("run"), config)).unwrap();
    let iterations: Vec<(String, usize)> = summary.stages.iter().map(|s| (s.name.clone(), s.iterations)).collect();
    assert_eq!(
        iterations,
        [
            ("skinning".to_string(), 3),
            ("albedo".to_string(), 0),
            ("shadow".to_string(), 0),
            ("refinement".to_string(), 2)
        ]
    );
}

#[test]
fn empty_masks_train_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    for camera in std::fs::read_dir(data.join("masks")).unwrap() {
        for mask in std::fs::read_dir(camera.unwrap().path()).unwrap() {
            let path = mask.unwrap().path();
            let (w, h) = image::image_dimensions(&path).unwrap();
            image::GrayImage::new(w, h).save(&path).unwrap();
        }
    }
    let summary =
        run_training(&TrainOptions::new(&data, &dir.path().join("run"), short(LossWeights::default()))).unwrap();
    assert_eq!(summary.stages.iter().map(|s| s.iterations).sum::<usize>(), 9);
    // The appearance stages see no foreground pixel at all: each of their 4 steps is skipped
    // (and warned about); the silhouette still reaches the network in the other stages.
    assert_eq!(summary.skipped_steps, 4);
}

/// A run refused while preparing its character (here: initial weights from a missing file)
/// writes nothing into its folder, so the corrected command runs there without `--resume`.
#[test]
fn a_refused_preparation_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    let out = dir.path().join("run");
    let mut options = TrainOptions::new(&data, &out, short(LossWeights::default()));
    options.initial_weights = Some(dir.path().join("missing.npy"));
    let err = run_training(&options).unwrap_err().to_string();
    assert!(err.contains("missing.npy"), "{err}");
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none(), "the refused run left files");
    options.initial_weights = None;
    run_training(&options).unwrap();
}
