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
use vinecs_datasets::error::read_json;
use vinecs_datasets::{KeyOptions, default_capture};
use vinecs_models::ComputeDevice;
use vinecs_train::config::{Supervision, TrainConfig};
use vinecs_train::model::Variant;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::run_dir::{RunDir, RunInfo};

#[derive(Parser, Debug)]
#[command(about = "Train VINECS on a multi-view capture (default: the embedded CesiumMan capture)")]
struct Args {
    /// Capture folder in the VINECS format (docs/DATASET.md); the default capture when omitted
    /// (with --resume: the capture the run was trained on).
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
    /// Train one of the ablation variants of Tab. 2 instead of the full method (with --resume:
    /// the run's own variant when omitted).
    #[arg(long, value_enum)]
    ablation: Option<Variant>,
    /// Train on K cameras only, evenly spread over the capture's.
    #[arg(long, allow_negative_numbers = true)]
    views: Option<usize>,
    /// Compute backend: ndarray (CPU) or wgpu (GPU, or Mesa's lavapipe on CPU-only machines);
    /// only the backends compiled into this build are offered.
    #[arg(long, default_value_t = ComputeDevice::default_compiled(), value_parser = DeviceParser)]
    device: ComputeDevice,
    /// Colour-keying tolerance (RGB distance, 0 to 441) for captures without masks/ [default: 30].
    #[arg(long, allow_negative_numbers = true)]
    key_tolerance: Option<f32>,
    /// Memory for cached silhouettes and images, in MiB.
    #[arg(long, default_value_t = 2048, allow_negative_numbers = true)]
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
    /// For a capture without a template: the training frame to reconstruct it from, which
    /// becomes the run's canonical frame [default: the canonical frame, unless its limbs come
    /// close; then the training frame with the limbs farthest apart].
    #[arg(long)]
    reconstruct_frame: Option<u32>,
    /// Refine every training frame's pose while learning (poses from a marker-less tracker
    /// or a fitted body model): sets the configuration's `pose_refinement.enabled`.
    #[arg(long)]
    refine_poses: bool,
    /// Learn offsets of loose garments that follow the motion (a skirt's swing), after the
    /// skinning: sets the configuration's `motion_offsets.enabled`.
    #[arg(long)]
    motion_offsets: bool,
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
    if let Some(tolerance) = args.key_tolerance {
        // The largest RGB distance is 255 * sqrt(3): a tolerance above it keys every pixel away.
        anyhow::ensure!(
            tolerance.is_finite() && (0.0..=441.0).contains(&tolerance),
            "--key-tolerance {tolerance}: expected an RGB distance from 0 to 441 (255 * sqrt(3) keys every pixel as background)"
        );
    }
    let cache_bytes = cache_budget(args.cache_mib)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let variant = args.ablation.unwrap_or(Variant::Full);
        PathBuf::from("runs").join(format!(
            "cesiumman{}",
            if variant == Variant::Full { String::new() } else { format!("-{}", variant.name()) }
        ))
    });
    // A resumed run continues on its own capture and variant unless the flags say otherwise
    // (and then `run_training` checks that they match the run).
    let recorded: Option<RunInfo> = match args.resume {
        true if RunDir::new(&out).info().exists() => Some(read_json(&RunDir::new(&out).info())?),
        _ => None,
    };
    let data = match (&args.data, &recorded) {
        (None, Some(info)) => info.capture_path(&out),
        _ => default_capture::data_or_default(args.data.as_deref(), true)?,
    };
    let variant = args.ablation.or(recorded.as_ref().map(|info| info.variant)).unwrap_or(Variant::Full);
    let mut config = match &args.config {
        Some(path) => TrainConfig::read(path)?,
        None => TrainConfig::default(),
    };
    if let Some(supervision) = args.supervision {
        config.supervision = supervision;
    }
    if args.refine_poses {
        config.pose_refinement.enabled = true;
    }
    if args.motion_offsets {
        config.motion_offsets.enabled = true;
    }
    let options = TrainOptions {
        data,
        out: out.clone(),
        config,
        config_given: args.config.is_some() || args.supervision.is_some() || args.refine_poses || args.motion_offsets,
        resume: args.resume,
        variant,
        views: args.views,
        device: args.device,
        key: args.key_tolerance.map(|tolerance| KeyOptions { tolerance, ..KeyOptions::default() }),
        progress: true,
        cache_bytes,
        initial_weights: args.initial_weights.clone(),
        reconstruct_frame: args.reconstruct_frame,
    };
    if args.key_tolerance.is_some() && options.data.join("masks").is_dir() {
        tracing::warn!(
            "--key-tolerance: {} has masks/, so no colour keying is done and the tolerance is not used",
            options.data.display()
        );
    }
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

/// `--cache-mib` in bytes, at most the machine's memory (a larger budget is lowered, with a
/// warning, so that a large capture cannot fill the machine through the cache).
fn cache_budget(mib: usize) -> anyhow::Result<usize> {
    let bytes = mib.saturating_mul(1 << 20);
    match vinecs_datasets::cli::physical_memory_bytes() {
        Some(total) if bytes > total => {
            tracing::warn!(
                "--cache-mib {mib}: more than this machine's {} MiB of memory; caching at most {} MiB",
                total >> 20,
                (total / 2) >> 20
            );
            Ok(total / 2)
        }
        _ => Ok(bytes),
    }
}
