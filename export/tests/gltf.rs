//! The GLB export of a trained CesiumMan run: valid for the Khronos validator (npm), read back
//! by the `gltf` crate, and evaluated here by the glTF 2.0 formulas (node hierarchy, inverse bind
//! matrices, JOINTS_0 / WEIGHTS_0, morph targets before skinning), independently of the
//! exporter's own bake code: with as many targets as training frames it reproduces the learned
//! model on the training frames, and its error falls as K grows. Its clip reads back as a
//! motion for `animate`.

mod common;

use common::trained_run;

use std::path::Path;
use std::process::Command;

use glam::{Mat4, Quat, Vec3};
use vinecs_train::data::frame_pose;

/// The posed vertices of every keyframe, by the glTF 2.0 specification's formulas.
fn evaluate_glb(path: &Path) -> Vec<Vec<Vec3>> {
    let (document, buffers, _) = gltf::import(path).unwrap();
    let mesh_node = document.nodes().find(|n| n.mesh().is_some()).unwrap();
    let skin = mesh_node.skin().unwrap();
    let primitive = mesh_node.mesh().unwrap().primitives().next().unwrap();
    let reader = primitive.reader(|b| Some(&buffers[b.index()]));
    let base: Vec<Vec3> = reader.read_positions().unwrap().map(Vec3::from).collect();
    let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
    let weights: Vec<[f32; 4]> = reader.read_weights(0).unwrap().into_f32().collect();
    let targets: Vec<Vec<Vec3>> =
        reader.read_morph_targets().map(|(p, _, _)| p.unwrap().map(Vec3::from).collect()).collect();
    let inverse_bind: Vec<Mat4> = skin
        .reader(|b| Some(&buffers[b.index()]))
        .read_inverse_bind_matrices()
        .unwrap()
        .map(|m| Mat4::from_cols_array_2d(&m))
        .collect();
    let skin_joints: Vec<usize> = skin.joints().map(|n| n.index()).collect();

    // Keyframe values per node and path.
    let animation = document.animations().next().unwrap();
    let node_count = document.nodes().count();
    let mut rotations: Vec<Option<Vec<Quat>>> = vec![None; node_count];
    let mut translations: Vec<Option<Vec<Vec3>>> = vec![None; node_count];
    let mut morph: Vec<f32> = Vec::new();
    let mut keyframes = 0;
    for channel in animation.channels() {
        let r = channel.reader(|b| Some(&buffers[b.index()]));
        keyframes = r.read_inputs().unwrap().count();
        let node = channel.target().node().index();
        match r.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Rotations(q) => {
                rotations[node] = Some(q.into_f32().map(Quat::from_array).collect())
            }
            gltf::animation::util::ReadOutputs::Translations(t) => {
                translations[node] = Some(t.map(Vec3::from).collect())
            }
            gltf::animation::util::ReadOutputs::MorphTargetWeights(w) => morph = w.into_f32().collect(),
            _ => panic!("unexpected channel"),
        }
    }
    let mut parent = vec![None; node_count];
    for node in document.nodes() {
        for child in node.children() {
            parent[child.index()] = Some(node.index());
        }
    }
    let k = targets.len();
    (0..keyframes)
        .map(|f| {
            let mut global: Vec<Option<Mat4>> = vec![None; node_count];
            fn world(
                i: usize,
                f: usize,
                doc: &gltf::Document,
                parent: &[Option<usize>],
                rotations: &[Option<Vec<Quat>>],
                translations: &[Option<Vec<Vec3>>],
                global: &mut Vec<Option<Mat4>>,
            ) -> Mat4 {
                if let Some(m) = global[i] {
                    return m;
                }
                let (t, r, s) = doc.nodes().nth(i).unwrap().transform().decomposed();
                let t = translations[i].as_ref().map_or(Vec3::from(t), |v| v[f]);
                let r = rotations[i].as_ref().map_or(Quat::from_array(r), |v| v[f]);
                let local = Mat4::from_scale_rotation_translation(Vec3::from(s), r, t);
                let m = match parent[i] {
                    Some(p) => world(p, f, doc, parent, rotations, translations, global) * local,
                    None => local,
                };
                global[i] = Some(m);
                m
            }
            let joint_matrices: Vec<Mat4> = skin_joints
                .iter()
                .zip(&inverse_bind)
                .map(|(&node, ibm)| world(node, f, &document, &parent, &rotations, &translations, &mut global) * *ibm)
                .collect();
            base.iter()
                .enumerate()
                .map(|(i, &b)| {
                    let morphed = (0..k).fold(b, |acc, t| acc + targets[t][i] * morph[f * k + t]);
                    let skin: Mat4 =
                        (0..4).fold(Mat4::ZERO, |acc, c| acc + joint_matrices[joints[i][c] as usize] * weights[i][c]);
                    skin.transform_point3(morphed)
                })
                .collect()
        })
        .collect()
}

fn validate(path: &Path) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/gltf-validator/validate.mjs");
    let output = Command::new("node")
        .arg(script)
        .arg(path)
        .output()
        .expect("node runs (scripts/test.sh installs Node.js and the validator)");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "the validator failed: {}", String::from_utf8_lossy(&output.stderr));
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let issues = &report["issues"];
    assert_eq!(issues["numErrors"], 0, "{stdout}");
    assert_eq!(issues["numWarnings"], 0, "{stdout}");
}

#[test]
fn baked_glb_is_valid_and_reproduces_the_learned_model() {
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run(&dir.path().join("run"), [40, 5, 0]);
    let train: Vec<u32> = capture.subject.train.clone();
    let mut previous = f64::INFINITY;
    // The issue's K values; 128 is at least the training frame count of this capture, so it
    // must reproduce them.
    assert!(train.len() <= 128);
    for k in [0, 8, 32, 128] {
        let file = dir.path().join(format!("k{k}.glb"));
        // The training frames only, so that keyframe f is training frame f.
        let motion: Vec<(u32, vinecs::skeleton::Pose)> =
            train.iter().map(|&f| (f, capture.pose(f).unwrap().clone())).collect();
        let report = vinecs_export::export_gltf(&run, &capture, Some(&motion), k, &file).unwrap();
        validate(&file);
        let posed = evaluate_glb(&file);
        assert_eq!(posed.len(), train.len());
        let mut total = 0.0f64;
        for (vertices, &frame) in posed.iter().zip(&train) {
            let learned = run.pose(&frame_pose(&capture, frame, capture.pose(frame).unwrap()));
            total += vertices.iter().zip(&learned).map(|(a, b)| (*a - *b).length() as f64).sum::<f64>()
                / learned.len() as f64;
        }
        let mean_mm = total / train.len() as f64 * 1e3;
        let test = report.summary.iter().find(|s| s.split == "test").unwrap();
        println!(
            "K = {k:3}: training frames {mean_mm:.4} mm mean (by the glTF formulas), test frames {:.4} mm (report)",
            test.mean_mm
        );
        assert!(mean_mm < previous + 1e-6, "the error must fall as K grows ({mean_mm} after {previous})");
        previous = mean_mm;
        if k == 8 {
            // The clip reads back as a motion with the same poses (joint positions within 0.1 mm).
            let skeleton = vinecs_export::onnx_export::skeleton_entries(&capture);
            let clip = vinecs_runtime::motion::read_any_motion(&file, &skeleton).unwrap();
            assert_eq!(clip.len(), train.len());
            for (read, &frame) in clip.iter().zip(&train) {
                let pose = vinecs::skeleton::Pose {
                    root_translation: read.pose.root_translation,
                    rotations: read.pose.rotations.clone(),
                };
                let got = capture.skeleton.joint_positions(&pose);
                let expected = capture.skeleton.joint_positions(capture.pose(frame).unwrap());
                let worst = got.iter().zip(&expected).map(|(a, b)| (*a - *b).length()).fold(0.0, f32::max);
                assert!(worst < 1e-4, "keyframe of frame {frame}: joints {worst} m off");
            }
        }
        if k >= train.len() {
            assert!(mean_mm < 1.0, "{k} targets reproduce the training frames only to {mean_mm} mm");
        }
    }
    let error = vinecs_export::export_gltf(&run, &capture, None, 500, &dir.path().join("x.glb")).unwrap_err();
    assert!(error.to_string().contains("at most 200"), "{error}");
}

/// Blender (Debian's `blender`, installed by scripts/test.sh) imports the GLB with the expected
/// bones, shape keys and frame range. Where Blender is absent the test says so loudly and
/// checks nothing else.
#[test]
fn blender_imports_the_glb() {
    let blender = std::env::var("VINECS_BLENDER").unwrap_or_else(|_| "blender".to_string());
    if Command::new(&blender).arg("--version").output().is_err() {
        eprintln!("\n*** SKIPPED: `{blender}` is not installed; Blender's import of the GLB is NOT checked ***\n");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run(&dir.path().join("run"), [20, 5, 0]);
    let train = &capture.subject.train;
    let motion: Vec<(u32, vinecs::skeleton::Pose)> =
        train.iter().map(|&f| (f, capture.pose(f).unwrap().clone())).collect();
    let file = dir.path().join("character.glb");
    vinecs_export::export_gltf(&run, &capture, Some(&motion), 8, &file).unwrap();
    let out = dir.path().join("blender.json");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/blender_import.py");
    let output = Command::new(&blender)
        .args(["-b", "--factory-startup", "--python", script, "--"])
        .arg(&file)
        .arg(&out)
        .output()
        .unwrap();
    let log = format!("{}\n{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(out.exists(), "Blender wrote no result:\n{log}");
    let result: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    println!("Blender: {result}");
    assert_eq!(result["armatures"], 1, "{result}");
    assert_eq!(result["bones"], capture.skeleton.len(), "{result}");
    assert_eq!(result["vertices"].as_u64().unwrap() as usize, run.character.template.vertex_count(), "{result}");
    // Blender adds a basis key before the 8 correctives.
    let keys = result["shape_keys"].as_array().unwrap();
    assert_eq!(keys.len(), 9, "{result}");
    assert!(keys.iter().any(|k| k == "corrective_000"), "{result}");
    // The clip spans the training frames at the capture's rate, in Blender's frames.
    let span = (train.last().unwrap() - train[0]) as f64 * result["fps"].as_f64().unwrap() / capture.subject.fps as f64;
    let ranges: Vec<f64> = result["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["frame_range"][1].as_f64().unwrap() - a["frame_range"][0].as_f64().unwrap())
        .collect();
    assert!(
        !ranges.is_empty() && ranges.iter().all(|r| (r - span).abs() <= 1.5),
        "frame ranges {ranges:?}, expected {span}"
    );
}
