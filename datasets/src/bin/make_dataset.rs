//! `make-dataset`: renders a skinned glTF character into a complete capture.
//!
//! cargo run --release --bin make-dataset -- --character CesiumMan.gltf --out captures/walk

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::generator::{Deformation, GeneratorOptions, GroundTruthFrames, MotionSource, UP, generate};
use vinecs_datasets::{Capture, Character, default_capture};

#[derive(Parser, Debug)]
#[command(about = "Render a skinned glTF character into a VINECS capture (images, masks, parsing, template, gt)")]
struct Args {
    /// Skinned glTF character (.gltf with embedded buffers, or .glb); the embedded CesiumMan when omitted.
    #[arg(long)]
    character: Option<PathBuf>,
    /// Output capture folder (must be empty or absent).
    #[arg(long)]
    out: PathBuf,
    /// Number of cameras, on two rings around the subject.
    #[arg(long, default_value_t = 8)]
    views: usize,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = 256)]
    res: u32,
    #[arg(long, default_value_t = 120)]
    train_frames: usize,
    #[arg(long, default_value_t = 40)]
    test_frames: usize,
    /// The character's own animation clip, or smooth random poses (novel, wider poses for test).
    #[arg(long, value_enum, default_value_t = MotionSource::Clip)]
    motion: MotionSource,
    /// Index of the animation clip that `--motion clip` samples.
    #[arg(long, default_value_t = 0)]
    clip: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 24.0)]
    fps: f32,
    /// How the images and ground truth are posed: linear or dual quaternion skinning of the
    /// character's weights (no static LBS weights reproduce dqs).
    #[arg(long, value_enum, default_value_t = Deformation::Lbs)]
    deform: Deformation,
    /// Which frames get a ground-truth surface in gt/ (train frames serve `train --supervision scans`).
    #[arg(long, value_enum, default_value_t = GroundTruthFrames::Test)]
    gt_frames: GroundTruthFrames,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vinecs_datasets::cli::run_main(|| run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        anyhow::bail!("--fps must be a positive number, got {}", args.fps);
    }
    let character = match &args.character {
        Some(path) => Character::from_path(path, UP)?,
        None => default_capture::cesium_man()?,
    };
    let options = GeneratorOptions {
        views: args.views,
        resolution: args.res,
        train_frames: args.train_frames,
        test_frames: args.test_frames,
        motion: args.motion,
        clip: args.clip,
        seed: args.seed,
        fps: args.fps,
        deform: args.deform,
        gt_frames: args.gt_frames,
        ..GeneratorOptions::default()
    };
    tracing::info!(
        "{}: {} vertices, {} triangles, {} joints",
        character.name,
        character.mesh.vertex_count(),
        character.mesh.faces.len(),
        character.skeleton.len()
    );
    generate(&character, &options, &args.out, true)?;
    if args.character.is_none() {
        std::fs::write(args.out.join("ATTRIBUTION.txt"), format!("{}\n", default_capture::CESIUM_MAN_ATTRIBUTION))?;
    }
    // Read back what was written: the generator must satisfy the reader's contract.
    let capture = Capture::open(&args.out)?;
    println!(
        "wrote {}: {} cameras, {} train and {} test frames, template with its true weights ({}), {} gt meshes",
        args.out.display(),
        capture.cameras.len(),
        capture.subject.train.len(),
        capture.subject.test.len(),
        vinecs_datasets::generator::TEMPLATE_WEIGHTS,
        std::fs::read_dir(args.out.join("gt")).map(|d| d.count()).unwrap_or(0)
    );
    Ok(())
}
