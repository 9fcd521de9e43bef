//! `train`: learns a character from a multi-view capture (Sec. 3): prepares the canonical
//! character, then runs the four stages (SkinNet, AlbedoNet, ShadowNet, SkinNet with every
//! loss). With no arguments it trains the embedded default capture of CesiumMan into
//! `runs/cesiumman`.
//!
//! cargo run --release --bin train -- [--data DIR] [--out DIR] [--config FILE] [--resume]
//!     [--ablation static|no-rend|albedo-only|displacement] [--views K] [--device ndarray|wgpu]

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use clap::builder::{PossibleValue, TypedValueParser};
use vinecs_datasets::{KeyOptions, default_capture};
use vinecs_models::ComputeDevice;
use vinecs_train::config::{Supervision, TrainConfig};
use vinecs_train::model::Variant;
use vinecs_train::run::{TrainOptions, run_training};

#[derive(Parser, Debug)]
#[command(about = "Train VINECS on a multi-view capture (default: the embedded CesiumMan capture)")]
struct Args {
    /// Capture folder in the VINECS format (docs/DATASET.md); the default capture when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Run directory to create (or, with --resume, to continue).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Training configuration (TOML or JSON; fields left out keep their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    resume: bool,
    /// Train one of the ablation variants of Tab. 2 instead of the full method.
    #[arg(long, value_enum)]
    ablation: Option<Variant>,
    /// Train on K cameras only, evenly spread over the capture's.
    #[arg(long)]
    views: Option<usize>,
    /// Compute backend: ndarray (CPU) or wgpu (GPU, or Mesa's lavapipe on CPU-only machines);
    /// only the backends compiled into this build are offered.
    #[arg(long, default_value_t = ComputeDevice::default_compiled(), value_parser = DeviceParser)]
    device: ComputeDevice,
    /// Colour-keying tolerance (RGB distance, 0-255) for captures without masks/.
    #[arg(long, default_value_t = KeyOptions::default().tolerance)]
    key_tolerance: f32,
    /// Memory for cached silhouettes and images, in MiB.
    #[arg(long, default_value_t = 2048)]
    cache_mib: usize,
    /// Initial weights [V, J] (float32 .npy) on the vertices of the capture's template/mesh.obj,
    /// instead of bone heat (an artist's rig, another tool's skinning).
    #[arg(long)]
    initial_weights: Option<PathBuf>,
    /// What supervises the skinning: the images (the method), or ground-truth scans of the
    /// training frames (the upper bound; the capture needs gt/ for every training frame).
    /// Overrides the configuration's `supervision`.
    #[arg(long, value_enum)]
    supervision: Option<Supervision>,
}

/// `--device`: parsed by `ComputeDevice`'s `FromStr` (which says how to build a backend that
/// is missing), with only the compiled-in backends listed in `--help`.
#[derive(Clone)]
struct DeviceParser;

impl TypedValueParser for DeviceParser {
    type Value = ComputeDevice;

    fn parse_ref(&self, _: &clap::Command, _: Option<&clap::Arg>, value: &OsStr) -> Result<ComputeDevice, clap::Error> {
        let text = value.to_string_lossy();
        text.parse().map_err(|e| clap::Error::raw(clap::error::ErrorKind::InvalidValue, format!("--device: {e}\n")))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(ComputeDevice::compiled().into_iter().map(|device| PossibleValue::new(device.name()))))
    }
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let data = default_capture::data_or_default(args.data.as_deref(), true)?;
    let variant = args.ablation.unwrap_or(Variant::Full);
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "cesiumman{}",
            if variant == Variant::Full { String::new() } else { format!("-{}", variant.name()) }
        ))
    });
    let mut config = match &args.config {
        Some(path) => TrainConfig::read(path)?,
        None => TrainConfig::default(),
    };
    if let Some(supervision) = args.supervision {
        config.supervision = supervision;
    }
    let options = TrainOptions {
        data,
        out: out.clone(),
        config,
        config_given: args.config.is_some() || args.supervision.is_some(),
        resume: args.resume,
        variant,
        views: args.views,
        device: args.device,
        key: KeyOptions { tolerance: args.key_tolerance, ..KeyOptions::default() },
        progress: true,
        cache_bytes: args.cache_mib << 20,
        initial_weights: args.initial_weights.clone(),
    };
    let summary = run_training(&options)?;
    println!(
        "trained {} ({}) on {} in {:.1} s; run directory {}",
        variant.name(),
        summary.backend,
        options.data.display(),
        summary.total_seconds,
        out.display()
    );
    Ok(())
}
