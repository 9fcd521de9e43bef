//! The ONNX export of a trained CesiumMan run, checked in tract (through vinecs-runtime) and in
//! onnxruntime / onnx.checker (Python, `$VINECS_PYTHON` or `python3`) against burn's forward
//! passes; the runtime poses test frames as `eval` does; exports are byte-identical; bad export
//! directories, motions and poses give clear errors.

mod common;

use common::{Case, run_python_check, trained_run, write_case};

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vinecs_models::burn::tensor::{Tensor, TensorData};
use vinecs_models::nets::skin_net::prior_logits;
use vinecs_runtime::graph::Graph;
use vinecs_runtime::manifest::FORMAT_VERSION;
use vinecs_runtime::{Character, RuntimeError};
use vinecs_train::data::frame_poses;
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::model::Skinning;

/// `count` random points on the template's surface with their initial weights (barycentric).
fn surface_points(run: &LoadedRun, count: usize) -> (Vec<[f32; 3]>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let template = &run.character.template;
    let j = run.character.joints;
    let (mut points, mut weights) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let face = template.faces[rng.random_range(0..template.faces.len())];
        let (u, v): (f32, f32) = (rng.random(), rng.random());
        let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
        let b = [1.0 - u - v, u, v];
        let p = (0..3).fold(glam::Vec3::ZERO, |acc, k| acc + template.positions[face[k] as usize] * b[k]);
        points.push(p.to_array());
        for joint in 0..j {
            weights.push((0..3).map(|k| b[k] * run.character.weights[face[k] as usize * j + joint]).sum::<f32>());
        }
    }
    (points, weights)
}

fn values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

const POINTS: usize = 1000;
const POSES: usize = 10;

#[test]
fn exported_graphs_equal_burn_in_tract_and_onnxruntime() {
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run(&dir.path().join("run"), [25, 10, 10]);
    let export = dir.path().join("export");
    vinecs_export::export_run(&run, &capture, &export).unwrap();
    let device = run.device.clone();
    let spec = &run.model.spec;
    let j = spec.joints;
    let (points, initial) = surface_points(&run, POINTS);
    let tensor =
        |values: &[f32], shape: [usize; 2]| Tensor::<2>::from_data(TensorData::new(values.to_vec(), shape), &device);
    let train = &capture.subject.train;
    let frames: Vec<u32> = (0..POSES).map(|k| train[k * train.len() / POSES]).collect();
    let poses: Vec<f32> = frame_poses(&capture, &frames).iter().flat_map(|p| p.normalized.clone()).collect();

    // SkinNet: the trained forward (all poses at once) against the graph, pose by pose.
    let Skinning::Net(net) = &run.model.skinning else { panic!("the full method has a SkinNet") };
    let encoded = values(spec.skin_net.encoding.encode(&points, &device));
    let e = spec.skin_net.encoding.dims();
    let prior = values(prior_logits(tensor(&initial, [POINTS, j])));
    let burn_weights = net
        .forward(tensor(&encoded, [POINTS, e]), tensor(&poses, [POSES, 3 * j]), tensor(&prior, [POINTS, j]))
        .into_data()
        .try_into_vec::<f32>()
        .unwrap();
    let moved = max_abs(&burn_weights[..POINTS * j], &initial);
    assert!(moved > 1e-3, "the trained SkinNet must differ from the initial weights (moved {moved})");
    // The point graph once, then the pose graph on its features.
    let burn_features = values(net.point_features(tensor(&encoded, [POINTS, e])));
    let h = burn_features.len() / POINTS;
    let points_graph = Graph::load(&export.join("skin_net_points.onnx"), &[vec![POINTS, e]], &[POINTS, h]).unwrap();
    let features = points_graph.run(&[(&encoded, &[POINTS, e])]).unwrap();
    let features_error = max_abs(&features, &burn_features);
    println!("skin_net_points: tract max abs error {features_error:.3e}");
    assert!(features_error < 1e-5, "tract SkinNet point features differ from burn by {features_error}");
    let graph =
        Graph::load(&export.join("skin_net.onnx"), &[vec![POINTS, h], vec![1, 3 * j], vec![POINTS, j]], &[POINTS, j])
            .unwrap();
    let mut tract_weights = Vec::new();
    for k in 0..POSES {
        let pose = &poses[k * 3 * j..(k + 1) * 3 * j];
        tract_weights
            .extend(graph.run(&[(&features, &[POINTS, h]), (pose, &[1, 3 * j]), (&prior, &[POINTS, j])]).unwrap());
    }
    let skin_error = max_abs(&tract_weights, &burn_weights);
    println!("skin_net: tract max abs error {skin_error:.3e}");
    assert!(skin_error < 1e-5, "tract SkinNet differs from burn by {skin_error}");

    // AlbedoNet and ShadowNet on the same points (poses, normals and view directions random).
    let ea = spec.albedo_net.encoding.dims();
    let encoded_albedo = values(spec.albedo_net.encoding.encode(&points, &device));
    let burn_albedo = values(run.model.albedo.forward(tensor(&encoded_albedo, [POINTS, ea])));
    let graph = Graph::load(&export.join("albedo_net.onnx"), &[vec![POINTS, ea]], &[POINTS, 3]).unwrap();
    let albedo_error = max_abs(&graph.run(&[(&encoded_albedo, &[POINTS, ea])]).unwrap(), &burn_albedo);
    println!("albedo_net: tract max abs error {albedo_error:.3e}");
    assert!(albedo_error < 1e-5, "tract AlbedoNet differs from burn by {albedo_error}");

    let es = spec.shadow_net.encoding.dims();
    let encoded_shadow = values(spec.shadow_net.encoding.encode(&points, &device));
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let point_poses: Vec<f32> =
        (0..POINTS).flat_map(|i| poses[(i % POSES) * 3 * j..(i % POSES + 1) * 3 * j].to_vec()).collect();
    let mut unit = || {
        let v = glam::Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        v.normalize_or(glam::Vec3::Z).to_array()
    };
    let normals: Vec<f32> = (0..POINTS).flat_map(|_| unit()).collect();
    let views: Vec<f32> = (0..POINTS).flat_map(|_| unit()).collect();
    let shadow = run.model.shadow.as_ref().expect("the full method has a ShadowNet");
    let burn_shading = values(shadow.forward(
        tensor(&encoded_shadow, [POINTS, es]),
        tensor(&point_poses, [POINTS, 3 * j]),
        tensor(&normals, [POINTS, 3]),
        tensor(&views, [POINTS, 3]),
    ));
    assert!(burn_shading.iter().any(|s| (s - 1.0).abs() > 1e-4), "the trained ShadowNet must not be constant 1");
    let shapes = [vec![POINTS, es], vec![POINTS, 3 * j], vec![POINTS, 3], vec![POINTS, 3]];
    let graph = Graph::load(&export.join("shadow_net.onnx"), &shapes, &[POINTS, burn_shading.len() / POINTS]).unwrap();
    let tract_shading = graph
        .run(&[
            (&encoded_shadow, &[POINTS, es]),
            (&point_poses, &[POINTS, 3 * j]),
            (&normals, &[POINTS, 3]),
            (&views, &[POINTS, 3]),
        ])
        .unwrap();
    let shadow_error = max_abs(&tract_shading, &burn_shading);
    println!("shadow_net: tract max abs error {shadow_error:.3e}");
    assert!(shadow_error < 1e-5, "tract ShadowNet differs from burn by {shadow_error}");

    // The same cases in onnxruntime, after onnx.checker's full check of every file.
    let cases = dir.path().join("cases");
    std::fs::create_dir_all(&cases).unwrap();
    let cases_list = [
        Case {
            graph: "skin_net_points",
            inputs: vec![("encoded_points", encoded, vec![POINTS, e])],
            expected: (burn_features.clone(), vec![POINTS, h]),
        },
        Case {
            graph: "skin_net",
            inputs: vec![
                ("point_features", burn_features, vec![POINTS, h]),
                ("pose", poses.clone(), vec![POSES, 3 * j]),
                ("prior_logits", prior, vec![POINTS, j]),
            ],
            expected: (burn_weights, vec![POSES, POINTS, j]),
        },
        Case {
            graph: "albedo_net",
            inputs: vec![("encoded_points", encoded_albedo, vec![POINTS, ea])],
            expected: (burn_albedo, vec![POINTS, 3]),
        },
        Case {
            graph: "shadow_net",
            inputs: vec![
                ("encoded_points", encoded_shadow, vec![POINTS, es]),
                ("poses", point_poses, vec![POINTS, 3 * j]),
                ("normals", normals, vec![POINTS, 3]),
                ("view_directions", views, vec![POINTS, 3]),
            ],
            expected: (burn_shading, vec![POINTS, 1]),
        },
    ];
    for case in &cases_list {
        write_case(&cases, case);
    }
    run_python_check(&export, &cases, 4);

    // The runtime and `animate` pose the test frames as eval does.
    let character = Character::open(&export).unwrap();
    assert_eq!(character.vertex_count(), run.character.template.vertex_count());
    let test_poses = frame_poses(&capture, &capture.subject.test);
    let mut worst = 0.0f32;
    for pose in &test_poses {
        let expected = run.pose(pose);
        let source = capture.pose(pose.frame).unwrap();
        let rotations: Vec<[f32; 3]> = source.rotations.iter().map(|r| r.to_array()).collect();
        let got = character.pose_from(&rotations, source.root_translation.to_array()).unwrap();
        for (a, b) in got.iter().zip(&expected) {
            worst = worst.max((glam::Vec3::from(*a) - *b).length());
        }
    }
    println!("runtime vs eval posing: max vertex distance {worst:.3e} m over {} test frames", test_poses.len());
    assert!(worst < 1e-5, "the runtime poses test frames {worst} m away from eval");
    // SkinNet split over threads gives the weights one thread does, within the tolerance the
    // graphs are held to against burn (each thread's share is cut into blocks of its own
    // length, and tract's kernels tile by it).
    let one_thread = Character::open_with_threads(&export, 1).unwrap();
    let split = Character::open_with_threads(&export, 2).unwrap();
    assert_eq!(
        (one_thread.threads(), split.threads()),
        (1, 2),
        "the template has {} vertices",
        character.vertex_count()
    );
    let pose = one_thread.checked_pose(&vec![[0.3, -0.2, 0.1]; one_thread.joint_count()], [0.0; 3]).unwrap();
    let threads_error = max_abs(&one_thread.weights(&pose).unwrap(), &split.weights(&pose).unwrap());
    assert!(threads_error < 1e-5, "two threads' weights differ from one thread's by {threads_error}");
    let posed = dir.path().join("posed");
    let files = vinecs_runtime::animate::animate(&export, &capture.root.join("motion.json"), &posed, false).unwrap();
    assert_eq!(files.len(), capture.motion.len());
    let mut animate_error = 0.0f32;
    for pose in &test_poses {
        let mesh = vinecs::mesh_io::read_ply(&posed.join(format!("{:06}.ply", pose.frame))).unwrap();
        let expected = run.pose(pose);
        let error = mesh.positions.iter().zip(&expected).map(|(a, b)| (*a - *b).length()).fold(0.0, f32::max);
        animate_error = animate_error.max(error);
    }
    println!("animate vs eval: max vertex distance {animate_error:.3e} m over {} test frames", test_poses.len());
    assert!(animate_error < 1e-5, "animate poses test frames {animate_error} m from eval's");

    // `pose` poses with the exact network, as eval does.
    let exact = dir.path().join("exact");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_pose"))
        .arg("--run")
        .arg(&run.dir)
        .arg("--motion")
        .arg(capture.root.join("motion.json"))
        .arg("--out")
        .arg(&exact)
        .status()
        .unwrap();
    assert!(status.success());
    let test_frame = capture.subject.test[0];
    let expected = run.pose(&test_poses[0]);
    let mesh = vinecs::mesh_io::read_ply(&exact.join(format!("{test_frame:06}.ply"))).unwrap();
    let pose_error = mesh.positions.iter().zip(&expected).map(|(a, b)| (*a - *b).length()).fold(0.0, f32::max);
    assert!(pose_error < 1e-6, "pose's frame {test_frame} is {pose_error} m from eval's");

    // Exporting the same run again gives the same bytes.
    let again = dir.path().join("again");
    let summary = vinecs_export::export_run(&run, &capture, &again).unwrap();
    for file in &summary.files {
        assert_eq!(
            std::fs::read(export.join(file)).unwrap(),
            std::fs::read(again.join(file)).unwrap(),
            "{file} differs"
        );
    }

    bad_inputs(&export, dir.path(), &character);
    bad_command_inputs(&run.dir, &capture, dir.path());
}

/// Runs one of this package's commands; returns whether it succeeded and its stderr.
fn command(name: &str, args: &[&std::ffi::OsStr]) -> (bool, String) {
    let binary = match name {
        "pose" => env!("CARGO_BIN_EXE_pose"),
        _ => env!("CARGO_BIN_EXE_export"),
    };
    let output = std::process::Command::new(binary).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{name} panicked: {stderr}");
    (output.status.success(), stderr)
}

/// `pose` and `export` on out-of-range motions, damaged networks and output paths that may
/// not be written: one clear error, nothing written.
fn bad_command_inputs(run: &Path, capture: &vinecs_datasets::Capture, scratch: &Path) {
    let j = capture.skeleton.len();
    let huge = scratch.join("huge_motion.json");
    let mut rotations = vec![[0.0f64; 3]; j];
    rotations[3] = [1e30, 0.0, 0.0];
    let frame =
        serde_json::json!({"frames": [{"frame": 7, "root_translation": [0.0, 0.0, 0.0], "rotations": rotations}]});
    std::fs::write(&huge, frame.to_string()).unwrap();
    let out = scratch.join("never-posed");
    let (ok, message) = command(
        "pose",
        &["--run".as_ref(), run.as_os_str(), "--motion".as_ref(), huge.as_os_str(), "--out".as_ref(), out.as_os_str()],
    );
    assert!(!ok && message.contains("huge_motion.json") && message.contains("rotations[3]"), "{message}");
    assert!(!out.exists(), "a refused `pose` wrote {}", out.display());
    let glb = scratch.join("never.glb");
    let (ok, message) = command(
        "export",
        &[
            "--run".as_ref(),
            run.as_os_str(),
            "--format".as_ref(),
            "gltf".as_ref(),
            "--motion".as_ref(),
            huge.as_os_str(),
            "--out".as_ref(),
            glb.as_os_str(),
        ],
    );
    assert!(!ok && message.contains("rotations[3]"), "{message}");
    assert!(!glb.exists(), "a refused export wrote {}", glb.display());

    // An output folder that holds something else is refused before any work.
    let occupied = scratch.join("occupied");
    std::fs::create_dir_all(&occupied).unwrap();
    std::fs::write(occupied.join("notes.txt"), "mine").unwrap();
    let (ok, message) = command("export", &["--run".as_ref(), run.as_os_str(), "--out".as_ref(), occupied.as_os_str()]);
    assert!(!ok && message.contains("--out") && message.contains("not empty"), "{message}");
    assert_eq!(std::fs::read_dir(&occupied).unwrap().count(), 1, "the occupied folder was written into");

    // Networks whose bytes were overwritten with 0x7F: finite parameters of 3.4e38, which
    // would pose every vertex at NaN.
    let damaged = scratch.join("damaged-run");
    copy_tree(run, &damaged);
    let file = damaged.join("skinning.bpk");
    let mut bytes = std::fs::read(&file).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle - 256..middle + 256].fill(0x7F);
    std::fs::write(&file, bytes).unwrap();
    let out = scratch.join("never-posed-damaged");
    let motion = capture.root.join("motion.json");
    let (ok, message) = command(
        "pose",
        &[
            "--run".as_ref(),
            damaged.as_os_str(),
            "--motion".as_ref(),
            motion.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
    );
    assert!(!ok && message.contains("skinning.bpk"), "{message}");
    assert!(!out.exists());
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        match entry.file_type().unwrap().is_dir() {
            true => copy_tree(&entry.path(), &target),
            false => {
                std::fs::copy(entry.path(), target).unwrap();
            }
        }
    }
}

fn copy_export(from: &Path, to: &Path) -> PathBuf {
    copy_tree(from, to);
    to.to_path_buf()
}

fn open_error(dir: &Path) -> String {
    match Character::open(dir) {
        Ok(_) => panic!("{} opened", dir.display()),
        Err(e) => e.to_string(),
    }
}

fn bad_inputs(export: &Path, scratch: &Path, character: &Character) {
    // A directory of another format version.
    let old = copy_export(export, &scratch.join("old"));
    let manifest = old.join("character.json");
    let text = std::fs::read_to_string(&manifest).unwrap().replacen(
        &format!("\"version\": {FORMAT_VERSION}"),
        "\"version\": 1",
        1,
    );
    std::fs::write(&manifest, text).unwrap();
    let message = open_error(&old);
    assert!(message.contains("character.json") && message.contains("version"), "{message}");

    // A rest rotation that is not a unit quaternion (scaled by 2).
    let scaled = copy_export(export, &scratch.join("scaled"));
    let manifest = scaled.join("character.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let rotation = &mut value["skeleton"][1]["rotation"];
    *rotation =
        serde_json::json!(rotation.as_array().unwrap().iter().map(|v| 2.0 * v.as_f64().unwrap()).collect::<Vec<_>>());
    std::fs::write(&manifest, serde_json::to_string_pretty(&value).unwrap()).unwrap();
    let message = open_error(&scaled);
    assert!(
        message.contains("character.json") && message.contains("skeleton[1]") && message.contains("unit quaternion"),
        "{message}"
    );

    // A missing graph.
    let missing = copy_export(export, &scratch.join("missing"));
    std::fs::remove_file(missing.join("skin_net.onnx")).unwrap();
    let message = open_error(&missing);
    assert!(message.contains("skin_net.onnx") && message.contains("missing"), "{message}");

    // A template that does not match the manifest.
    let truncated = copy_export(export, &scratch.join("truncated"));
    let bytes = std::fs::read(truncated.join("template.ply")).unwrap();
    std::fs::write(truncated.join("template.ply"), &bytes[..bytes.len() - 7]).unwrap();
    let message = open_error(&truncated);
    assert!(message.contains("template.ply") && message.contains("bytes"), "{message}");

    // A motion with another joint count, and poses with NaN or too few rotations.
    let motion = scratch.join("motion.json");
    std::fs::write(&motion, r#"{"frames": [{"frame": 4, "root_translation": [0, 0, 0], "rotations": [[0, 0, 0]]}]}"#)
        .unwrap();
    let message =
        vinecs_runtime::animate::animate(export, &motion, &scratch.join("never"), false).unwrap_err().to_string();
    assert!(
        message.contains("motion.json") && message.contains("frames[0]") && message.contains("joints"),
        "{message}"
    );
    let j = character.joint_count();
    let mut rotations = vec![[0.0f32; 3]; j];
    rotations[2][1] = f32::NAN;
    let error = character.pose_from(&rotations, [0.0; 3]).unwrap_err();
    assert!(matches!(&error, RuntimeError::Input { field, .. } if field == "pose.rotations[2]"), "{error}");
    let error = character.pose_from(&rotations[..j - 1], [0.0; 3]).unwrap_err();
    assert!(error.to_string().contains("joints"), "{error}");

    // Rotations far beyond any tracker's are refused; the longest accepted still poses finitely.
    rotations[2] = [1e30, 0.0, 0.0];
    let error = character.pose_from(&rotations, [0.0; 3]).unwrap_err();
    assert!(matches!(&error, RuntimeError::Input { field, .. } if field == "pose.rotations[2]"), "{error}");
    rotations[2] = [999.0, 0.0, 0.0];
    let posed = character.pose_from(&rotations, [0.0; 3]).unwrap();
    assert!(posed.iter().flatten().all(|x| x.is_finite()), "999 radians posed a vertex at NaN");
    let far = character.pose_from(&vec![[0.0; 3]; j], [2e4, 0.0, 0.0]).unwrap_err();
    assert!(far.to_string().contains("root_translation"), "{far}");

    // A motion file with such a rotation: refused before the output folder appears.
    let mut frame_rotations = vec![[0.0f64; 3]; j];
    frame_rotations[1] = [1e30, 0.0, 0.0];
    let frame = serde_json::json!({"frames": [{"frame": 4, "root_translation": [0.0, 0.0, 0.0], "rotations": frame_rotations}]});
    std::fs::write(&motion, frame.to_string()).unwrap();
    let never = scratch.join("never");
    let message = vinecs_runtime::animate::animate(export, &motion, &never, false).unwrap_err().to_string();
    assert!(message.contains("frames[0]") && message.contains("rotations[1]"), "{message}");
    assert!(!never.exists(), "a refused animate left {}", never.display());

    // A byte-order mark before the JSON (some editors write one) is ignored; the output
    // folder of an earlier animate is replaced, one holding anything else is refused.
    let still = vec![[0.0f64; 3]; j];
    let zero = serde_json::json!({"frames": [{"frame": 4, "root_translation": [0.0, 0.0, 0.0], "rotations": still}]});
    std::fs::write(&motion, format!("\u{feff}{zero}")).unwrap();
    let posed = scratch.join("posed-again");
    assert_eq!(vinecs_runtime::animate::animate(export, &motion, &posed, false).unwrap().len(), 1);
    assert_eq!(vinecs_runtime::animate::animate(export, &motion, &posed, false).unwrap().len(), 1);
    std::fs::write(posed.join("notes.txt"), "mine").unwrap();
    let message = vinecs_runtime::animate::animate(export, &motion, &posed, false).unwrap_err().to_string();
    assert!(message.contains("--out") && message.contains("not empty"), "{message}");
    assert!(posed.join("notes.txt").exists());

    // Manifest values that would make every weight NaN.
    let edit_manifest = |name: &str, change: &dyn Fn(&mut serde_json::Value)| -> String {
        let dir = copy_export(export, &scratch.join(name));
        let manifest = dir.join("character.json");
        let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
        change(&mut value);
        std::fs::write(&manifest, serde_json::to_string_pretty(&value).unwrap()).unwrap();
        open_error(&dir)
    };
    let message = edit_manifest("flat", &|v| v["skinning"]["point_graph"]["encoding"]["half_extent"] = 0.0.into());
    assert!(message.contains("skinning.point_graph.encoding.half_extent"), "{message}");
    let message = edit_manifest("epsilon", &|v| v["skinning"]["prior_epsilon"] = (-1.0).into());
    assert!(message.contains("prior_epsilon"), "{message}");
    let message = edit_manifest("escape", &|v| v["albedo_net"]["file"] = "../albedo_net.onnx".into());
    assert!(message.contains("albedo_net.file"), "{message}");

    // Another graph in SkinNet's place: an error naming it, not a panic inside tract.
    let swapped = copy_export(export, &scratch.join("swapped"));
    std::fs::copy(swapped.join("albedo_net.onnx"), swapped.join("skin_net.onnx")).unwrap();
    let message = open_error(&swapped);
    assert!(message.contains("skin_net.onnx") && message.contains("character.json"), "{message}");

    // A template vertex far out of range.
    let far = copy_export(export, &scratch.join("far"));
    let mut template = vinecs_runtime::ply::read_ply(&far.join("template.ply")).unwrap();
    template.positions[0] = [1e30, 0.0, 0.0];
    template.normals = None;
    template.colors = None;
    vinecs_runtime::ply::write_ply(&far.join("template.ply"), &template.positions, &template.faces).unwrap();
    let message = open_error(&far);
    assert!(message.contains("template.ply") && message.contains("vertex 0"), "{message}");
}
