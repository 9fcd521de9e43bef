//! `export`: a trained run as files any runtime can load.
//!
//! cargo run --release --bin export -- --run RUN --out DIR [--format onnx] [--data CAPTURE]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use vinecs_train::loaded_run::LoadedRun;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Format {
    /// ONNX graphs of the networks, character.json, template.ply and the initial weights
    Onnx,
    /// A rigged, animated GLB: 4-joint skinning + morph-target correctives baked from the model
    Gltf,
}

#[derive(Parser, Debug)]
#[command(about = "Export a trained VINECS run (ONNX graphs + character.json, for vinecs-runtime or any ONNX runtime)")]
struct Args {
    /// The run directory written by `train`.
    #[arg(long)]
    run: PathBuf,
    /// Output directory for onnx (created; files in it are replaced), the .glb file for gltf.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "onnx")]
    format: Format,
    /// Capture folder; the one the run was trained on when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// gltf: the motion to animate (a motion.json, or a glTF clip moving nodes named like the
    /// skeleton's joints); the capture's training and test frames when omitted.
    #[arg(long)]
    motion: Option<PathBuf>,
    /// gltf: morph targets baked from the training frames (0 = plain 4-joint skinning).
    #[arg(long, default_value_t = 32)]
    targets: usize,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let (capture, run) = LoadedRun::open_with_capture(&args.run, args.data.as_deref())?;
    match args.format {
        Format::Onnx => {
            let summary = vinecs_export::export_run(&run, &capture, &args.out)?;
            println!("wrote {} into {}", summary.files.join(", "), summary.dir.display());
        }
        Format::Gltf => {
            let motion = match &args.motion {
                Some(path) => Some(
                    vinecs_runtime::motion::read_any_motion(
                        path,
                        &vinecs_export::onnx_export::skeleton_entries(&capture),
                    )?
                    .into_iter()
                    .map(|f| {
                        let pose = vinecs::skeleton::Pose {
                            root_translation: f.pose.root_translation,
                            rotations: f.pose.rotations.clone(),
                        };
                        (f.frame, pose)
                    })
                    .collect::<Vec<_>>(),
                ),
                None => None,
            };
            let report = vinecs_export::export_gltf(&run, &capture, motion.as_deref(), args.targets, &args.out)?;
            println!(
                "wrote {} ({} vertices, {} joints, {} morph targets, {} animated frames)",
                report.file, report.vertices, report.joints, report.targets, report.animated_frames
            );
            println!("distance to the learned model (mm, mean of per-frame means / max):");
            for s in &report.summary {
                println!(
                    "  {:>6} frames ({:3}): {:.3} / {:.2} with {} targets, {:.3} / {:.2} without",
                    s.split,
                    s.frames,
                    s.mean_mm,
                    s.max_mm,
                    report.targets,
                    s.mean_mm_without_targets,
                    s.max_mm_without_targets
                );
            }
            println!("report: {}", args.out.with_extension("report.json").display());
        }
    }
    Ok(())
}
