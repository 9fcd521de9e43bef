//! A short trained run on the default capture for the export tests.

use std::path::Path;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::ensure_default_capture;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::run::{TrainOptions, run_training};

/// Trains `iterations` (skinning, albedo, shadow) with large steps, so that no network is at
/// its initialisation (SkinNet's and ShadowNet's last layers start at zero).
pub fn trained_run(out: &Path, iterations: [usize; 3]) -> (Capture, LoadedRun) {
    let data = ensure_default_capture(false).unwrap();
    let config = TrainConfig {
        skinning: StageConfig::new(iterations[0], 3e-3),
        albedo: StageConfig::new(iterations[1], 1e-2),
        shadow: StageConfig::new(iterations[2], 1e-2),
        refinement: StageConfig::new(0, 1e-3),
        ..TrainConfig::default()
    };
    run_training(&TrainOptions::new(&data, out, config)).unwrap();
    let capture = Capture::open(&data).unwrap();
    let run = LoadedRun::open(out, &capture).unwrap();
    (capture, run)
}
