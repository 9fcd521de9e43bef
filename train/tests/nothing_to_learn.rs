//! Steps and stages with nothing to learn never panic: a configuration whose rendering weight
//! is 0 skips the appearance stages with a warning, a capture whose masks are empty in some
//! frames trains to the end, skipping the steps that see no foreground, and one whose masks
//! are all empty is refused before anything is written.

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

/// Sets the masks of every frame except `keep` to no foreground.
fn empty_masks(data: &Path, keep: Option<u32>) {
    for camera in std::fs::read_dir(data.join("masks")).unwrap() {
        for mask in std::fs::read_dir(camera.unwrap().path()).unwrap() {
            let path = mask.unwrap().path();
            if keep.is_some_and(|frame| path.ends_with(format!("{frame:06}.png"))) {
                continue;
            }
            let (w, h) = image::image_dimensions(&path).unwrap();
            image::GrayImage::new(w, h).save(&path).unwrap();
        }
    }
}

#[test]
fn empty_masks_train_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    // Only the canonical frame keeps its silhouettes: the other training frames' steps see
    // no foreground pixel in the appearance stages and are skipped (and warned about).
    empty_masks(&data, Some(0));
    // One frame per step, so that a step of the shadow stage can draw only an empty frame.
    let config =
        TrainConfig { frames_per_iteration: 1, shadow: StageConfig::new(6, 1e-3), ..short(LossWeights::default()) };
    let summary = run_training(&TrainOptions::new(&data, &dir.path().join("run"), config)).unwrap();
    assert_eq!(summary.stages.iter().map(|s| s.iterations).sum::<usize>(), 13);
    // Shadow steps that drew an empty frame are skipped (some must be, with this seed), and
    // fewer than half of the thirteen: the albedo stage sees the canonical frame only, and a
    // silhouette term is defined on an empty mask too.
    assert!((1..=6).contains(&summary.skipped_steps), "{} steps skipped", summary.skipped_steps);
}

/// With no foreground in any training view nothing can be learned: refused before the run
/// folder is written, naming a mask.
#[test]
fn every_mask_empty_is_refused_before_the_run_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    empty_masks(&data, None);
    let out = dir.path().join("run");
    let err = run_training(&TrainOptions::new(&data, &out, short(LossWeights::default()))).unwrap_err().to_string();
    assert!(err.contains("has a foreground pixel") && err.contains("masks/cam00/000000.png"), "{err}");
    assert!(!out.exists(), "the refused run left its folder");
}

/// Every training view is read before the run folder is written: an image that cannot be
/// decoded is refused first, not found at the iteration that samples it.
#[test]
fn an_unreadable_image_is_refused_before_the_run_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    small_capture(&data);
    let image = data.join("images/cam01/000002.png");
    let bytes = std::fs::read(&image).unwrap();
    std::fs::write(&image, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.path().join("run");
    let err = run_training(&TrainOptions::new(&data, &out, short(LossWeights::default()))).unwrap_err().to_string();
    assert!(err.contains("images/cam01/000002.png") && err.contains("decode"), "{err}");
    assert!(!out.exists(), "the refused run left its folder");
}
