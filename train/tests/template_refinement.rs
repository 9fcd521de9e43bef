//! Template refinement where the truth is known: a generated capture's template inflated
//! along its normals is refined by stage 1 from the training frames' silhouettes and comes
//! back towards the true surface.

use std::path::Path;

use vinecs::TriMesh;
use vinecs::closest_point::SurfaceQuery;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs::surface_metrics::{SAMPLES_PER_SQUARE_METRE, compare, sample_surface};
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, generate};
use vinecs_train::config::{StageConfig, TemplateRefinementConfig, TemplateRefinementMode, TrainConfig};
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::run::{TrainOptions, run_training};
use vinecs_train::run_dir::RunDir;
use vinecs_train::stage::Stage;

/// Chamfer distance (cm) of `mesh` to `truth`.
fn chamfer(mesh: &TriMesh, truth: &TriMesh) -> f64 {
    let truth_samples = sample_surface(truth, SAMPLES_PER_SQUARE_METRE, 1);
    let samples = sample_surface(mesh, SAMPLES_PER_SQUARE_METRE, 2);
    compare(mesh, &samples, &SurfaceQuery::new(truth).unwrap(), &truth_samples).unwrap().chamfer
}

fn inflate(path: &Path, distance: f32) -> TriMesh {
    let truth = read_mesh(path).unwrap();
    let mut inflated = truth.clone();
    inflated.compute_normals();
    let normals = inflated.normals.clone().unwrap();
    for (p, n) in inflated.positions.iter_mut().zip(normals) {
        *p += n * distance;
    }
    inflated.normals = None;
    write_mesh(path, &inflated).unwrap();
    truth
}

#[test]
fn stage_one_pulls_an_inflated_template_back_to_the_true_surface() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    let options =
        GeneratorOptions { views: 6, resolution: 160, train_frames: 12, test_frames: 2, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, &data, false).unwrap();
    // A centimetre is about a pixel in these views.
    let truth = inflate(&Capture::open(&data).unwrap().template_path(), 0.01);

    let config = TrainConfig {
        vertices: 1500,
        skinning: StageConfig { iterations: 300, learning_rate: 1e-3, decay: 0.05 },
        albedo: StageConfig::new(0, 1e-3),
        shadow: StageConfig::new(0, 1e-3),
        refinement: StageConfig::new(0, 1e-3),
        template_refinement: TemplateRefinementConfig {
            mode: TemplateRefinementMode::On,
            ..TemplateRefinementConfig::default()
        },
        ..TrainConfig::default()
    };
    let out = dir.path().join("run");
    let summary =
        run_training(&TrainOptions { cache_bytes: 1 << 28, ..TrainOptions::new(&data, &out, config) }).unwrap();

    let character = RunDir::new(&out).character();
    let unrefined = read_mesh(&character.unrefined_template()).unwrap();
    let refined = read_mesh(&character.template()).unwrap();
    let (before, after) = (chamfer(&unrefined, &truth), chamfer(&refined, &truth));
    eprintln!("inflated template {before:.3} cm -> refined {after:.3} cm from the truth");
    // Measured 1.76 -> 1.14 cm; the silhouettes of these 160 px views resolve about a pixel
    // (1 cm), and a capture's own template refined the same way moves about 0.5 cm outwards.
    assert!(
        after < 0.8 * before,
        "refinement did not move the template towards the truth: {before:.3} -> {after:.3} cm"
    );
    let report = summary.template_refinement.expect("train_summary.json records the refinement");
    assert!(report.mean_offset > 0.003, "{report:?}");
    let losses = parse_losses_csv(&RunDir::new(&out).losses_csv()).unwrap();
    assert!(
        losses
            .iter()
            .filter(|r| r.stage == Stage::Skinning)
            .all(|r| r.term(vinecs_train::config::LossTerm::TemplateSmoothness) > 0.0 || r.iteration == 0)
    );
    // The checkpoint no longer holds the offsets once they are baked.
    assert!(!RunDir::new(&out).checkpoint().join("template_offsets.bpk").exists());
}
