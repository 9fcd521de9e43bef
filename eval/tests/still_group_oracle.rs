//! `scripts/still-group-oracle.py` on a run of CesiumMan's production rig, whose scale, helper
//! and end-effector joints never turn: the oracle keeps every still group's true total weight
//! at every vertex, splits it inside the group as the run's initial weights do (not as the
//! truth does), and `eval --weights` takes it as a reference row. The Python interpreter is
//! `$VINECS_PYTHON` or `python3` (numpy and scipy: scripts/requirements-cross-check.txt).

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, MotionSource, RigStyle, generate};
use vinecs_datasets::weights_file::read_weights;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::run::{TrainOptions, run_training};

#[test]
fn the_oracle_keeps_each_still_groups_true_total_and_the_initial_split() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    let options = GeneratorOptions {
        motion: MotionSource::Random,
        rig: RigStyle::Production,
        views: 2,
        resolution: 64,
        train_frames: 6,
        test_frames: 2,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, &data, false).unwrap();
    let run = dir.path().join("run");
    let none = StageConfig::new(0, 1e-3);
    let config = TrainConfig {
        vertices: 800,
        skinning: StageConfig { iterations: 1, ..TrainConfig::default().skinning },
        albedo: none.clone(),
        shadow: none.clone(),
        refinement: none,
        ..TrainConfig::default()
    };
    run_training(&TrainOptions::new(&data, &run, config)).unwrap();
    let model: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("model.json")).unwrap()).unwrap();
    let groups: Vec<usize> = serde_json::from_value(model["skin_net"]["joint_groups"].clone()).unwrap();
    let group_count = groups.iter().max().unwrap() + 1;
    assert!(group_count < groups.len(), "the production rig has still joints: {groups:?}");

    let python = std::env::var("VINECS_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/still-group-oracle.py");
    let out = dir.path().join("oracle.npy");
    let output = std::process::Command::new(&python)
        .arg(script)
        .args([&run, &data, &out])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}; install scripts/requirements-cross-check.txt"));
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));

    let capture = Capture::open(&data).unwrap();
    let (v, j) = (capture.template().unwrap().unwrap().vertex_count(), capture.skeleton.len());
    let oracle = read_weights(&out, v, j).unwrap();
    let truth = read_weights(&data.join("template/weights.npy"), v, j).unwrap();
    let totals = |w: &[f32]| {
        let mut t = vec![0f32; group_count];
        w.iter().zip(&groups).for_each(|(w, &g)| t[g] += w);
        t
    };
    let mut moved = 0f32;
    for (o, t) in oracle.chunks(j).zip(truth.chunks(j)) {
        assert!((o.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        for (a, b) in totals(o).iter().zip(totals(t)) {
            assert!((a - b).abs() < 1e-3, "a group's total {a} against the truth's {b}");
        }
        moved += o.iter().zip(t).map(|(a, b)| (a - b).abs()).sum::<f32>();
    }
    // Inside the groups the split is the initial weights', which differ from the truth's.
    assert!(moved / v as f32 > 0.01, "the oracle is the truth: {}", moved / v as f32);
    // eval takes it as a reference row.
    let reference = vinecs_eval::evaluate::ReferenceWeights::read(
        &out,
        &capture,
        &vinecs_train::loaded_run::LoadedRun::open(&run, &capture).unwrap(),
    );
    assert!(reference.is_ok(), "{:?}", reference.err());
}
