//! `eval` end to end: trained skinning poses held-out frames much closer to the ground truth
//! than the initial weights (default capture and a random-motion capture), the report files, and
//! precise errors for runs and captures that do not belong together.

use std::path::{Path, PathBuf};

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::{cesium_man, ensure_default_capture};
use vinecs_datasets::generator::{GeneratorOptions, MotionSource, generate};
use vinecs_eval::evaluate::evaluate;
use vinecs_eval::report::write_report;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::run::{TrainOptions, run_training};

fn train(data: &Path, out: &Path, config: TrainConfig) {
    let options = TrainOptions::new(data, out, config);
    run_training(&options).unwrap();
}

/// The shipped skinning stage alone, over `iterations` (the appearance stages need no check
/// here).
fn skinning_only(iterations: usize) -> TrainConfig {
    let none = StageConfig::new(0, 1e-3);
    TrainConfig {
        skinning: StageConfig { iterations, ..TrainConfig::default().skinning },
        albedo: none.clone(),
        shadow: none.clone(),
        refinement: none,
        ..TrainConfig::default()
    }
}

fn chamfer_of(data: &Path, run: &Path) -> (f64, f64) {
    let capture = Capture::open(data).unwrap();
    let runs = vec![LoadedRun::open(run, &capture).unwrap()];
    let evaluation = evaluate(&capture, &runs, None, None, false).unwrap();
    let metrics = write_report(
        &evaluation,
        &run.join("eval"),
        &capture.subject.name,
        &[],
        runs[0].character.template.vertex_count(),
    )
    .unwrap();
    assert_eq!(metrics.order, ["initial", "ours"]);
    assert_eq!(metrics.frames, capture.subject.test.len());
    for file in ["metrics.json", "per_frame.csv", "table.md"] {
        assert!(run.join("eval").join(file).exists(), "{file}");
    }
    // Generated ground truth has the template's vertices: every row gets a vertex error, and
    // the learned weights must move vertices towards their true places too.
    let vertex = |m: &str| metrics.vertex_error.get(m).copied().unwrap_or_else(|| panic!("no vertex error for {m}"));
    println!("vertex error: initial {:.4} cm, ours {:.4} cm", vertex("initial"), vertex("ours"));
    assert!(vertex("ours") < 0.8 * vertex("initial"), "the learned weights do not bring vertices closer");
    // SkinNet's weights must depend on the pose (a pose input cut off on the way in gives 0),
    // by a fraction of their mass: the initial weights' prior dominates.
    let dependence = metrics.pose_dependence["ours"];
    println!("pose dependence of ours: {dependence:.5}");
    assert!(dependence > 1e-5 && dependence < 0.5, "pose dependence {dependence}");
    assert!(!metrics.pose_dependence.contains_key("initial"), "the initial weights are no run");
    // Every row gets its edge stretch, and the generated ground truth (the template's vertices)
    // its own; skinning a tight character stretches no edge to twice its length at the 99th
    // percentile.
    for method in ["initial", "ours"] {
        let stretch = metrics.edge_stretch[method];
        println!("edge stretch of {method}: p99 {:.3}, max {:.3}", stretch.p99, stretch.max);
        assert!(stretch.p99 > 1.0 && stretch.p99 < 2.0 && stretch.max >= stretch.p99, "{method}: {stretch:?}");
    }
    // CesiumMan's generated parsing labels clothe most of it: the clothing columns are there,
    // and learning brings the clothing's vertices closer too.
    let clothing = |m: &str| metrics.clothing_vertex_error[m];
    println!("clothing vertex error: initial {:.4} cm, ours {:.4} cm", clothing("initial"), clothing("ours"));
    assert!(clothing("ours") < 0.8 * clothing("initial"));
    assert!(metrics.clothing_edge_stretch["ours"].p99 < 2.0, "{:?}", metrics.clothing_edge_stretch);
    let truth = metrics.ground_truth_edge_stretch.expect("the ground truth has the template's vertices");
    println!("edge stretch of the ground truth: p99 {:.3}, max {:.3}", truth.p99, truth.max);
    assert!(truth.p99 > 1.0 && truth.p99 < 2.0, "{truth:?}");
    let table = std::fs::read_to_string(run.join("eval").join("table.md")).unwrap();
    assert!(table.contains("Edge stretch p99 / max") && table.contains("the ground truth's own"), "{table}");
    assert!(table.contains("Clothing vertex error (cm)") && table.contains("Clothing edge stretch"), "{table}");
    assert!(table.contains("Pose dependence of the weights") && table.contains("ours 0."), "{table}");
    (metrics.methods["initial"].chamfer, metrics.methods["ours"].chamfer)
}

#[test]
fn trained_skinning_beats_the_initial_weights() {
    let dir = tempfile::tempdir().unwrap();
    let default = ensure_default_capture(false).unwrap();
    let random = dir.path().join("random");
    let options = GeneratorOptions {
        motion: MotionSource::Random,
        train_frames: 60,
        test_frames: 20,
        seed: 5,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, &random, false).unwrap();
    for (name, data) in [("default", default), ("random", random)] {
        let run = dir.path().join(format!("run-{name}"));
        train(&data, &run, skinning_only(TrainConfig::default().skinning.iterations));
        let (initial, ours) = chamfer_of(&data, &run);
        println!("{name}: chamfer initial {initial:.4} cm, ours {ours:.4} cm");
        // The shipped skinning stage alone removes more than 30% of the initial error on
        // both (measured on the default capture: 56%).
        assert!(ours < 0.7 * initial, "{name}: ours {ours} cm is not 30% below initial {initial} cm");
    }
}

fn small_capture(dir: &Path) -> PathBuf {
    let options =
        GeneratorOptions { views: 4, resolution: 96, train_frames: 3, test_frames: 2, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    dir.to_path_buf()
}

/// A small capture in `dir/capture` and a one-iteration run on it in `dir/run`.
fn small_run(dir: &Path) -> (PathBuf, PathBuf) {
    let data = small_capture(&dir.join("capture"));
    let run = dir.join("run");
    let mut config = skinning_only(1);
    config.vertices = 800;
    train(&data, &run, config);
    (data, run)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

fn open_error(data: &Path, run: &Path) -> String {
    let capture = Capture::open(data).unwrap();
    match LoadedRun::open(run, &capture) {
        Ok(loaded) => {
            evaluate(&capture, &[loaded], None, None, false).err().map(|e| format!("{e:#}")).unwrap_or_default()
        }
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn mismatched_runs_and_captures_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (data, run) = small_run(dir.path());
    assert_eq!(open_error(&data, &run), "");

    // Another capture: same files but another subject.
    let other = dir.path().join("other");
    copy_dir(&data, &other);
    let subject = other.join("subject.json");
    let text = std::fs::read_to_string(&subject).unwrap().replace("\"cesiumman\"", "\"someone-else\"");
    std::fs::write(&subject, text).unwrap();
    let err = open_error(&other, &run);
    assert!(err.contains("run.json") && err.contains("another capture") && err.contains("someone-else"), "{err}");

    // Missing ground truth for a test frame.
    let missing = dir.path().join("missing");
    copy_dir(&data, &missing);
    let capture = Capture::open(&missing).unwrap();
    let frame = capture.subject.test[1];
    let gt = capture.gt_path(frame).unwrap();
    std::fs::remove_file(&gt).unwrap();
    let err = open_error(&missing, &run);
    assert!(
        err.contains(&gt.with_extension("").display().to_string())
            && err.contains("ground-truth")
            && err.contains(&format!("test frame {frame}")),
        "{err}"
    );

    // A template whose weights have another joint count than the skeleton.
    let broken = dir.path().join("broken-run");
    copy_dir(&run, &broken);
    let summary = broken.join("character").join("character.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    value["joints"].as_array_mut().unwrap().pop();
    std::fs::write(&summary, value.to_string()).unwrap();
    let err = open_error(&data, &broken);
    assert!(err.contains("character.json") && err.contains("18 joints") && err.contains("19"), "{err}");

    // Networks damaged in the middle of the file: refused by name, not used.
    let damaged = dir.path().join("damaged-run");
    copy_dir(&run, &damaged);
    let file = damaged.join("skinning.bpk");
    let mut bytes = std::fs::read(&file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 64].fill(0xff);
    std::fs::write(&file, bytes).unwrap();
    let err = open_error(&data, &damaged);
    assert!(err.contains("skinning.bpk"), "{err}");

    // Bytes set to 0x7F: finite parameters of 3.4e38, which would make every metric NaN.
    let huge = dir.path().join("huge-run");
    copy_dir(&run, &huge);
    let file = huge.join("skinning.bpk");
    let mut bytes = std::fs::read(&file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle - 256..middle + 256].fill(0x7f);
    std::fs::write(&file, bytes).unwrap();
    let err = open_error(&data, &huge);
    assert!(err.contains("skinning.bpk") && err.contains("at most"), "{err}");

    // A ground-truth PLY with bytes after its last element, and one with a vertex far out.
    let trailing = dir.path().join("trailing");
    copy_dir(&data, &trailing);
    let gt = Capture::open(&trailing).unwrap().gt_path(frame).unwrap();
    let mut bytes = std::fs::read(&gt).unwrap();
    bytes.extend_from_slice(&[0u8; 4096]);
    std::fs::write(&gt, bytes).unwrap();
    let err = open_error(&trailing, &run);
    assert!(err.contains(&gt.display().to_string()) && err.contains("4096 bytes after"), "{err}");
    let mut mesh = vinecs::mesh_io::read_mesh(&Capture::open(&data).unwrap().gt_path(frame).unwrap()).unwrap();
    mesh.positions[0].x = 1e30;
    vinecs::mesh_io::write_ply(&gt, &mesh).unwrap();
    let err = open_error(&trailing, &run);
    assert!(err.contains(&gt.display().to_string()) && err.contains("vertex 0"), "{err}");
}

#[test]
fn a_refused_evaluation_leaves_the_last_report_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let (_, run) = small_run(dir.path());
    let eval = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_eval"))
            .arg("--run")
            .arg(&run)
            .args(args)
            .env("RUST_LOG", "error")
            .output()
            .unwrap()
    };
    assert!(eval(&["--no-resolutions"]).status.success());
    // The run names its capture by an absolute path: eval from another folder finds it.
    let elsewhere = tempfile::tempdir().unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_eval"))
        .arg("--run")
        .arg(std::path::absolute(&run).unwrap())
        .arg("--no-resolutions")
        .current_dir(elsewhere.path())
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let report = run.join("eval").join("metrics.json");
    let written = std::fs::read(&report).unwrap();
    let modified = std::fs::metadata(&report).unwrap().modified().unwrap();
    for bad in [["--resolutions", "0"], ["--resolutions", "1000000"]] {
        let output = eval(&bad);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains("--resolutions") && stderr.contains(bad[1]), "{stderr}");
    }
    // Refused after the run and its capture are open and the test frames read: reference
    // weights that are not a .npy file.
    let not_weights = dir.path().join("weights.npy");
    std::fs::write(&not_weights, b"not a numpy file").unwrap();
    let output = eval(&["--no-resolutions", "--weights", not_weights.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains(&not_weights.display().to_string()), "{stderr}");
    assert_eq!(std::fs::read(&report).unwrap(), written);
    assert_eq!(std::fs::metadata(&report).unwrap().modified().unwrap(), modified);
}
