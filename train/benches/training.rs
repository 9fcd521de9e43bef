//! Full default training (the `train` binary with no arguments: default capture, default
//! configuration, ndarray) into a temporary run directory; prints the wall time of every
//! stage from `train_summary.json` and the total against the 10-minute goal.
//!
//! cargo bench --workspace --bench training

use vinecs_datasets::default_capture::ensure_default_capture;
use vinecs_models::ComputeDevice;
use vinecs_train::config::TrainConfig;
use vinecs_train::model::Variant;
use vinecs_train::run::{TrainOptions, run_training};

fn main() {
    let data = ensure_default_capture(true).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let options = TrainOptions {
        data,
        out: dir.path().join("run"),
        config: TrainConfig::default(),
        config_given: false,
        resume: false,
        variant: Variant::Full,
        views: None,
        device: ComputeDevice::default_compiled(),
        key: None,
        progress: true,
        cache_bytes: 2 << 30,
        initial_weights: None,
        reconstruct_frame: None,
    };
    // On a thread of rayon's pool, as the binary runs (`vinecs_datasets::cli::run_main`).
    let summary = rayon::scope(|_| run_training(&options)).unwrap();
    for stage in &summary.stages {
        println!(
            "{:>10}: {:4} iterations, {:6.1} s ({:.3} s per iteration)",
            stage.name,
            stage.iterations,
            stage.seconds,
            stage.seconds / stage.iterations.max(1) as f64
        );
    }
    println!(
        "total: {:.1} s for {} iterations on {} ({:.0}% of the 600 s goal)",
        summary.total_seconds,
        summary.total_iterations,
        summary.backend,
        100.0 * summary.total_seconds / 600.0
    );
}
