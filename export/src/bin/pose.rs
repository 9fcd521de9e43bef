//! `pose`: the learned character posed by the exact network (burn, as `eval` poses it) on every
//! frame of a motion; one PLY per frame named by the motion's own frame number (frame 120 ->
//! OUT/000120.ply).
//!
//! cargo run --release --bin pose -- --run RUN --motion motion.json --out DIR

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use vinecs_output::StagedDir;
use vinecs_runtime::animate::POSED_MESHES;
use vinecs_train::loaded_run::LoadedRun;

#[derive(Parser, Debug)]
#[command(about = "Pose a trained VINECS character on every frame of a motion (one PLY per frame)")]
struct Args {
    /// The run directory written by `train`.
    #[arg(long)]
    run: PathBuf,
    /// A motion.json (docs/DATASET.md) for the run's skeleton, or a glTF clip moving nodes
    /// named like its joints.
    #[arg(long)]
    motion: PathBuf,
    /// Output directory (created).
    #[arg(long)]
    out: PathBuf,
    /// Capture folder; the one the run was trained on when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    // Checked before any work; the meshes go into a sibling, moved into place at the end.
    let staged = StagedDir::begin(&args.out, "--out", POSED_MESHES)?;
    let (capture, run) = LoadedRun::open_with_capture(&args.run, args.data.as_deref())?;
    let motion =
        vinecs_runtime::motion::read_any_motion(&args.motion, &vinecs_export::onnx_export::skeleton_entries(&capture))?;
    let bar = ProgressBar::new(motion.len() as u64)
        .with_style(ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed} < {eta}]").expect("template"))
        .with_message("posing");
    let poses: Vec<vinecs::skeleton::Pose> = motion
        .iter()
        .map(|frame| vinecs::skeleton::Pose {
            root_translation: frame.pose.root_translation,
            rotations: frame.pose.rotations.clone(),
        })
        .collect();
    let clip: Vec<&vinecs::skeleton::Pose> = poses.iter().collect();
    for (index, frame) in motion.iter().enumerate() {
        // `write_ply` refuses non-finite vertices (the run's networks and the motion are
        // checked where they are read). The motion offsets follow the clip's own motion.
        let window = vinecs_train::data::clip_window(&clip, index);
        let vertices = run.pose(&vinecs_train::data::frame_pose_in_motion(&capture, frame.frame, window));
        let path = staged.path().join(format!("{:06}.ply", frame.frame));
        vinecs::mesh_io::write_ply(&path, &run.character.template.with_positions(vertices))?;
        bar.inc(1);
    }
    bar.finish();
    let out = staged.commit()?;
    println!("{} posed meshes in {}", motion.len(), out.display());
    Ok(())
}
