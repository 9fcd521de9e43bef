//! `perturb`: a copy of a capture whose training frames carry tracker-like errors: poses
//! perturbed per joint and at the root, masks eroded or dilated. The canonical and test frames
//! keep the truth; `perturbation.json` records what was done and `truth/motion.json` keeps
//! the true poses, from which `eval` measures the training poses' errors.
//!
//! cargo run --release --bin perturb -- --data captures/dqs --out captures/dqs-3deg \
//!     --pose-noise 3 --root-noise 0.01

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::perturb::{PerturbOptions, perturb_capture};
use vinecs_output::{Existing, StagedDir};

#[derive(Parser, Debug)]
#[command(about = "Copy a capture with tracker-like pose errors and segmenter-like mask errors on its training frames")]
struct Args {
    /// The capture to perturb (left untouched).
    #[arg(long)]
    data: PathBuf,
    /// Output capture folder (must be empty or absent).
    #[arg(long)]
    out: PathBuf,
    /// Standard deviation in degrees of a Gaussian rotation about each axis, composed on the
    /// right of every joint's local rotation.
    #[arg(long, default_value_t = 0.0)]
    pose_noise: f64,
    /// Standard deviation in metres of Gaussian noise on each coordinate of the root
    /// translation.
    #[arg(long, default_value_t = 0.0)]
    root_noise: f64,
    /// Frames over which the pose errors' correlation falls to 1/e, as a tracker's errors
    /// drift with the motion (0: each frame's errors independent of the others').
    #[arg(long, default_value_t = 0.0)]
    pose_noise_frames: f64,
    /// Erode or dilate each training mask by a radius drawn uniformly from [-PX, PX] pixels.
    #[arg(long, default_value_t = 0.0)]
    mask_noise: f64,
    #[arg(long, default_value_t = 1)]
    noise_seed: u64,
    /// Also perturb the test frames' poses (not their masks) by the same noise, as when the
    /// test poses come from the same tracker (for `eval --fit-test-poses`).
    #[arg(long)]
    test_poses: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vinecs_datasets::cli::run_main(|| {
        let options = PerturbOptions {
            pose_noise_degrees: args.pose_noise,
            root_noise_meters: args.root_noise,
            mask_noise_pixels: args.mask_noise,
            pose_noise_frames: args.pose_noise_frames,
            seed: args.noise_seed,
            test_poses: args.test_poses,
        };
        // Into a sibling of --out, moved into place when every file is written.
        let staged = StagedDir::begin(&args.out, "--out", Existing::Nothing)?;
        let record = perturb_capture(&args.data, staged.path(), &options)?;
        staged.commit()?;
        println!(
            "wrote {}: {} training and {} test frames perturbed ({} deg per axis, {} m at the root, correlated over {} frames; training masks by up to {} px); the truth is in {}",
            args.out.display(),
            record.frames.len(),
            record.test_frames.len(),
            options.pose_noise_degrees,
            options.root_noise_meters,
            options.pose_noise_frames,
            options.mask_noise_pixels,
            args.out.join(&record.true_motion).display()
        );
        Ok(())
    })
}
