//! `eval`: surface metrics of a trained run (and of the runs it is compared with) on the
//! capture's test frames, against the ground-truth meshes, with the initial weights as the
//! baseline; writes `RUN/eval/` (metrics.json, per_frame.csv, table.md).
//!
//! cargo run --release --bin eval -- --run RUN [--data DIR] [--compare RUN2 RUN3 ...]

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use vinecs_datasets::Capture;
use vinecs_eval::evaluate::{FittedTestPoses, INITIAL, ReferenceWeights, evaluate};
use vinecs_eval::pose_error::pose_errors;
use vinecs_eval::report::write_report;
use vinecs_eval::{figures, resolution};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::run_dir::RunDir;

#[derive(Parser, Debug)]
#[command(about = "Evaluate trained VINECS characters on the held-out frames of their capture")]
struct Args {
    /// The run directory written by `train`.
    #[arg(long)]
    run: PathBuf,
    /// Capture folder; the one the run was trained on when omitted.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Further runs on the same capture to put in the same table (ablations, baselines).
    #[arg(long, num_args = 1..)]
    compare: Vec<PathBuf>,
    /// Also evaluate the run's skinning on the template re-decimated to these multiples of
    /// its vertex count (queried without retraining).
    #[arg(long, value_delimiter = ',', default_value = "0.5,2", allow_negative_numbers = true)]
    resolutions: Vec<f32>,
    /// Skip the other resolutions.
    #[arg(long)]
    no_resolutions: bool,
    /// Also evaluate LBS with these weights as a reference row: [V, J] float32 .npy on the
    /// vertices of the capture's template/mesh.obj (a generated capture's own weights are in
    /// template/weights.npy).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Also score each method in test poses fitted to the test frames' images with its own
    /// skinning frozen (the initial weights for `initial`): rows named `..., fitted test poses`,
    /// beside the default rows, never instead of them. For test poses from the same tracker as
    /// the training poses.
    #[arg(long)]
    fit_test_poses: bool,
}

/// Fig. 3-5 of the first run, on up to three test frames spread over the split; the error
/// maps also show the run's skinning alone when it has motion offsets (`skinning_alone`).
fn write_figures(
    capture: &Capture,
    run: &LoadedRun,
    skinning_alone: Option<&LoadedRun>,
    evaluation: &vinecs_eval::evaluate::Evaluation,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let test = &capture.subject.test;
    let frames: Vec<u32> = (0..3.min(test.len())).map(|i| test[i * test.len() / 3.min(test.len())]).collect();
    let cameras: Vec<usize> = (0..2.min(capture.cameras.len())).map(|i| i * capture.cameras.len() / 2).collect();
    figures::posed_over_images(capture, run, &frames, &cameras)?.save(out.join("fig3_overlays.png"))?;
    figures::weights_in_poses(capture, run, &frames, &capture.cameras[0])?.save(out.join("fig4_weights.png"))?;
    // The error maps show the test frame where the initial weights do worst.
    let mean = |e: &[f32]| e.iter().sum::<f32>() / e.len().max(1) as f32;
    let (_, worst, _) = evaluation
        .surface_distances
        .iter()
        .filter(|(m, _, _)| m == INITIAL)
        .max_by(|a, b| mean(&a.2).total_cmp(&mean(&b.2)))
        .expect("at least one test frame");
    let worst = *worst;
    let pose = vinecs_train::data::frame_pose(capture, worst, capture.pose(worst).expect("test frames have poses"));
    let meshes: Vec<(String, vinecs::TriMesh, Vec<f32>)> = evaluation
        .surface_distances
        .iter()
        .filter(|(name, frame, _)| {
            let alone = skinning_alone.is_some_and(|r| &r.name == name);
            *frame == worst && (name == INITIAL || *name == evaluation.first_run || alone)
        })
        .map(|(name, _, errors)| {
            let positions = match skinning_alone {
                _ if name == INITIAL => run.pose_initial(&pose),
                Some(alone) if &alone.name == name => alone.pose(&pose),
                _ => run.pose(&pose),
            };
            (format!("{name}, frame {worst}"), run.character.template.with_positions(positions), errors.clone())
        })
        .collect();
    let max_cm = meshes.iter().flat_map(|(_, _, e)| e.iter().copied()).fold(0.0f32, f32::max).clamp(0.5, 5.0);
    figures::error_maps(&meshes, &capture.cameras[0], max_cm).save(out.join("fig5_errors.png"))?;
    Ok(())
}

fn main() -> ExitCode {
    vinecs_datasets::cli::run_main(|| run(Args::parse()))
}

fn run(args: Args) -> anyhow::Result<()> {
    // Checked before any work: a factor of 1e6 would decimate towards billions of vertices.
    for &factor in &args.resolutions {
        anyhow::ensure!(
            factor > 0.0 && factor <= 16.0,
            "--resolutions: {factor} is not a factor in (0, 16] of the template's vertex count"
        );
    }
    let (capture, first) = LoadedRun::open_with_capture(&args.run, args.data.as_deref())?;
    let mut runs = vec![first];
    for other in &args.compare {
        runs.push(LoadedRun::open(other, &capture)?);
    }
    // A run with motion offsets is also scored by its skinning alone.
    let skinning_alone: Vec<LoadedRun> = runs.iter().filter_map(LoadedRun::without_motion_offsets).collect();
    runs.extend(skinning_alone);
    let reference = args.weights.as_deref().map(|path| ReferenceWeights::read(path, &capture, &runs[0])).transpose()?;
    let mut evaluation = evaluate(&capture, &runs, reference.as_ref(), None, true)?;
    let fitted = if args.fit_test_poses { Some(fit_test_poses(&capture, &runs)?) } else { None };
    if let Some(fitted) = &fitted {
        evaluation.append(evaluate(&capture, &runs, None, Some(fitted), true)?);
    }
    let mut resolutions = Vec::new();
    for &factor in args.resolutions.iter().filter(|_| !args.no_resolutions) {
        match resolution::evaluate_resolution(&capture, &runs[0], factor)? {
            Some(r) => resolutions.push(r),
            None => println!("{} stores weights per template vertex: no other resolution to query", runs[0].name),
        }
    }
    for r in &resolutions {
        println!(
            "{:>6} vertices ({}x): initial {:.3} cm, {} {:.3} cm",
            r.vertices, r.factor, r.initial.chamfer, runs[0].name, r.run.chamfer
        );
    }
    // The training poses' errors, where the capture knows the truth (a perturbed capture).
    let pose_errors = vinecs_eval::pose_error::pose_error_report(&capture, &RunDir::new(&args.run))?;
    // Written only once everything is computed: a failure leaves the last report intact.
    let out = args.run.join("eval");
    let trained_vertices = runs[0].character.template.vertex_count();
    let metrics = write_report(&evaluation, &out, &capture.subject.name, &resolutions, trained_vertices)?;
    let first_alone =
        runs.iter().find(|r| r.name == vinecs_train::loaded_run::without_motion_offsets_name(&runs[0].name));
    write_figures(&capture, &runs[0], first_alone, &evaluation, &out)?;
    for name in &metrics.order {
        let m = metrics.methods[name];
        let vertex = metrics.vertex_error.get(name).map(|e| format!(", vertex error {e:.3} cm")).unwrap_or_default();
        println!(
            "{name:>14}: chamfer {:.3} cm (M2S {:.3}, S2M {:.3}), Hausdorff {:.2} / {:.2} cm{vertex}",
            m.chamfer, m.m2s, m.s2m, m.hausdorff_m2s, m.hausdorff_s2m
        );
    }
    print!("{}", vinecs_eval::report::pose_dependence_line(&metrics));
    if let Some(report) = &pose_errors {
        print!("{}", vinecs_eval::pose_error::summary_lines(report));
        vinecs_datasets::error::write_json(&out.join("pose_errors.json"), report)?;
        vinecs_datasets::error::write_atomically(
            &out.join("pose_errors.csv"),
            vinecs_eval::pose_error::csv(report).as_bytes(),
        )?;
    }
    let coverage = vinecs_eval::pose_coverage::pose_coverage(&capture, &runs[0].character.weights);
    print!("{}", vinecs_eval::pose_coverage::summary_line(&coverage));
    write_pose_coverage(&coverage, &out)?;
    if let Some(fitted) = &fitted {
        vinecs_datasets::writer::write_motion(&out.join(FITTED_TEST_MOTION), &fitted.runs[0])?;
        if let Some(line) = test_pose_errors(&capture, fitted)? {
            print!("{line}");
        }
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// `pose_coverage.csv` (every joint but the root) and `pose_coverage.png` (the joints with
/// blended skin, the farthest from the training poses first).
fn write_pose_coverage(coverage: &[vinecs_eval::pose_coverage::JointCoverage], out: &Path) -> anyhow::Result<()> {
    vinecs_datasets::error::write_atomically(
        &out.join("pose_coverage.csv"),
        vinecs_eval::pose_coverage::csv(coverage).as_bytes(),
    )?;
    let mut shown = vinecs_eval::pose_coverage::blended_farthest_first(coverage);
    shown.truncate(40);
    // The chart's first row is at the bottom: the farthest joint goes last, on top.
    shown.reverse();
    let names: Vec<&str> = shown.iter().map(|c| c.joint.as_str()).collect();
    let degrees: Vec<f32> = shown.iter().map(|c| c.largest_degrees as f32).collect();
    vinecs_train::figures::plot_joint_degrees(
        &names,
        &degrees,
        "test rotation farthest from every training rotation, per joint (degrees)",
        &out.join("pose_coverage.png"),
    )
}

/// Where `eval --fit-test-poses` keeps the first run's fitted test poses (motion format).
const FITTED_TEST_MOTION: &str = "fitted_test_motion.json";

/// The test frames' poses fitted with the initial weights and with each run's skinning.
fn fit_test_poses(capture: &Capture, runs: &[LoadedRun]) -> anyhow::Result<FittedTestPoses> {
    use vinecs_train::batch_losses::PosesSkinning;
    use vinecs_train::test_pose_fitting::fit_test_poses;
    let initial = fit_test_poses(&RunDir::new(&runs[0].dir), capture, PosesSkinning::Initial, true)?;
    let runs = runs
        .iter()
        .map(|run| fit_test_poses(&RunDir::new(&run.dir), capture, PosesSkinning::Model, true))
        .collect::<anyhow::Result<_>>()?;
    Ok(FittedTestPoses { initial, runs })
}

/// The test poses' errors, given and fitted, where the capture knows the true poses.
fn test_pose_errors(capture: &Capture, fitted: &FittedTestPoses) -> anyhow::Result<Option<String>> {
    let Some((_, truth)) = vinecs_datasets::perturb::read_perturbation(capture)? else { return Ok(None) };
    let test = &capture.subject.test;
    let error = |poses: &std::collections::BTreeMap<u32, vinecs::Pose>| pose_errors(capture, test, poses, &truth);
    let given = error(&capture.motion)?;
    let (initial, run) = (error(&fitted.initial)?, error(&fitted.runs[0])?);
    Ok(Some(format!(
        "test poses against the truth: given {:.2} deg per joint, root {:.2} cm; fitted with the initial weights {:.2} deg, {:.2} cm; with the run's skinning {:.2} deg, {:.2} cm\n",
        given.mean_rotation_degrees,
        given.root_translation_cm,
        initial.mean_rotation_degrees,
        initial.root_translation_cm,
        run.mean_rotation_degrees,
        run.root_translation_cm
    )))
}
