//! `loss-probe`: every skinning-stage loss term over all training frames and cameras, at the
//! initial (bone-heat) weights and at given weights, such as a generated capture's true ones.
//! The truth must score better on every data term; a term that prefers the initial weights
//! holds training back.
//!
//! cargo run --release --bin loss-probe -- [--data DIR] [--weights FILE] [--config FILE]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::weights_file::read_weights_onto;
use vinecs_datasets::{Capture, default_capture};
use vinecs_models::ComputeDevice;
use vinecs_train::character::TrainingCharacter;
use vinecs_train::config::TrainConfig;
use vinecs_train::data::ViewCache;
use vinecs_train::model::{ModelSpec, Variant};
use vinecs_train::prepare::{PrepareOptions, prepare};
use vinecs_train::probe::{ProbedLosses, probe_losses};
use vinecs_train::trainer::Trainer;

#[derive(Parser, Debug)]
#[command(about = "Every loss term at the initial and at given weights, over all training frames and cameras")]
struct Args {
    /// Capture folder; the default capture when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Weights [V, J] (float32 .npy) on the capture template's vertices; the capture's
    /// template/weights.npy (written by make-dataset) when omitted.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Training configuration (vertex count, silhouette settings, frames per batch).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Also write the table as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let data = default_capture::data_or_default(args.data.as_deref(), true)?;
    let capture = Capture::open(&data)?;
    let config = match &args.config {
        Some(path) => TrainConfig::read(path)?,
        None => TrainConfig::default(),
    };
    let weights_path = args.weights.clone().unwrap_or_else(|| data.join(vinecs_datasets::generator::TEMPLATE_WEIGHTS));
    anyhow::ensure!(
        weights_path.exists(),
        "{}: no weights to probe; pass --weights FILE (a [V, J] .npy on the template's vertices)",
        weights_path.display()
    );
    let dir = tempfile::tempdir()?;
    let options = PrepareOptions { vertices: config.vertices, ..PrepareOptions::default() };
    prepare(&capture, &options)?.write(dir.path(), &capture, &options)?;
    let character = TrainingCharacter::read(dir.path(), capture.skeleton.len())?;
    let template = capture.template()?.expect("prepare needs the template");
    let given = read_weights_onto(&weights_path, &template, character.joints, &character.template.positions)?;

    let device = ComputeDevice::default_compiled().burn_device()?;
    let cameras: Vec<(usize, vinecs::Camera)> = capture.cameras.iter().cloned().enumerate().collect();
    let views = ViewCache::new(&capture, 2 << 30);
    let spec = ModelSpec::new(&config, Variant::Static, &character.template, character.joints);
    let trainer = Trainer::new(&config, device, character.clone(), &capture, cameras, &views, &spec.skin_net.encoding);
    let rows: Vec<(String, ProbedLosses)> = vec![
        ("initial (bone heat)".to_string(), probe_losses(&trainer, &spec, &character.weights)?),
        (format!("given ({})", weights_path.display()), probe_losses(&trainer, &spec, &given)?),
    ];
    println!(
        "{} training frames x {} cameras, {} vertices",
        trainer.sampler().frames.len(),
        trainer.sampler().cameras.len(),
        character.template.vertex_count()
    );
    println!(
        "{:<40} {:>12} {:>16} {:>16} {:>12} {:>12}",
        "weights", "silhouette", "laplacian plain", "laplacian vs W0", "geodesic", "part"
    );
    for (name, p) in &rows {
        println!(
            "{name:<40} {:>12.5} {:>16.5} {:>16.5} {:>12.5} {:>12.5}",
            p.silhouette, p.laplacian_plain, p.laplacian_vs_initial, p.geodesic, p.part
        );
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)?)?;
    }
    Ok(())
}
