//! `export`: a trained run as files any runtime can load.
//!
//! cargo run --release --bin export -- --run RUN --out DIR [--format onnx] [--data CAPTURE]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use vinecs_datasets::Capture;
use vinecs_eval::evaluate::LoadedRun;
use vinecs_train::run_dir::{RunDir, RunInfo, read_json};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Format {
    /// ONNX graphs of the networks, character.json, template.ply and the initial weights
    Onnx,
}

#[derive(Parser, Debug)]
#[command(about = "Export a trained VINECS run (ONNX graphs + character.json, for vinecs-runtime or any ONNX runtime)")]
struct Args {
    /// The run directory written by `train`.
    #[arg(long)]
    run: PathBuf,
    /// Output directory (created; files in it are replaced).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "onnx")]
    format: Format,
    /// Capture folder; the one the run was trained on when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let data = match &args.data {
        Some(d) => d.clone(),
        None => read_json::<RunInfo>(&RunDir::new(&args.run).info())?.capture,
    };
    let capture = Capture::open(&data)?;
    let run = LoadedRun::open(&args.run, &capture)?;
    match args.format {
        Format::Onnx => {
            let summary = vinecs_export::export_run(&run, &capture, &args.out)?;
            println!("wrote {} into {}", summary.files.join(", "), summary.dir.display());
        }
    }
    Ok(())
}
