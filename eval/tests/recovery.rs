//! Learning must learn: on a generated capture whose truth is known (LBS with the character's
//! own weights), training starts from weights that are wrong in a known way (the true weights
//! diffused over the surface) and must remove at least half of the Chamfer error on held-out
//! frames, with the shipped training defaults (the skinning stages and their losses).

use std::path::Path;

use glam::Vec3;
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, TEMPLATE_WEIGHTS, generate};
use vinecs_eval::evaluate::{ReferenceWeights, evaluate};
use vinecs_train::config::TrainConfig;
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::loss_log::parse_losses_csv;
use vinecs_train::model::Variant;
use vinecs_train::run::{TrainOptions, run_training};

/// `rounds` of `w <- (w + mean of the one-ring's w) / 2` over the surface, with texture-seam
/// duplicates (vertices at one position) sharing their rows.
fn diffuse(mesh: &vinecs::TriMesh, weights: &[f32], joints: usize, rounds: usize) -> Vec<f32> {
    let mut group: std::collections::HashMap<[u32; 3], usize> = std::collections::HashMap::new();
    let ids: Vec<usize> = mesh
        .positions
        .iter()
        .map(|p: &Vec3| {
            let key = p.to_array().map(f32::to_bits);
            let next = group.len();
            *group.entry(key).or_insert(next)
        })
        .collect();
    let groups = group.len();
    let mut neighbours = vec![Vec::new(); groups];
    for (v, ring) in vinecs::topology::one_ring(mesh).iter().enumerate() {
        neighbours[ids[v]].extend(ring.iter().map(|&u| ids[u as usize]).filter(|&g| g != ids[v]));
    }
    let mut rows = vec![vec![0f32; joints]; groups];
    for (v, &g) in ids.iter().enumerate() {
        rows[g].copy_from_slice(&weights[v * joints..][..joints]);
    }
    for _ in 0..rounds {
        rows = (0..groups)
            .map(|g| {
                let ring = &neighbours[g];
                (0..joints)
                    .map(|j| {
                        0.5 * rows[g][j]
                            + 0.5 * ring.iter().map(|&u| rows[u][j]).sum::<f32>() / ring.len().max(1) as f32
                    })
                    .collect()
            })
            .collect();
    }
    ids.iter().flat_map(|&g| rows[g].clone()).collect()
}

fn chamfers(data: &Path, run: &Path, truth: &Path) -> (f64, f64, f64) {
    let capture = Capture::open(data).unwrap();
    let loaded = LoadedRun::open(run, &capture).unwrap();
    let reference = ReferenceWeights::read(truth, &capture, &loaded).unwrap();
    let evaluation = evaluate(&capture, &[loaded], Some(&reference), None, false).unwrap();
    assert_eq!(evaluation.methods.len(), 3, "{:?}", evaluation.methods);
    let mean = |method: &str| evaluation.mean(method).chamfer;
    (mean(&evaluation.methods[0]), mean(&evaluation.methods[1]), mean(&evaluation.methods[2]))
}

#[test]
fn training_removes_half_of_a_known_initial_error() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    let options = GeneratorOptions {
        views: 8,
        resolution: 192,
        train_frames: 48,
        test_frames: 12,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, &data, false).unwrap();
    let capture = Capture::open(&data).unwrap();
    let template = capture.template().unwrap().unwrap();
    let j = capture.skeleton.len();
    let truth = data.join(TEMPLATE_WEIGHTS);
    let wrong = diffuse(
        &template,
        &vinecs_datasets::weights_file::read_weights(&truth, template.vertex_count(), j).unwrap(),
        j,
        40,
    );
    let wrong_path = dir.path().join("diffused.npy");
    vinecs_datasets::weights_file::write_weights(&wrong_path, &wrong, j).unwrap();

    let run = dir.path().join("run");
    let options = TrainOptions {
        variant: Variant::NoRend,
        initial_weights: Some(wrong_path),
        ..TrainOptions::new(&data, &run, TrainConfig::default())
    };
    let summary = run_training(&options).unwrap();
    // The optimiser moved SkinNet in every iteration.
    let losses = parse_losses_csv(&run.join("losses.csv")).unwrap();
    assert!(losses.iter().all(|r| r.gradient_norm > 0.0 && r.update_ratio > 0.0), "a step without gradient or update");
    let (initial, ours, reference) = chamfers(&data, &run, &truth);
    println!(
        "recovery: chamfer initial (diffused truth) {initial:.4} cm, ours {ours:.4} cm, true weights {reference:.4} cm, {:.1} s",
        summary.total_seconds
    );
    assert!(
        initial > 2.0 * reference + 0.1,
        "the diffused weights are too close to the truth: {initial} vs {reference} cm"
    );
    assert!(
        ours - reference <= 0.5 * (initial - reference),
        "training removed only {:.0}% of the error ({initial:.4} -> {ours:.4} cm, truth {reference:.4} cm)",
        100.0 * (initial - ours) / (initial - reference)
    );
}
