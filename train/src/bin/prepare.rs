//! `prepare`: the canonical character of a capture (decimated template, bone-heat weights,
//! parsing labels, geodesic distances), written for inspection and for training.
//!
//! cargo run --release --bin prepare -- --data CAPTURE --out DIR [--vertices 5000]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::{Capture, default_capture};
use vinecs_figures::meshes::{paint_weights, turntable};
use vinecs_train::prepare::{PrepareOptions, prepare, settle_canonical_frame};

#[derive(Parser, Debug)]
#[command(about = "Prepare the canonical character of a capture: template, initial skinning, labels, geodesics")]
struct Args {
    /// Capture folder; the embedded default capture when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Output folder for the prepared character.
    #[arg(long)]
    out: PathBuf,
    /// Vertex count of the decimated template.
    #[arg(long, default_value_t = PrepareOptions::default().vertices)]
    vertices: usize,
    /// Pinocchio's rule: no bones for leaf joints (their parents take the body part).
    #[arg(long)]
    no_leaf_bones: bool,
    /// Initial weights [V, J] (float32 .npy) on the vertices of the capture's template/mesh.obj,
    /// used instead of bone heat.
    #[arg(long)]
    initial_weights: Option<PathBuf>,
    /// For a capture without a template: the training frame to reconstruct it from, the
    /// character's canonical frame [default: the canonical frame, unless its limbs come close].
    #[arg(long)]
    reconstruct_frame: Option<u32>,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let data = default_capture::data_or_default(args.data.as_deref(), true)?;
    let capture = Capture::open(&data)?;
    let mut options = PrepareOptions {
        vertices: args.vertices,
        initial_weights: args.initial_weights.clone(),
        ..PrepareOptions::default()
    };
    options.bone_heat.leaf_bones = !args.no_leaf_bones;
    options.reconstruct.frame = args.reconstruct_frame;
    let capture = settle_canonical_frame(capture, &options)?;
    let character = prepare(&capture, &options)?;
    let summary = character.write(&args.out, &capture, &options)?;
    let figure = args.out.join("initial_weights.png");
    let colors = paint_weights(&character.weights, capture.skeleton.len());
    turntable(&character.template, &colors, capture.subject.up, 4, 384).save(&figure)?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    println!("wrote {} (figure: {})", args.out.display(), figure.display());
    Ok(())
}
