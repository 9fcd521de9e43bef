//! `reconstruct`: the surface of one frame of a capture from its images and masks (visual
//! hull, then NeuS-style refinement of an explicit signed distance grid), as `prepare` and
//! `train` do on their own for captures without `template/mesh.obj`.
//!
//! cargo run --release --bin reconstruct -- --data CAPTURE --out DIR [--frame F] [--resolution R]

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::{Capture, KeyOptions, default_capture};
use vinecs_output::{Existing, StagedDir};
use vinecs_reconstruct::cache::{progress_bar, write_reconstruction};
use vinecs_reconstruct::figure::{reconstruction_figure, three_cameras};
use vinecs_reconstruct::{ReconstructOptions, reconstruct};

#[derive(Parser, Debug)]
#[command(about = "Reconstruct a frame's surface from the capture's images and masks")]
struct Args {
    /// Capture folder; the embedded default capture when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Output folder: mesh.obj (refined), hull.obj, report.json, reconstruction.png.
    #[arg(long)]
    out: PathBuf,
    /// Frame to reconstruct [default: the canonical frame; for a capture without a template,
    /// the training frame with the limbs farthest apart if the canonical frame's come close,
    /// as `train` chooses].
    #[arg(long)]
    frame: Option<u32>,
    /// Grid nodes along the longest side of the subject's box at the finest level [default: 128].
    #[arg(long)]
    resolution: Option<u32>,
    /// Refinement iterations at the finest level (each level of the coarse-to-fine schedule) [default: 600].
    #[arg(long)]
    iterations: Option<usize>,
    /// Views a point may fall outside of and still be in the visual hull [default: 0].
    #[arg(long)]
    hull_tolerance: Option<usize>,
    /// JSON file with the full reconstruction options (the `options.json` a reconstruction
    /// writes); the flags above override its fields.
    #[arg(long)]
    options: Option<PathBuf>,
    /// Keying tolerance (RGB distance, 0-255) for captures without masks/.
    #[arg(long, default_value_t = KeyOptions::default().tolerance)]
    key_tolerance: f32,
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    let base: ReconstructOptions = match &args.options {
        Some(path) => {
            let options: ReconstructOptions = vinecs_datasets::error::read_json(path)?;
            options.validate().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            options
        }
        None => ReconstructOptions::default(),
    };
    let options = ReconstructOptions {
        frame: args.frame.or(base.frame),
        resolution: args.resolution.unwrap_or(base.resolution),
        iterations: args.iterations.unwrap_or(base.iterations),
        hull_tolerance: args.hull_tolerance.unwrap_or(base.hull_tolerance),
        ..base
    };
    options.validate().map_err(|e| anyhow::anyhow!(e))?;
    if !(0.0..=442.0).contains(&args.key_tolerance) {
        anyhow::bail!("--key-tolerance {}: expected an RGB distance in [0, 442]", args.key_tolerance);
    }
    // Checked before the work, written into a sibling and moved into place at the end; an
    // earlier reconstruction (its report.json) is replaced.
    let own = |dir: &std::path::Path| dir.join("report.json").is_file() && dir.join("options.json").is_file();
    let existing = Existing::Replace { what: "an earlier reconstruction (report.json, options.json)", is_own: &own };
    let staged = StagedDir::begin(&args.out, "--out", existing)?;
    let data = default_capture::data_or_default(args.data.as_deref(), true)?;
    let key = KeyOptions { tolerance: args.key_tolerance, ..KeyOptions::default() };
    let capture = Capture::open(&data)?.with_key_options(key);
    let progress = progress_bar(true);
    let reconstruction = reconstruct(&capture, &options, &progress)?;
    progress.finish_and_clear();
    write_reconstruction(staged.path(), &reconstruction, &options)?;
    // The truth of the frame reconstructed: the template in the canonical frame, else the
    // frame's ground-truth surface where the capture has one.
    let truth = match reconstruction.report.frame == capture.subject.canonical_frame {
        true => capture.template()?,
        false => capture.gt(reconstruction.report.frame)?,
    };
    let figure = staged.path().join("reconstruction.png");
    reconstruction_figure(
        &reconstruction.hull,
        &reconstruction.mesh,
        truth.as_ref(),
        &three_cameras(&capture.cameras),
    )?
    .save(&figure)?;
    let r = &reconstruction.report;
    println!(
        "frame {}: hull {:.1} s, refinement {:.1} s, mesh {:.1} s; {} vertices",
        r.frame, r.hull_seconds, r.refine_seconds, r.mesh_seconds, r.refined_vertices
    );
    if let Some(truth) = &truth {
        let (hull, refined) = vinecs_reconstruct::chamfer_to_truth(&reconstruction, truth)?;
        println!("Chamfer to the true surface (cm): visual hull {hull:.3}, refined {refined:.3}");
    }
    let out = staged.commit()?;
    println!("wrote {} (figure: {})", out.join("mesh.obj").display(), out.join("reconstruction.png").display());
    Ok(())
}
