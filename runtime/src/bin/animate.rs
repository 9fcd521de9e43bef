//! `animate`: poses an exported character on every frame of a motion and writes one PLY per
//! frame, named by the motion's own frame number (frame 120 -> OUT/000120.ply).
//!
//! cargo run --release --bin animate -- --export DIR --motion motion.json --out OUT

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[derive(Parser)]
#[command(about = "Pose an exported VINECS character on every frame of a motion (one PLY per frame)")]
struct Args {
    /// Directory written by `export --format onnx`
    #[arg(long)]
    export: PathBuf,
    /// A capture's motion.json (docs/DATASET.md), or a .glb / .gltf whose first animation
    /// moves nodes named like the skeleton's joints
    #[arg(long)]
    motion: PathBuf,
    /// Output directory (created)
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match vinecs_runtime::animate::animate(&args.export, &args.motion, &args.out, true) {
        Ok(files) => {
            println!("{} posed meshes in {}", files.len(), args.out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
