//! The albedo stage's iteration on the default capture with the shipped configuration, the
//! canonical frame's pixels computed once (`CanonicalPixels`, what training runs) against
//! posing, rasterising and shading the frame again each iteration (`Trainer::posed_losses`), in
//! alternating rounds in one process: medians per iteration and their ratio, and the one-time
//! cost of the cache. Loss and backward pass, without the optimiser step (the same in both).
//!
//! cargo bench --workspace --bench albedo_stage

use std::time::Instant;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::ensure_default_capture;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::run::{TrainOptions, run_training, with_run_trainer};
use vinecs_train::run_dir::RunDir;
use vinecs_train::stage::Stage;

const ROUNDS: usize = 5;
const ITERATIONS: usize = 20;

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let data = ensure_default_capture(true)?;
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("run");
    // A run of one iteration per stage: the shipped shapes (template, views, pixels, networks).
    let one = || StageConfig::new(1, 1e-3);
    let config =
        TrainConfig { skinning: one(), albedo: one(), shadow: one(), refinement: one(), ..TrainConfig::default() };
    // On a thread of rayon's pool, as the binaries run (`vinecs_datasets::cli::run_main`).
    rayon::scope(|_| run_training(&TrainOptions { progress: false, ..TrainOptions::new(&data, &out, config) }))?;
    let capture = Capture::open(&data)?;
    rayon::scope(|_| {
        with_run_trainer(&RunDir::new(&out), &capture, 2 << 30, |trainer, model| {
            // Reads every view once, so that neither side pays for the disk.
            for i in 0..4 {
                trainer.posed_losses(&model, Stage::Albedo, i)?;
            }
            let started = Instant::now();
            trainer.iteration_losses(&model, Stage::Albedo, 0)?;
            let once = started.elapsed().as_secs_f64();
            let time = |losses: &dyn Fn(usize) -> anyhow::Result<()>, round: usize| -> anyhow::Result<f64> {
                let started = Instant::now();
                for i in 0..ITERATIONS {
                    losses(round * ITERATIONS + i)?;
                }
                Ok(started.elapsed().as_secs_f64() / ITERATIONS as f64)
            };
            let posed = |i| {
                let _ = trainer.posed_losses(&model, Stage::Albedo, i)?.0.backward();
                Ok(())
            };
            let from_cache = |i| {
                let _ = trainer.iteration_losses(&model, Stage::Albedo, i)?.0.backward();
                Ok(())
            };
            let (mut cached, mut uncached) = (Vec::new(), Vec::new());
            for round in 0..ROUNDS {
                uncached.push(time(&posed, round)?);
                cached.push(time(&from_cache, round)?);
            }
            let (c, u) = (median(cached), median(uncached));
            println!(
                "albedo stage iteration (loss + backward), median of {ROUNDS} rounds of {ITERATIONS}: \
                 posed each iteration {:.1} ms, pixels computed once {:.1} ms ({:.2} x as fast); \
                 computing them once took {:.0} ms",
                u * 1e3,
                c * 1e3,
                u / c,
                once * 1e3
            );
            Ok(())
        })
    })
}
