//! `train`: learns a character from a capture. With no arguments it renders (once) and uses
//! the embedded default capture of CesiumMan.
//!
//! This version runs the data stage of training: it opens and validates the capture, builds
//! the silhouette distance transforms of every training view (cached beside the capture) and
//! checks the compute device. The network stages build on it.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use vinecs_datasets::{default_capture, Capture, KeyOptions};
use vinecs_models::ComputeDevice;

#[derive(Parser, Debug)]
#[command(about = "Train VINECS on a multi-view capture (default: the embedded CesiumMan capture)")]
struct Args {
    /// Capture folder in the VINECS format (docs/DATASET.md); the default capture when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Compute backend: ndarray (CPU) or wgpu (GPU, or Mesa's lavapipe on CPU-only machines).
    #[arg(long, default_value_t = ComputeDevice::default_compiled())]
    device: ComputeDevice,
    /// Colour-keying tolerance (RGB distance, 0-255) for captures without masks/.
    #[arg(long, default_value_t = KeyOptions::default().tolerance)]
    key_tolerance: f32,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let data = match args.data {
        Some(dir) => dir,
        None => default_capture::ensure_default_capture(true)?,
    };
    let capture = Capture::open(&data)?;
    let key = KeyOptions { tolerance: args.key_tolerance, ..KeyOptions::default() };
    println!(
        "capture {} ({}): {} cameras, {} joints, {} train / {} test frames, masks: {}, parsing: {}, template: {}",
        capture.subject.name,
        data.display(),
        capture.cameras.len(),
        capture.skeleton.len(),
        capture.subject.train.len(),
        capture.subject.test.len(),
        if capture.has_masks { "masks/" } else { "colour key" },
        if capture.has_parsing { "yes" } else { "no" },
        if capture.template_path().exists() { "yes" } else { "no" },
    );

    let jobs: Vec<(usize, u32)> = capture.subject.train.iter().flat_map(|&f| (0..capture.cameras.len()).map(move |c| (c, f))).collect();
    let progress = ProgressBar::new(jobs.len() as u64);
    progress.set_style(ProgressStyle::with_template("distance transforms [{bar:40}] {pos}/{len} views, ETA {eta}")?.progress_chars("=> "));
    let foreground: usize = jobs
        .par_iter()
        .map(|&(camera, frame)| {
            let d = capture.distances(camera, frame, &key)?;
            progress.inc(1);
            Ok(d.outside.iter().filter(|&&x| x == 0.0).count())
        })
        .collect::<Result<Vec<_>, vinecs_datasets::CaptureError>>()?
        .into_iter()
        .sum();
    progress.finish_and_clear();
    println!("silhouettes: {} views, {:.1}% foreground on average", jobs.len(), 100.0 * foreground as f64 / jobs.iter().map(|&(c, _)| (capture.cameras[c].width * capture.cameras[c].height) as f64).sum::<f64>());

    let device = args.device.burn_device()?;
    let probe = vinecs_models::burn::Tensor::<1>::from_floats([1.0, 2.0, 3.0], &device);
    let check: f32 = (probe.clone() * probe).sum().into_scalar();
    anyhow::ensure!((check - 14.0).abs() < 1e-4, "device {} computed 1^2 + 2^2 + 3^2 = {check}", args.device);
    println!("device {}: ready", args.device);
    println!("data stage complete; the network stages (SkinNet, AlbedoNet, ShadowNet) are not part of this version");
    Ok(())
}
