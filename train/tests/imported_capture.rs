//! The end of the DynaCap path: a Skeletool actor rendered as `make-dataset --character`
//! does, written out as a DynaCap-style folder, imported as `import-dynacap` does, and
//! trained on. Training runs every stage on the imported capture, and its silhouette loss
//! falls.

use glam::Vec3;
use vinecs_datasets::Capture;
use vinecs_datasets::dynacap::{ImportOptions, import};
use vinecs_datasets::frame_range::FrameRange;
use vinecs_datasets::generator::{FramePlan, GeneratorOptions, render_capture};
use vinecs_datasets::skeletool::{BoneRule, SkeletoolCharacter, SkeletoolMotion, SkeletoolSkeleton};
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::stage::Stage;

#[path = "../../datasets/tests/common/skeletool_actor.rs"]
mod skeletool_actor;
use skeletool_actor::{fixture, write_actor, write_dynacap};

#[test]
fn training_runs_on_an_imported_dynacap_capture() {
    let tmp = tempfile::tempdir().unwrap();
    let actor_dir = tmp.path().join("actor");
    let character_file = write_actor(&actor_dir);
    let motion_file = fixture("twenty.motion");
    let skeleton = SkeletoolSkeleton::read(&actor_dir.join("actor.skeleton")).unwrap();
    let motion = SkeletoolMotion::read(&motion_file, skeleton.dofs.len()).unwrap();
    let actor = SkeletoolCharacter::load(&character_file, BoneRule::Stem, &[(&motion_file, &motion)]).unwrap();
    let rendered = tmp.path().join("rendered");
    let options = GeneratorOptions { views: 4, resolution: 96, ..GeneratorOptions::default() };
    let plan = FramePlan { poses: actor.conversion.motion(&motion), train: vec![10, 11, 12], test: vec![13] };
    render_capture(&actor.to_character(), &options, &plan, Vec3::Y, &rendered, false).unwrap();

    let dynacap = tmp.path().join("dynacap");
    write_dynacap(&Capture::open(&rendered).unwrap(), &actor_dir, &dynacap, false);
    let imported = tmp.path().join("imported");
    let test_frames = Some(FrameRange { start: 13, end: 14 });
    import(&ImportOptions { test_frames, ..ImportOptions::new(&dynacap, &imported) }, false).unwrap();

    let stage = |iterations| StageConfig::new(iterations, 3e-3);
    let config = TrainConfig {
        vertices: 600,
        skinning: stage(40),
        albedo: stage(5),
        shadow: stage(5),
        refinement: stage(5),
        ..TrainConfig::default()
    };
    let run = tmp.path().join("run");
    let summary = run_training(&TrainOptions::new(&imported, &run, config)).unwrap();
    let iterations: Vec<usize> = summary.stages.iter().map(|s| s.iterations).collect();
    assert_eq!(iterations, [40, 5, 5, 5]);
    let losses = parse_losses_csv(&run.join("losses.csv")).unwrap();
    assert!(losses.iter().all(|l| l.total.is_finite()));
    let skinning: Vec<f32> = losses
        .iter()
        .filter(|l| l.stage == Stage::Skinning)
        .map(|l| l.term(vinecs_train::config::LossTerm::Silhouette))
        .collect();
    let (first, last) = (skinning[..5].iter().sum::<f32>(), skinning[skinning.len() - 5..].iter().sum::<f32>());
    println!("silhouette loss, first 5 / last 5 skinning steps: {first:.3} -> {last:.3}");
    assert!(last < first, "the silhouette loss did not fall on the imported capture ({first} -> {last})");
    assert!(run.join("skinning.bpk").exists());
}
