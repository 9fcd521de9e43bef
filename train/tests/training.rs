//! Training runs on a small capture rendered from CesiumMan: every stage on every compiled
//! device, the run directory contract, iteration-0 equality with the initial weights, a
//! SIGKILLed run resumed from its last checkpoint, and the albedo stage's cached pixels against
//! posing the canonical frame each iteration.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::error::read_json;
use vinecs_datasets::generator::{GeneratorOptions, generate};
use vinecs_models::ComputeDevice;
use vinecs_models::burn::tensor::Tensor;
use vinecs_train::character::TrainingCharacter;
use vinecs_train::config::{LossTerm, StageConfig, TemplateRefinementConfig, TemplateRefinementMode, TrainConfig};
use vinecs_train::data::frame_poses;
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::model::{CharacterModel, ModelSpec, QueryPoints, Variant};
use vinecs_train::optimizer::{new_optimizer, step_module};
use vinecs_train::run::{TrainOptions, run_training, with_run_trainer};
use vinecs_train::run_dir::{RunDir, TrainSummary};
use vinecs_train::stage::Stage;

fn small_capture(dir: &Path) -> PathBuf {
    let options =
        GeneratorOptions { views: 4, resolution: 128, train_frames: 6, test_frames: 2, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    dir.to_path_buf()
}

fn quick_config(iterations: [usize; 4], checkpoint_every: usize) -> TrainConfig {
    let stage = |iterations| StageConfig::new(iterations, 1e-3);
    TrainConfig {
        vertices: 1200,
        views_per_iteration: 2,
        pixels_per_view: 256,
        checkpoint_every,
        skinning: stage(iterations[0]),
        albedo: stage(iterations[1]),
        shadow: stage(iterations[2]),
        refinement: stage(iterations[3]),
        ..TrainConfig::default()
    }
}

fn options(data: &Path, out: &Path, config: TrainConfig, device: ComputeDevice, variant: Variant) -> TrainOptions {
    TrainOptions { variant, device, cache_bytes: 1 << 28, ..TrainOptions::new(data, out, config) }
}

/// The small capture in `dir/capture` and a full run of `config` on it in `dir/run`.
fn small_run(dir: &Path, config: TrainConfig) -> (PathBuf, PathBuf) {
    let data = small_capture(&dir.join("capture"));
    let out = dir.join("run");
    run_training(&options(&data, &out, config, ComputeDevice::default_compiled(), Variant::Full)).unwrap();
    (data, out)
}

#[test]
fn every_stage_runs_on_every_device_and_writes_the_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    let data = small_capture(&dir.path().join("capture"));
    for device in ComputeDevice::compiled() {
        let out = dir.path().join(format!("run-{device}"));
        let summary =
            run_training(&options(&data, &out, quick_config([3, 2, 2, 3], 2), device, Variant::Full)).unwrap();
        assert_eq!(summary.backend, device.to_string());
        assert_eq!(
            summary.stages.iter().map(|s| (s.name.as_str(), s.iterations)).collect::<Vec<_>>(),
            [("skinning", 3), ("albedo", 2), ("shadow", 2), ("refinement", 3)]
        );
        let run = RunDir::new(&out);
        for path in [
            run.config(),
            run.model(),
            run.info(),
            run.losses_csv(),
            run.losses_png(),
            run.summary(),
            out.join("skinning.bpk"),
            out.join("albedo_net.bpk"),
            out.join("shadow_net.bpk"),
            run.character().join("template.obj"),
        ] {
            assert!(path.exists(), "{device}: {} missing", path.display());
        }
        let losses = parse_losses_csv(&run.losses_csv()).unwrap();
        assert_eq!(losses.len(), 10);
        assert!(
            losses
                .iter()
                .filter(|r| r.stage == Stage::Skinning)
                .all(|r| r.term(LossTerm::Silhouette) > 0.0 && r.term(LossTerm::Rendering) == 0.0)
        );
        assert!(
            losses
                .iter()
                .filter(|r| r.stage == Stage::Albedo)
                .all(|r| r.term(LossTerm::Rendering) > 0.0 && r.term(LossTerm::Silhouette) == 0.0)
        );
        assert!(
            losses
                .iter()
                .filter(|r| r.stage == Stage::Refinement)
                .all(|r| r.term(LossTerm::Rendering) > 0.0 && r.term(LossTerm::Silhouette) > 0.0)
        );
        // JSON round trips of f64 may differ in the last bit, so the seconds are compared
        // within a tolerance and everything else exactly.
        let written: TrainSummary = read_json(&run.summary()).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
        assert!(close(written.total_seconds, summary.total_seconds));
        for (w, s) in written.stages.iter().zip(&summary.stages) {
            assert!(
                close(w.seconds, s.seconds)
                    && w.name == s.name
                    && w.iterations == s.iterations
                    && w.final_losses == s.final_losses,
                "{w:?} vs {s:?}"
            );
        }
        assert_eq!(
            (written.backend, written.variant, written.total_iterations, written.resumed, written.stages.len()),
            (summary.backend.clone(), summary.variant, summary.total_iterations, summary.resumed, summary.stages.len())
        );
        // The summary agrees with the loss log: each stage's iterations are its rows, and its
        // final losses its last row (the log rounds to its printed digits).
        assert_eq!(written.total_iterations, losses.len());
        for stage in &written.stages {
            let rows: Vec<_> = losses.iter().filter(|r| r.stage.name() == stage.name).collect();
            assert_eq!(rows.len(), stage.iterations, "{}", stage.name);
            let (last, last_logged) = (stage.final_losses.as_ref().unwrap(), rows.last().unwrap());
            let near = |a: f32, b: f32| (a - b).abs() <= 1e-4 * a.abs().max(b.abs()).max(1e-12);
            assert!(
                last.iteration == last_logged.iteration
                    && near(last.total, last_logged.total)
                    && near(last.term(LossTerm::Silhouette), last_logged.term(LossTerm::Silhouette))
                    && near(last.term(LossTerm::Rendering), last_logged.term(LossTerm::Rendering)),
                "{}: summary {last:?}, log {last_logged:?}",
                stage.name
            );
        }
    }
}

#[test]
fn every_variant_trains() {
    let dir = tempfile::tempdir().unwrap();
    let data = small_capture(&dir.path().join("capture"));
    for variant in [Variant::Static, Variant::NoRend, Variant::AlbedoOnly, Variant::Displacement] {
        let out = dir.path().join(variant.name());
        let summary = run_training(&options(
            &data,
            &out,
            quick_config([2, 1, 1, 2], 10),
            ComputeDevice::default_compiled(),
            variant,
        ))
        .unwrap();
        let stages: Vec<&str> = summary.stages.iter().map(|s| s.name.as_str()).collect();
        match variant {
            Variant::NoRend => assert_eq!(stages, ["skinning", "refinement"]),
            Variant::AlbedoOnly => assert_eq!(stages, ["skinning", "albedo", "refinement"]),
            _ => assert_eq!(stages, ["skinning", "albedo", "shadow", "refinement"]),
        }
        assert!(!out.join("shadow_net.bpk").exists() || variant != Variant::AlbedoOnly);
    }
}

/// A run of no iterations saves networks that pose the template exactly as the initial
/// weights do: loaded back from the run directory, for every variant with a skinning model.
#[test]
fn networks_start_from_the_initial_weights() {
    let dir = tempfile::tempdir().unwrap();
    let data = small_capture(&dir.path().join("capture"));
    let capture = Capture::open(&data).unwrap();
    let device = ComputeDevice::default_compiled().burn_device().unwrap();
    let j = capture.skeleton.len();
    for variant in [Variant::Full, Variant::Static, Variant::Displacement] {
        let out = dir.path().join(variant.name());
        let config = quick_config([0, 0, 0, 0], 10);
        run_training(&options(&data, &out, config, ComputeDevice::default_compiled(), variant)).unwrap();
        let character = TrainingCharacter::read(&out.join("character"), j).unwrap();
        let spec = ModelSpec::read(&RunDir::new(&out).model()).unwrap();
        let points =
            QueryPoints::new(&character.template.positions, &character.weights, j, &spec.skin_net.encoding, &device);
        let model = CharacterModel::new(spec, &points, &device).load(&out).unwrap();
        for pose in frame_poses(&capture, &capture.subject.train) {
            let (transforms, poses) = vinecs_train::data::pose_tensors(&[&pose], j, &device);
            let (posed, _) = model.pose_with_offsets(&points, transforms, poses, None);
            let posed = posed.into_data().try_into_vec::<f32>().unwrap();
            let reference =
                vinecs::lbs::linear_blend_skinning(&character.template.positions, &character.weights, &pose.affines);
            let worst = posed
                .chunks(3)
                .zip(&reference)
                .map(|(p, r)| (glam::Vec3::new(p[0], p[1], p[2]) - *r).length())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "{}: posed mesh differs from the initial weights' by {worst} m", variant.name());
        }
    }
}

#[test]
fn a_killed_run_resumes_from_its_last_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let data = small_capture(&dir.path().join("capture"));
    let config_path = dir.path().join("config.toml");
    let every = 4;
    // With template refinement the checkpoints of stage 1 hold the template offsets too, and
    // the resumed run bakes what they reached.
    let config = TrainConfig {
        template_refinement: TemplateRefinementConfig {
            mode: TemplateRefinementMode::On,
            ..TemplateRefinementConfig::default()
        },
        ..quick_config([400, 3, 3, 3], every)
    };
    std::fs::write(&config_path, config.to_toml()).unwrap();
    let out = dir.path().join("run");
    let train = env!("CARGO_BIN_EXE_train");
    // Resuming names the run only: its capture and configuration are the run's own.
    let args = |resume: bool| {
        let mut command = Command::new(train);
        match resume {
            false => command.arg("--data").arg(&data).arg("--out").arg(&out).arg("--config").arg(&config_path),
            true => command.arg("--out").arg(&out).arg("--resume"),
        };
        command
    };
    let mut child =
        args(false).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().unwrap();
    let state = out.join("checkpoint").join("state.json");
    let started = Instant::now();
    let checkpointed = loop {
        if let Ok(text) = std::fs::read_to_string(&state) {
            let value: serde_json::Value = serde_json::from_str(&text).unwrap();
            let next = value["next_iteration"].as_u64().unwrap();
            if next >= 3 * every as u64 {
                break next;
            }
        }
        assert!(started.elapsed() < Duration::from_secs(240), "no checkpoint within 4 minutes");
        std::thread::sleep(Duration::from_millis(20));
    };
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(!RunDir::new(&out).is_complete());
    let checkpoint = vinecs_train::checkpoint::latest(&RunDir::new(&out)).unwrap();
    assert!(checkpoint.join("template_offsets.bpk").exists(), "stage 1's checkpoint lacks the template offsets");
    let before =
        parse_losses_csv(&vinecs_train::checkpoint::latest(&RunDir::new(&out)).unwrap().join("losses.csv")).unwrap();
    assert!(
        before.len() as u64 >= checkpointed,
        "the checkpoint holds {} records for {checkpointed} iterations",
        before.len()
    );

    let status = args(true).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).output().unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let summary: TrainSummary = read_json(&RunDir::new(&out).summary()).unwrap();
    assert!(summary.resumed);
    let refinement = summary.template_refinement.expect("the resumed run baked the template offsets");
    assert!(refinement.mean_offset > 0.0, "{refinement:?}");
    let after = parse_losses_csv(&RunDir::new(&out).losses_csv()).unwrap();
    // Every iteration of every stage appears exactly once, and what the checkpoint held is
    // kept unchanged.
    let skinning: Vec<usize> = after.iter().filter(|r| r.stage == Stage::Skinning).map(|r| r.iteration).collect();
    assert_eq!(skinning, (0..400).collect::<Vec<_>>());
    assert_eq!(&after[..before.len()], &before[..]);
    assert_eq!(after.len(), 409);
}

/// Flags out of their range are refused before anything is read or written.
#[test]
fn flags_out_of_range_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    for (flag, value, expected) in
        [("--key-tolerance", "500", "expected an RGB distance"), ("--views", "-1", "invalid value '-1'")]
    {
        let output = Command::new(env!("CARGO_BIN_EXE_train"))
            .args(["--data", "no-capture-needed", "--out"])
            .arg(&out)
            .args([flag, value])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(flag) && stderr.contains(expected), "{stderr}");
        assert!(!out.exists());
    }
}

/// Runs `binary` with `args`, which must fail with exit status 1 and no panic; its stderr.
fn refused(binary: &str, args: &[&std::ffi::OsStr]) -> String {
    let output = Command::new(binary).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(1), "{binary} {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// A damaged checkpoint is named by `--resume` before any iteration; option files with
/// unknown keys or values out of range are refused naming the field, before any work
/// (`reconstruct`'s in `reconstruct/tests/cli.rs`).
#[test]
fn damaged_checkpoints_and_option_files_are_refused_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = small_run(dir.path(), quick_config([4, 1, 1, 1], 2));
    let checkpoint = out.join("checkpoint");
    let train = env!("CARGO_BIN_EXE_train");
    let resume = [std::ffi::OsStr::new("--out"), out.as_os_str(), "--resume".as_ref()];
    // As if killed before the end, then each file of the checkpoint damaged in turn.
    std::fs::remove_file(RunDir::new(&out).summary()).unwrap();
    let losses = checkpoint.join("losses.csv");
    let complete = std::fs::read_to_string(&losses).unwrap();
    let cut: String = complete.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(&losses, cut).unwrap();
    let message = refused(train, &resume);
    assert!(message.contains("losses.csv") && message.contains("damaged"), "{message}");
    std::fs::write(&losses, &complete).unwrap();
    let optimizer = checkpoint.join("optimizer.bpk");
    let original = std::fs::read(&optimizer).unwrap();
    let mut bytes = original.clone();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 16].fill(0xFF);
    std::fs::write(&optimizer, bytes).unwrap();
    let message = refused(train, &resume);
    assert!(message.contains("optimizer.bpk") && message.contains("damaged"), "{message}");
    std::fs::write(&optimizer, original).unwrap();

    // Training options: a step no optimiser survives, named by its field.
    let config = dir.path().join("steep.toml");
    std::fs::write(&config, "[skinning]\nlearning_rate = 1e30\n").unwrap();
    let new_run = dir.path().join("new-run");
    let args = [
        std::ffi::OsStr::new("--data"),
        data.as_os_str(),
        "--out".as_ref(),
        new_run.as_os_str(),
        "--config".as_ref(),
        config.as_os_str(),
    ];
    let message = refused(train, &args);
    assert!(message.contains("skinning.learning_rate") && message.contains("(0, 1]"), "{message}");
    assert!(!new_run.exists());

    // A run trained from a relative --data names its capture by an absolute path, so that
    // `eval --run` from any folder finds it.
    std::fs::write(dir.path().join("quick.toml"), quick_config([1, 0, 0, 0], 1).to_toml()).unwrap();
    let output = Command::new(train)
        .current_dir(dir.path())
        .args(["--data", "capture", "--out", "relative-run", "--config", "quick.toml"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let info: vinecs_train::run_dir::RunInfo = read_json(&dir.path().join("relative-run").join("run.json")).unwrap();
    assert!(info.capture.is_absolute() && info.capture.ends_with("capture"), "{}", info.capture.display());
    // And relative to the run, so that the two copied elsewhere together still find each other.
    assert_eq!(info.capture_from_run.as_deref(), Some(Path::new("../capture")));
}

/// The albedo stage's cached canonical pixels (`CanonicalPixels`, what training runs) give the
/// loss of posing, rasterising and shading the canonical frame each iteration, and the same
/// step.
#[test]
fn the_cached_albedo_stage_computes_the_loss_and_step_of_the_uncached_one() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = small_run(dir.path(), quick_config([1, 1, 1, 0], 1));
    let capture = Capture::open(&data).unwrap();
    with_run_trainer(&RunDir::new(&out), &capture, 1 << 26, |trainer, model| {
        let probe_points = trainer.character().points.positions.clone();
        for iteration in 0..3 {
            let (cached, cached_record) = trainer.iteration_losses(&model, Stage::Albedo, iteration)?;
            let (posed, record) = trainer.posed_losses(&model, Stage::Albedo, iteration)?;
            assert!(record.total > 0.0 && cached_record.total.is_finite());
            assert!(
                (cached_record.total - record.total).abs() <= 1e-6 * record.total,
                "iteration {iteration}: cached {} against {}",
                cached_record.total,
                record.total
            );
            // One step from each loss moves AlbedoNet alike.
            let stepped = |total: Tensor<1>| {
                let mut grads = total.backward();
                let (albedo, stats) = step_module(&mut new_optimizer(), 1e-2, model.albedo.clone(), &mut grads);
                assert!(stats.update_ratio > 0.0);
                let moved = CharacterModel { albedo, ..model.clone() };
                moved.albedo_at(probe_points.clone()).into_data().try_into_vec::<f32>().unwrap()
            };
            let (a, b) = (stepped(cached), stepped(posed));
            let largest = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(largest < 1e-5, "iteration {iteration}: the stepped albedos differ by {largest}");
        }
        Ok(())
    })
    .unwrap();
}
