//! `import-dynacap`: converts a DynaCap-style capture folder (Skeletool calibration,
//! character, skin and motion, per-camera image and mask folders or videos) into a capture.
//!
//! cargo run --release --bin import-dynacap -- --root DynaCap/Vlad --out captures/vlad \
//!     --frames 100:2000 --step 10 --resize 1285

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::Capture;
use vinecs_datasets::dynacap::{ImportOptions, import};
use vinecs_datasets::frame_range::FrameRange;
use vinecs_datasets::generator::RESOLUTION_RANGE;
use vinecs_datasets::skeletool::BoneRule;
use vinecs_output::{Existing, StagedDir};

#[derive(Parser, Debug)]
#[command(about = "Convert a DynaCap-style folder (Skeletool files plus images or videos) into a VINECS capture")]
struct Args {
    /// The capture folder: `calibration`, the `.character` and its files, the tracked
    /// `.motion`, and `images/` and `masks/` with a folder or a video (.mp4, .avi) per camera,
    /// named after the camera or `stream%03d`.
    #[arg(long)]
    root: PathBuf,
    /// Output capture folder (must be empty or absent).
    #[arg(long)]
    out: PathBuf,
    /// Cameras to import, by calibration name (comma-separated); all when omitted.
    #[arg(long, value_delimiter = ',')]
    cameras: Vec<String>,
    /// Motion frames to import, A:B (A included, B not); all when omitted.
    #[arg(long)]
    frames: Option<FrameRange>,
    /// Import every K-th of the selected frames.
    #[arg(long, default_value_t = 1)]
    step: usize,
    /// Imported frames in this range C:D form the test split; the rest train.
    #[arg(long)]
    test_frames: Option<FrameRange>,
    /// Resize images to this width (height in proportion); the intrinsics are rescaled.
    #[arg(long)]
    resize: Option<u32>,
    /// Calibration file, when not `ROOT/calibration` or the one `*.calibration` in ROOT.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Character file, when ROOT holds more than one `.character`.
    #[arg(long)]
    character: Option<PathBuf>,
    /// Tracked motion, when ROOT holds more than one `.motion` besides the rest pose.
    #[arg(long)]
    motion: Option<PathBuf>,
    /// Image folder or videos, when not ROOT/images.
    #[arg(long)]
    images: Option<PathBuf>,
    /// Mask folders or videos, when not ROOT/masks.
    #[arg(long)]
    masks: Option<PathBuf>,
    /// Motion frame shown by the first frame of each video; default the motion's first frame.
    #[arg(long)]
    video_first_frame: Option<u32>,
    /// How skin bone names find their joints: `stem` (the last joint whose name up to its
    /// first `_` is the bone) or `prefix` (the last joint whose name starts with it).
    #[arg(long, value_enum, default_value_t = BoneRule::Stem)]
    bone_rule: BoneRule,
    #[arg(long, default_value_t = 25.0)]
    fps: f32,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vinecs_datasets::cli::run_main(|| run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        anyhow::bail!("--fps must be a positive number, got {}", args.fps);
    }
    if let Some(width) = args.resize
        && !RESOLUTION_RANGE.contains(&width)
    {
        anyhow::bail!(
            "--resize {width}: expected a width of {} to {} pixels",
            RESOLUTION_RANGE.start(),
            RESOLUTION_RANGE.end()
        );
    }
    // Written into a sibling of --out and moved into place once it reads back as a capture.
    let staged = StagedDir::begin(&args.out, "--out", Existing::Nothing)?;
    let options = ImportOptions {
        cameras: args.cameras.clone(),
        frames: args.frames,
        step: args.step,
        test_frames: args.test_frames,
        resize: args.resize,
        calibration: args.calibration.clone(),
        character: args.character.clone(),
        motion: args.motion.clone(),
        images: args.images.clone(),
        masks: args.masks.clone(),
        video_first_frame: args.video_first_frame,
        bone_rule: args.bone_rule,
        fps: args.fps,
        ..ImportOptions::new(&args.root, staged.path())
    };
    let report = import(&options, true)?;
    // Read back what was written: the import must satisfy the reader's contract.
    let capture = Capture::open(staged.path())?;
    staged.commit()?;
    println!(
        "wrote {} from {} and {}: {} cameras, {} train and {} test frames (frames {}..={}), template and reference weights",
        args.out.display(),
        report.character.display(),
        report.motion.display(),
        report.cameras,
        capture.subject.train.len(),
        capture.subject.test.len(),
        report.frames.first().unwrap(),
        report.frames.last().unwrap()
    );
    Ok(())
}
