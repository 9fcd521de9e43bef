//! What supervises the skinning, checked where the truth is known: every loss term at the
//! character's true weights against the initial ones (`probe`), scan supervision from
//! ground-truth surfaces of the training frames, and its error without them.

use std::path::Path;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{Deformation, GeneratorOptions, GroundTruthFrames, TEMPLATE_WEIGHTS, generate};
use vinecs_models::ComputeDevice;
use vinecs_train::character::TrainingCharacter;
use vinecs_train::config::{AlbedoFrames, LossTerm, StageConfig, Supervision, TrainConfig};
use vinecs_train::data::ViewCache;
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::model::{ModelSpec, Variant};
use vinecs_train::prepare::{PrepareOptions, prepare};
use vinecs_train::probe::probe_losses;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::sampling::iteration_rng;
use vinecs_train::stage::Stage;
use vinecs_train::trainer::Trainer;

fn capture(dir: &Path, deform: Deformation, gt_frames: GroundTruthFrames) -> std::path::PathBuf {
    let options = GeneratorOptions {
        views: 6,
        resolution: 160,
        train_frames: 12,
        test_frames: 3,
        deform,
        gt_frames,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    dir.to_path_buf()
}

#[test]
fn the_true_weights_score_better_on_the_data_term() {
    let dir = tempfile::tempdir().unwrap();
    for deform in [Deformation::Lbs, Deformation::Dqs] {
        let data = capture(&dir.path().join(format!("{deform:?}")), deform, GroundTruthFrames::Test);
        let capture = Capture::open(&data).unwrap();
        let config = TrainConfig { vertices: 1500, ..TrainConfig::default() };
        let prepared_dir = dir.path().join(format!("prepared-{deform:?}"));
        let options = PrepareOptions { vertices: config.vertices, ..PrepareOptions::default() };
        prepare(&capture, &options).unwrap().write(&prepared_dir, &capture, &options).unwrap();
        let character = TrainingCharacter::read(&prepared_dir, capture.skeleton.len()).unwrap();
        let template = capture.template().unwrap().unwrap();
        let j = character.joints;
        let truth = vinecs_datasets::weights_file::read_weights_onto(
            &data.join(TEMPLATE_WEIGHTS),
            &template,
            j,
            &character.template.positions,
        )
        .unwrap();
        let device = ComputeDevice::default_compiled().burn_device().unwrap();
        let views = ViewCache::new(&capture, 1 << 28);
        let cameras: Vec<(usize, vinecs::Camera)> = capture.cameras.iter().cloned().enumerate().collect();
        let spec = ModelSpec::new(&config, Variant::Static, &character.template, j);
        let trainer =
            Trainer::new(&config, device, character.clone(), &capture, cameras, &views, &spec.skin_net.encoding);
        let at_initial = probe_losses(&trainer, &spec, &character.weights).unwrap();
        let at_truth = probe_losses(&trainer, &spec, &truth).unwrap();
        println!("{deform:?}: initial {at_initial:?}\n{deform:?}: truth   {at_truth:?}");
        assert!(
            at_truth.silhouette < 0.8 * at_initial.silhouette,
            "{deform:?}: silhouette at the truth {} vs initial {}",
            at_truth.silhouette,
            at_initial.silhouette
        );
        assert!(
            at_truth.geodesic < at_initial.geodesic,
            "{deform:?}: geodesic at the truth {} vs initial {}",
            at_truth.geodesic,
            at_initial.geodesic
        );
        // The smoothness of the posed mesh hardly tells the two apart, and must not favour
        // the initial weights.
        assert!(
            at_truth.laplacian_plain <= 1.01 * at_initial.laplacian_plain,
            "{deform:?}: Laplacian at the truth {} vs initial {}",
            at_truth.laplacian_plain,
            at_initial.laplacian_plain
        );
        // In pixels squared: the truth sits within about a pixel of every mask edge.
        assert!(at_truth.silhouette < 3.0, "{deform:?}: silhouette at the truth {} px^2", at_truth.silhouette);
    }
}

fn options(data: &Path, out: &Path, config: TrainConfig) -> TrainOptions {
    TrainOptions { cache_bytes: 1 << 28, ..TrainOptions::new(data, out, config) }
}

#[test]
fn scans_supervise_the_skinning_stages_alone() {
    let dir = tempfile::tempdir().unwrap();
    let data = capture(&dir.path().join("capture"), Deformation::Dqs, GroundTruthFrames::All);
    let stage = |iterations| StageConfig::new(iterations, 1e-3);
    let config = TrainConfig {
        vertices: 1200,
        supervision: Supervision::Scans,
        scan_skinning: stage(30),
        albedo: stage(5),
        shadow: stage(5),
        refinement: stage(3),
        ..TrainConfig::default()
    };
    let out = dir.path().join("run");
    let summary = run_training(&options(&data, &out, config.clone())).unwrap();
    assert_eq!(summary.stages.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["skinning", "refinement"]);
    let losses = parse_losses_csv(&out.join("losses.csv")).unwrap();
    assert!(
        losses.iter().all(|r| r.term(LossTerm::Scan) > 0.0
            && r.term(LossTerm::Silhouette) == 0.0
            && r.term(LossTerm::Rendering) == 0.0),
        "scan supervision used another data term"
    );
    let mean = |rows: &[vinecs_train::loss_log::LossRecord]| {
        rows.iter().map(|r| r.term(LossTerm::Scan)).sum::<f32>() / rows.len() as f32
    };
    let (first, last) = (mean(&losses[..5]), mean(&losses[25..30]));
    assert!(last < first, "the scan loss did not fall: {first} -> {last}");

    // Without scans of the training frames: an error naming the missing file and the flag.
    let images_only = capture(&dir.path().join("no-scans"), Deformation::Lbs, GroundTruthFrames::Test);
    let err = run_training(&options(&images_only, &dir.path().join("run-no-scans"), config))
        .expect_err("trained from scans that do not exist");
    let text = format!("{err:#}");
    assert!(
        text.contains("000000.ply") && text.contains("--supervision scans") && text.contains("training frame 0"),
        "{text}"
    );
}

#[test]
fn the_albedo_stage_fits_the_canonical_frame_unless_told_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    let data = capture(&dir.path().join("capture"), Deformation::Lbs, GroundTruthFrames::Test);
    let mut capture = Capture::open(&data).unwrap();
    // A canonical frame outside the training split, so that no draw can pick it by chance.
    let canonical = capture.subject.test[0];
    capture.subject.canonical_frame = canonical;
    let options = PrepareOptions { vertices: 800, ..PrepareOptions::default() };
    let prepared_dir = dir.path().join("prepared");
    prepare(&capture, &options).unwrap().write(&prepared_dir, &capture, &options).unwrap();
    let character = TrainingCharacter::read(&prepared_dir, capture.skeleton.len()).unwrap();
    let device = ComputeDevice::default_compiled().burn_device().unwrap();
    let views = ViewCache::new(&capture, 1 << 26);
    let cameras: Vec<(usize, vinecs::Camera)> = capture.cameras.iter().cloned().enumerate().collect();
    for albedo_frames in [AlbedoFrames::Canonical, AlbedoFrames::Training] {
        let config = TrainConfig { vertices: 800, albedo_frames, ..TrainConfig::default() };
        let spec = ModelSpec::new(&config, Variant::Full, &character.template, character.joints);
        let trainer = Trainer::new(
            &config,
            device.clone(),
            character.clone(),
            &capture,
            cameras.clone(),
            &views,
            &spec.skin_net.encoding,
        );
        for stage in [Stage::Skinning, Stage::Albedo, Stage::Shadow, Stage::Refinement] {
            for iteration in 0..5 {
                let frames: Vec<u32> = trainer
                    .sampler()
                    .iteration_frames(stage, &mut iteration_rng(config.seed, stage.index(), iteration))
                    .iter()
                    .map(|f| f.frame)
                    .collect();
                if stage == Stage::Albedo && albedo_frames == AlbedoFrames::Canonical {
                    assert_eq!(frames, [canonical]);
                } else {
                    assert_eq!(frames.len(), config.frames_per_iteration, "{stage:?}");
                    assert!(
                        frames.iter().all(|f| capture.subject.train.contains(f)),
                        "{stage:?} {albedo_frames:?}: {frames:?}"
                    );
                }
            }
        }
    }
}
