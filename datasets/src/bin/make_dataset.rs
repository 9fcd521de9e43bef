//! `make-dataset`: renders a skinned character into a complete capture: a glTF character in
//! its own clip or random poses, or a Skeletool character, optionally driven by a real motion.
//!
//! cargo run --release --bin make-dataset -- --character CesiumMan.gltf --out captures/walk
//! cargo run --release --bin make-dataset -- --character actor.character --motion actor.motion \
//!     --train-frames 100:200 --test-frames 200:220 --out captures/actor

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use glam::Vec3;
use vinecs_datasets::frame_range::FrameCount;
use vinecs_datasets::generator::{
    Deformation, FramePlan, GeneratorOptions, GroundTruthFrames, MotionSource, RigStyle, UP, generate,
    generate_with_up, render_capture,
};
use vinecs_datasets::skeletool::{BoneRule, CharacterFile, SkeletoolCharacter, SkeletoolMotion, SkeletoolSkeleton};
use vinecs_datasets::{Capture, Character, default_capture};
use vinecs_output::{Existing, StagedDir};

/// `clip`, `random`, or a Skeletool `.motion` file.
#[derive(Clone, Debug)]
enum MotionArg {
    Source(MotionSource),
    File(PathBuf),
}

fn parse_motion(s: &str) -> Result<MotionArg, String> {
    match s {
        "clip" => Ok(MotionArg::Source(MotionSource::Clip)),
        "random" => Ok(MotionArg::Source(MotionSource::Random)),
        path if path.ends_with(".motion") => Ok(MotionArg::File(PathBuf::from(path))),
        other => Err(format!("expected `clip`, `random` or a Skeletool .motion file, found `{other}`")),
    }
}

#[derive(Parser, Debug)]
#[command(
    about = "Render a skinned glTF or Skeletool character into a VINECS capture (images, masks, parsing, template, gt)"
)]
struct Args {
    /// Skinned glTF character (.gltf with embedded buffers, or .glb) or Skeletool character
    /// (.character); the embedded CesiumMan when omitted.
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
    /// Number of training frames, or with a .motion file a range A:B of its frame numbers
    /// (A included, B not).
    #[arg(long, default_value = "120")]
    train_frames: FrameCount,
    /// Number of test frames, or with a .motion file a range C:D of its frame numbers.
    #[arg(long, default_value = "40")]
    test_frames: FrameCount,
    /// `clip`: the character's own animation clip; `random`: smooth random poses (novel,
    /// wider poses for test); or a Skeletool .motion file for a .character, whose frame
    /// numbers become the capture's. Default: `clip` for glTF, `random` for Skeletool.
    #[arg(long, value_parser = parse_motion)]
    motion: Option<MotionArg>,
    /// Index of the animation clip that `--motion clip` samples.
    #[arg(long, default_value_t = 0)]
    clip: usize,
    /// How a Skeletool skin's bone names find their joints.
    #[arg(long, value_enum, default_value_t = BoneRule::Stem)]
    bone_rule: BoneRule,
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
    /// The skeleton the capture carries: the character's own, or `production`: the same
    /// surface motion on one-axis joint chains with scale, twist and end-effector joints, as
    /// real rigs have (glTF characters; a Skeletool rig already looks like that).
    #[arg(long, value_enum, default_value_t = RigStyle::Plain)]
    rig: RigStyle,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vinecs_datasets::cli::run_main(|| run(&args))
}

fn count(spec: FrameCount, flag: &str) -> anyhow::Result<usize> {
    match spec {
        FrameCount::Count(n) => Ok(n),
        FrameCount::Range(_) => anyhow::bail!("{flag} A:B picks frames of a .motion file; give --motion FILE.motion"),
    }
}

/// Train and test frames of a motion file: ranges of its frame numbers, or counts taken in
/// file order (test frames after the training ones).
fn pick_frames(motion: &SkeletoolMotion, train: FrameCount, test: FrameCount) -> anyhow::Result<(Vec<u32>, Vec<u32>)> {
    let frames: Vec<u32> = motion.frames.iter().map(|(f, _)| *f).collect();
    let pick = |spec: FrameCount, skip: usize| -> Vec<u32> {
        match spec {
            FrameCount::Count(n) => frames.iter().skip(skip).take(n).copied().collect(),
            FrameCount::Range(r) => frames.iter().copied().filter(|&f| r.contains(f)).collect(),
        }
    };
    let train_frames = pick(train, 0);
    let test_frames = pick(test, train_frames.len());
    if train_frames.is_empty() {
        anyhow::bail!("--train-frames selects no frame of the motion (it has frames {:?}..)", frames.first());
    }
    if let Some(f) = test_frames.iter().find(|f| train_frames.contains(f)) {
        anyhow::bail!("frame {f} is selected for both training and test");
    }
    Ok((train_frames, test_frames))
}

fn run(args: &Args) -> anyhow::Result<()> {
    if !(args.fps > 0.0 && args.fps.is_finite()) {
        anyhow::bail!("--fps must be a positive number, got {}", args.fps);
    }
    // Everything is written into a sibling of --out, moved into place once the capture reads
    // back: a refused or failed request leaves nothing behind.
    let staged = StagedDir::begin(&args.out, "--out", Existing::Nothing)?;
    let out = staged.path();
    let mut options = GeneratorOptions {
        views: args.views,
        resolution: args.res,
        clip: args.clip,
        seed: args.seed,
        fps: args.fps,
        deform: args.deform,
        gt_frames: args.gt_frames,
        rig: args.rig,
        ..GeneratorOptions::default()
    };
    let skeletool = args.character.as_deref().filter(|p| p.extension().is_some_and(|e| e == "character"));
    let character = match skeletool {
        Some(path) => {
            if args.rig != RigStyle::Plain {
                anyhow::bail!(
                    "--rig production rebuilds a glTF character's skeleton; a Skeletool character keeps its own"
                );
            }
            let motion = match &args.motion {
                Some(MotionArg::File(file)) => {
                    let skeleton = SkeletoolSkeleton::read(&CharacterFile::read(path)?.resolved(path).skeleton)?;
                    Some((file.clone(), SkeletoolMotion::read(file, skeleton.dofs.len())?))
                }
                Some(MotionArg::Source(MotionSource::Clip)) => {
                    anyhow::bail!("a Skeletool character has no animation clips: give --motion random or FILE.motion")
                }
                _ => None,
            };
            let motions: Vec<(&Path, &SkeletoolMotion)> = motion.iter().map(|(f, m)| (f.as_path(), m)).collect();
            let actor = SkeletoolCharacter::load(path, args.bone_rule, &motions)?;
            let character = actor.to_character();
            log_character(&character);
            match &motion {
                Some((_, motion)) => {
                    let (train, test) = pick_frames(motion, args.train_frames, args.test_frames)?;
                    let poses = actor.conversion.motion(motion);
                    render_capture(&character, &options, &FramePlan { poses, train, test }, Vec3::Y, out, true)?;
                }
                None => {
                    options.motion = MotionSource::Random;
                    options.train_frames = count(args.train_frames, "--train-frames")?;
                    options.test_frames = count(args.test_frames, "--test-frames")?;
                    generate_with_up(&character, &options, Vec3::Y, out, true)?;
                }
            }
            character
        }
        None => {
            options.motion = match &args.motion {
                None => MotionSource::Clip,
                Some(MotionArg::Source(source)) => *source,
                Some(MotionArg::File(_)) => anyhow::bail!("--motion FILE.motion drives a Skeletool .character only"),
            };
            options.train_frames = count(args.train_frames, "--train-frames")?;
            options.test_frames = count(args.test_frames, "--test-frames")?;
            let character = match &args.character {
                Some(path) => Character::from_path(path, UP)?,
                None => default_capture::cesium_man()?,
            };
            log_character(&character);
            generate(&character, &options, out, true)?;
            if args.character.is_none() {
                std::fs::write(out.join("ATTRIBUTION.txt"), format!("{}\n", default_capture::CESIUM_MAN_ATTRIBUTION))?;
            }
            character
        }
    };
    // Read back what was written: the generator must satisfy the reader's contract.
    let capture = Capture::open(out)?;
    let gt_meshes = std::fs::read_dir(out.join("gt")).map(|d| d.count()).unwrap_or(0);
    staged.commit()?;
    println!(
        "wrote {} ({}): {} cameras, {} train and {} test frames, template with its true weights ({}), {} gt meshes",
        args.out.display(),
        character.name,
        capture.cameras.len(),
        capture.subject.train.len(),
        capture.subject.test.len(),
        vinecs_datasets::generator::TEMPLATE_WEIGHTS,
        gt_meshes
    );
    Ok(())
}

fn log_character(character: &Character) {
    tracing::info!(
        "{}: {} vertices, {} triangles, {} joints",
        character.name,
        character.mesh.vertex_count(),
        character.mesh.faces.len(),
        character.skeleton.len()
    );
}
