//! The ONNX export of a run with motion offsets: its two graphs give burn's offsets in tract
//! and in onnxruntime; the runtime and `animate` pose the test frames, each after the two
//! frames before it, as eval does (offsets included, canonical or in the root's posed frame); a
//! still pose has none; an earlier export without them still opens and poses with the skinning
//! alone. Both forms of the offsets' network (the shipped basis and the per-point MLP) export.

mod common;

use std::path::Path;

use common::{Case, run_python_check, trained_run_with_offsets, trained_run_with_offsets_of_rank, write_case};

use glam::Vec3;
use vinecs_datasets::Capture;
use vinecs_models::burn::tensor::{Tensor, TensorData};
use vinecs_models::nets::OffsetSpace;
use vinecs_runtime::Character;
use vinecs_runtime::graph::Graph;
use vinecs_train::data::{frame_poses, motion_window};
use vinecs_train::loaded_run::LoadedRun;

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn max_distance(a: &[[f32; 3]], b: &[Vec3]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(a, b)| (Vec3::from(*a) - *b).length()).fold(0.0, f32::max)
}

/// The two offsets graphs of `export` (of `run`) in tract and, after `onnx.checker`'s full
/// check, in onnxruntime against burn's network on the template at the test frames; returns the
/// point features and the per-frame graph for the checks after it.
fn check_graphs_against_burn(run: &LoadedRun, capture: &Capture, export: &Path, dir: &Path) -> (Vec<f32>, Graph) {
    let config = run.model.spec.motion_offset_net.as_ref().expect("the run learned motion offsets");
    let net = run.model.motion_offsets.as_ref().expect("the run keeps its motion offsets");
    let device = run.device.clone();
    let tensor =
        |values: &[f32], shape: [usize; 2]| Tensor::<2>::from_data(TensorData::new(values.to_vec(), shape), &device);
    let test = frame_poses(capture, &capture.subject.test);
    let (n, j) = (run.character.template.vertex_count(), run.character.joints);
    let (e, m) = (config.encoding.dims(), config.motion_dims());
    let form = format!("basis rank {}", config.basis_rank);

    // The graphs in tract against burn's network on the template, test frame by test frame.
    let positions: Vec<[f32; 3]> = run.character.template.positions.iter().map(|p| p.to_array()).collect();
    let encoded = values(config.encoding.encode(&positions, &device));
    let burn_features = values(net.point_features(tensor(&encoded, [n, e])));
    let h = burn_features.len() / n;
    let point_graph = Graph::load(&export.join("motion_offset_net_points.onnx"), &[vec![n, e]], &[n, h]).unwrap();
    let features = point_graph.run(&[(&encoded, &[n, e])]).unwrap();
    let features_error = max_abs(&features, &burn_features);
    println!("{form}: motion_offset_net_points: tract max abs error {features_error:.3e}");
    assert!(features_error < 1e-5, "tract's point features differ from burn's by {features_error}");
    let shapes = [vec![n, h], vec![1, 3 * j], vec![1, m]];
    let graph = Graph::load(&export.join("motion_offset_net.onnx"), &shapes, &[n, 3]).unwrap();
    let (mut burn_offsets, mut tract_offsets) = (Vec::new(), Vec::new());
    for pose in &test {
        let offsets = run
            .model
            .motion_offsets_at(&run.points, tensor(&pose.normalized, [1, 3 * j]), tensor(&pose.motion, [1, m]))
            .unwrap();
        burn_offsets.extend(values(offsets));
        tract_offsets.extend(
            graph.run(&[(&features, &[n, h]), (&pose.normalized, &[1, 3 * j]), (&pose.motion, &[1, m])]).unwrap(),
        );
    }
    let largest = burn_offsets.iter().fold(0.0f32, |a, b| a.max(b.abs()));
    assert!(largest > 1e-4, "the trained offsets must move the surface (largest {largest} m)");
    let offsets_error = max_abs(&tract_offsets, &burn_offsets);
    println!("{form}: motion_offset_net: tract max abs error {offsets_error:.3e}, largest offset {largest:.3e} m");
    assert!(offsets_error < 1e-5, "tract's offsets differ from burn's by {offsets_error}");

    // The same in onnxruntime, after onnx.checker's full check, the two graphs in a folder of
    // their own.
    let (graphs, cases) = (dir.join("offset-graphs"), dir.join("cases"));
    std::fs::create_dir_all(&graphs).unwrap();
    std::fs::create_dir_all(&cases).unwrap();
    for file in ["motion_offset_net_points.onnx", "motion_offset_net.onnx"] {
        std::fs::copy(export.join(file), graphs.join(file)).unwrap();
    }
    let poses: Vec<f32> = test.iter().flat_map(|p| p.normalized.clone()).collect();
    let motions: Vec<f32> = test.iter().flat_map(|p| p.motion.clone()).collect();
    let frames = test.len();
    for case in [
        Case {
            graph: "motion_offset_net_points",
            inputs: vec![("encoded_points", encoded, vec![n, e])],
            expected: (burn_features.clone(), vec![n, h]),
        },
        Case {
            graph: "motion_offset_net",
            inputs: vec![
                ("point_features", burn_features, vec![n, h]),
                ("pose", poses, vec![frames, 3 * j]),
                ("motion", motions, vec![frames, m]),
            ],
            expected: (burn_offsets, vec![frames, n, 3]),
        },
    ] {
        write_case(&cases, &case);
    }
    run_python_check(&graphs, &cases, 2);
    (features, graph)
}

#[test]
fn motion_offsets_export_to_onnx_and_the_runtime_follows_the_motion() {
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run_with_offsets(&dir.path().join("run"), [10, 5, 5], 15);
    let export = dir.path().join("export");
    vinecs_export::export_run(&run, &capture, &export).unwrap();
    let (features, graph) = check_graphs_against_burn(&run, &capture, &export, dir.path());
    let config = run.model.spec.motion_offset_net.as_ref().expect("the run learned motion offsets");
    let test = frame_poses(&capture, &capture.subject.test);
    let (n, j, m) = (run.character.template.vertex_count(), run.character.joints, config.motion_dims());
    let h = features.len() / n;

    // The runtime poses each test frame after the capture's two frames before it as eval does.
    let character = Character::open(&export).unwrap();
    assert!(character.has_motion_offsets());
    let runtime_pose = |pose: &vinecs::Pose| {
        let rotations: Vec<[f32; 3]> = pose.rotations.iter().map(|r| r.to_array()).collect();
        character.checked_pose(&rotations, pose.root_translation.to_array()).unwrap()
    };
    let mut worst = 0.0f32;
    for pose in &test {
        let window = motion_window(&capture, pose.frame, capture.pose(pose.frame).unwrap()).map(runtime_pose);
        let got = character.pose_in_motion([&window[0], &window[1], &window[2]]).unwrap();
        worst = worst.max(max_distance(&got, &run.pose(pose)));
    }
    println!("runtime vs eval posing with motion offsets: max vertex distance {worst:.3e} m");
    assert!(worst < 1e-5, "the runtime poses test frames {worst} m away from eval");
    // A still motion has no offsets (`zero_when_still`, the default): the graph gives none, so
    // the runtime may skip it.
    let still_motion = vec![0.0f32; m];
    let still =
        graph.run(&[(&features, &[n, h]), (&test[0].normalized, &[1, 3 * j]), (&still_motion, &[1, m])]).unwrap();
    let largest_still = still.iter().fold(0.0f32, |a, o| a.max(o.abs()));
    assert!(largest_still < 1e-6, "the graph offsets a still pose by {largest_still} m");
    let manifest = vinecs_runtime::Manifest::read(&export).unwrap();
    assert!(manifest.motion_offsets.as_ref().is_some_and(|o| o.zero_when_still));
    let rest = runtime_pose(capture.pose(test[0].frame).unwrap());
    let offsets = character.motion_offsets([&rest, &rest, &rest]).unwrap().unwrap();
    assert!(offsets.iter().all(|o| *o == Vec3::ZERO));

    // `animate` follows a motion file in its order: the test split's frames as a clip of their
    // own, as eval sees them.
    let motion: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(capture.root.join("motion.json")).unwrap()).unwrap();
    let frames: Vec<serde_json::Value> = motion["frames"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| capture.subject.test.contains(&(f["frame"].as_u64().unwrap() as u32)))
        .cloned()
        .collect();
    let test_motion = dir.path().join("test-motion.json");
    std::fs::write(&test_motion, serde_json::json!({ "frames": frames }).to_string()).unwrap();
    let posed = dir.path().join("posed");
    vinecs_runtime::animate::animate(&export, &test_motion, &posed, false).unwrap();
    let mut animate_error = 0.0f32;
    for pose in &test {
        let mesh = vinecs::mesh_io::read_ply(&posed.join(format!("{:06}.ply", pose.frame))).unwrap();
        let got: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
        animate_error = animate_error.max(max_distance(&got, &run.pose(pose)));
    }
    println!("animate vs eval with motion offsets: max vertex distance {animate_error:.3e} m");
    assert!(animate_error < 1e-5, "animate poses test frames {animate_error} m from eval's");

    // An earlier export, without the offsets, opens and poses with the skinning alone.
    let earlier = dir.path().join("earlier");
    std::fs::create_dir_all(&earlier).unwrap();
    for entry in std::fs::read_dir(&export).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("motion_offset_net") {
            std::fs::copy(&path, earlier.join(&name)).unwrap();
        }
    }
    let manifest_path = earlier.join("character.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest_path).unwrap()).unwrap();
    manifest.as_object_mut().unwrap().remove("motion_offsets").expect("the export describes its offsets");
    std::fs::write(&manifest_path, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();
    let skinning_alone = Character::open(&earlier).unwrap();
    assert!(!skinning_alone.has_motion_offsets());
    let alone = run.without_motion_offsets().unwrap();
    let pose = &test[test.len() / 2];
    let got = skinning_alone.pose(&runtime_pose(capture.pose(pose.frame).unwrap())).unwrap();
    let error = max_distance(&got, &alone.pose(pose));
    assert!(error < 1e-5, "the export without offsets poses {error} m from the skinning alone");
    // ... where the offsets had moved the surface.
    let with = max_distance(&got, &run.pose(pose));
    assert!(with > 1e-5, "the offsets moved test frame {} by only {with} m", pose.frame);

    // The same network applied in the root's posed frame (`space = "posed"`).
    let mut posed_run = run.clone();
    posed_run.model.spec.motion_offset_net.as_mut().unwrap().space = OffsetSpace::Posed;
    let posed_export = dir.path().join("export-posed");
    vinecs_export::export_run(&posed_run, &capture, &posed_export).unwrap();
    let posed_character = Character::open(&posed_export).unwrap();
    let (mut worst, mut apart) = (0.0f32, 0.0f32);
    for pose in &test {
        let window = motion_window(&capture, pose.frame, capture.pose(pose.frame).unwrap()).map(runtime_pose);
        let got = posed_character.pose_in_motion([&window[0], &window[1], &window[2]]).unwrap();
        worst = worst.max(max_distance(&got, &posed_run.pose(pose)));
        apart = apart.max(max_distance(&got, &run.pose(pose)));
    }
    println!(
        "runtime vs eval with posed-frame offsets: max vertex distance {worst:.3e} m ({apart:.3e} m from canonical)"
    );
    assert!(worst < 1e-5, "the runtime poses posed-frame offsets {worst} m away from eval");
    assert!(apart > 1e-5, "posed-frame offsets must differ from canonical ones (by {apart} m)");

    // An export whose graph is not the offsets' (SkinNet's in its place) is refused by name.
    std::fs::copy(export.join("skin_net.onnx"), export.join("motion_offset_net.onnx")).unwrap();
    let error = Character::open(&export).err().expect("a wrong graph is refused").to_string();
    assert!(error.contains("motion_offset_net.onnx"), "{error}");
}

#[test]
fn the_per_point_form_of_the_offsets_exports_too() {
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run_with_offsets_of_rank(&dir.path().join("run"), [2, 1, 1], 15, 0);
    assert_eq!(run.model.spec.motion_offset_net.as_ref().unwrap().basis_rank, 0);
    let export = dir.path().join("export");
    vinecs_export::export_run(&run, &capture, &export).unwrap();
    check_graphs_against_burn(&run, &capture, &export, dir.path());
    let character = Character::open(&export).unwrap();
    let test = frame_poses(&capture, &capture.subject.test);
    let pose = &test[test.len() / 2];
    let runtime_pose = |pose: &vinecs::Pose| {
        let rotations: Vec<[f32; 3]> = pose.rotations.iter().map(|r| r.to_array()).collect();
        character.checked_pose(&rotations, pose.root_translation.to_array()).unwrap()
    };
    let window = motion_window(&capture, pose.frame, capture.pose(pose.frame).unwrap()).map(runtime_pose);
    let got = character.pose_in_motion([&window[0], &window[1], &window[2]]).unwrap();
    let error = max_distance(&got, &run.pose(pose));
    assert!(error < 1e-5, "the runtime poses test frame {} {error} m from eval", pose.frame);
}
