//! `pose_coverage` on a generated capture: the random motion's test poses are wider than its
//! training poses (the generator's design), so some joints with blended skin turn beyond every
//! training rotation; scored against its own training frames, the same capture is covered.

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, MotionSource, generate};
use vinecs_datasets::weights_file::read_weights;
use vinecs_eval::pose_coverage::{UNSEEN_DEGREES, pose_coverage, summary_line, unseen};

#[test]
fn wider_test_poses_show_as_unseen_and_training_poses_as_covered() {
    let dir = tempfile::tempdir().unwrap();
    let options = GeneratorOptions {
        motion: MotionSource::Random,
        views: 2,
        resolution: 64,
        train_frames: 40,
        test_frames: 20,
        seed: 5,
        ..GeneratorOptions::default()
    };
    generate(&cesium_man().unwrap(), &options, dir.path(), false).unwrap();
    let mut capture = Capture::open(dir.path()).unwrap();
    let vertices = capture.template().unwrap().expect("a generated capture has a template").vertex_count();
    let weights = read_weights(&dir.path().join("template/weights.npy"), vertices, capture.skeleton.len()).unwrap();

    let coverage = pose_coverage(&capture, &weights);
    assert_eq!(coverage.len(), capture.skeleton.len() - 1, "every joint but the root");
    let line = summary_line(&coverage);
    println!("{line}");
    let far = unseen(&coverage);
    assert!(!far.is_empty(), "{line}");
    assert!(far.iter().all(|c| c.largest_degrees > UNSEEN_DEGREES && c.blended_vertices > 0));
    // CesiumMan's skin blends across every joint of its limbs.
    assert!(coverage.iter().filter(|c| c.blended_vertices > 0).count() >= 10, "{coverage:?}");

    capture.subject.test = capture.subject.train[..10].to_vec();
    let covered = pose_coverage(&capture, &weights);
    assert!(covered.iter().all(|c| c.largest_degrees < 0.01), "{covered:?}");
    assert!(summary_line(&covered).starts_with("test poses within the training poses"));
}
