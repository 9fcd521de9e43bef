//! Character preparation on a capture rendered from CesiumMan.

use vinecs::closest_point::SurfaceQuery;
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, generate};
use vinecs_reconstruct::ReconstructOptions;
use vinecs_train::prepare::{PrepareOptions, UNLABELLED, check_template_against_skeleton, prepare, read_template};

fn capture(dir: &std::path::Path) -> Capture {
    let options =
        GeneratorOptions { views: 6, resolution: 160, train_frames: 2, test_frames: 1, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    Capture::open(dir).unwrap()
}

#[test]
fn prepares_a_decimated_labelled_character() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(&dir.path().join("capture"));
    let options = PrepareOptions { vertices: 1500, ..PrepareOptions::default() };
    let character = prepare(&capture, &options).unwrap();
    let n = character.template.vertex_count();
    let j = capture.skeleton.len();
    assert!((1400..=1500).contains(&n), "{n}");
    assert_eq!(character.bone_heat.heated + character.bone_heat.diffused + character.bone_heat.transferred, n);
    for row in character.weights.chunks(j) {
        assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    }
    // CesiumMan wears a full suit: every vertex is clothing, so no skin and no rigid set.
    let clothing = character.label_names.iter().position(|l| l == "clothing").unwrap() as u8;
    assert!(character.labels.iter().all(|&l| l == clothing));
    assert_eq!(character.label_report.voted + character.label_report.propagated, n);
    assert!(character.skin.iter().all(|s| !s) && character.rigid.iter().all(|r| !r));
    // Geodesics: never shorter than the straight line to the joint's vertices (up to the
    // heat method's smoothing), and zero on them.
    let owners = vinecs::bone_heat::argmax_joints(&character.weights, j);
    let p = &character.template.positions;
    let (mut ratio_sum, mut ratio_count) = (0.0f64, 0usize);
    for joint in 0..j {
        let members: Vec<usize> = (0..n).filter(|&v| owners[v] == joint).collect();
        if members.is_empty() {
            continue;
        }
        for v in (0..n).step_by(7) {
            let straight = members.iter().map(|&m| (p[m] - p[v]).length()).fold(f32::INFINITY, f32::min);
            let d = character.geodesic[joint][v];
            assert!(d >= 0.9 * straight - 0.01, "joint {joint}, vertex {v}: geodesic {d} < straight {straight}");
            if straight > 0.05 {
                ratio_sum += (d / straight) as f64;
                ratio_count += 1;
            }
        }
        assert!(members.iter().all(|&m| character.geodesic[joint][m] == 0.0));
    }
    let ratio = ratio_sum / ratio_count as f64;
    assert!((1.0..2.0).contains(&ratio), "mean geodesic / straight-line ratio {ratio}");
    assert!(character.geodesic.iter().flatten().all(|d| d.is_finite() && *d <= character.max_geodesic));
    assert!(character.max_geodesic > 0.5 && character.max_geodesic < 3.0, "{}", character.max_geodesic);
    // Colours from the images are close to the template's albedo (shading only darkens).
    let template = capture.template().unwrap().unwrap();
    let albedo_mean: glam::Vec3 =
        template.colors.as_ref().unwrap().iter().sum::<glam::Vec3>() / template.vertex_count() as f32;
    let seen_mean: glam::Vec3 = character.template.colors.as_ref().unwrap().iter().sum::<glam::Vec3>() / n as f32;
    assert!((albedo_mean - seen_mean).abs().max_element() < 0.3, "{albedo_mean} vs {seen_mean}");
    assert!(seen_mean.min_element() > 0.1, "{seen_mean}");

    let out = dir.path().join("prepared");
    let summary = character.write(&out, &capture, &options).unwrap();
    assert_eq!(summary.vertices, n);
    assert_eq!(read_template(&out).unwrap().vertex_count(), n);
    let bytes = std::fs::read(out.join("weights.npy")).unwrap();
    let weights = npyz::NpyFile::new(bytes.as_slice()).unwrap();
    assert_eq!(weights.shape(), &[n as u64, j as u64]);
    let bytes = std::fs::read(out.join("geodesic.npy")).unwrap();
    let geodesic = npyz::NpyFile::new(bytes.as_slice()).unwrap();
    assert_eq!(geodesic.shape(), &[j as u64, n as u64]);
}

#[test]
fn without_parsing_maps_no_vertex_is_labelled_and_no_vertex_is_rigid() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("capture");
    capture(&root);
    std::fs::remove_dir_all(root.join("parsing")).unwrap();
    let capture = Capture::open(&root).unwrap();
    let character = prepare(&capture, &PrepareOptions { vertices: 1000, ..PrepareOptions::default() }).unwrap();
    assert!(character.labels.iter().all(|&l| l == UNLABELLED));
    assert_eq!(character.label_report.unlabelled, character.template.vertex_count());
    assert!(character.rigid.iter().all(|r| !r));
}

#[test]
fn a_capture_without_template_gets_one_reconstructed_and_cached() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("capture");
    capture(&root);
    let truth = Capture::open(&root).unwrap().template().unwrap().unwrap();
    std::fs::remove_file(root.join("template/mesh.obj")).unwrap();
    let capture = Capture::open(&root).unwrap();
    let reconstruct = ReconstructOptions { resolution: 64, iterations: 150, ..ReconstructOptions::default() };
    let options = PrepareOptions { vertices: 500, reconstruct, ..PrepareOptions::default() };
    let character = prepare(&capture, &options).unwrap();
    let n = character.template.vertex_count();
    assert!((450..=500).contains(&n), "{n} vertices");
    // Close to the surface it was rendered from (a coarse grid: 64 nodes over ~2 m).
    let query = SurfaceQuery::new(&truth).unwrap();
    let d = query.distances(&character.template.positions);
    let mean_cm = 100.0 * d.iter().sum::<f32>() / d.len() as f32;
    assert!(mean_cm < 1.5, "reconstructed template {mean_cm:.2} cm from the truth");

    // The second preparation reuses the cached reconstruction instead of redoing it.
    let cached = root.join("cache/template/mesh.obj");
    let stamp = std::fs::metadata(&cached).unwrap().modified().unwrap();
    let again = prepare(&capture, &options).unwrap();
    assert_eq!(std::fs::metadata(&cached).unwrap().modified().unwrap(), stamp);
    assert_eq!(again.template.positions, character.template.positions);
    // A mask replaced by other content with an older time stamp (`cp -p`) is noticed.
    let frame = capture.subject.canonical_frame;
    let mask = capture.mask_path(1, frame);
    std::fs::copy(capture.mask_path(0, frame), &mask).unwrap();
    let old = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000_000);
    std::fs::File::options().write(true).open(&mask).unwrap().set_modified(old).unwrap();
    let replaced = prepare(&capture, &options).unwrap();
    assert_ne!(std::fs::metadata(&cached).unwrap().modified().unwrap(), stamp, "the stale reconstruction was reused");
    assert_ne!(replaced.template.positions, character.template.positions);

    // Weights given on a template the capture does not have are an error, not a guess.
    let weights = PrepareOptions { initial_weights: Some(root.join("weights.npy")), ..options };
    let Err(err) = prepare(&capture, &weights) else { panic!("carried weights from a missing template") };
    assert!(err.to_string().contains("the capture has none"), "{err}");
}

/// A prepared character damaged after it was written (bytes overwritten in its arrays) is
/// refused with the file and the entry, instead of reaching the training.
#[test]
fn damaged_character_arrays_are_named() {
    use vinecs_train::character::TrainingCharacter;
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(&dir.path().join("capture"));
    let options = PrepareOptions { vertices: 600, ..PrepareOptions::default() };
    let prepared = dir.path().join("prepared");
    prepare(&capture, &options).unwrap().write(&prepared, &capture, &options).unwrap();
    let j = capture.skeleton.len();
    TrainingCharacter::read(&prepared, j).unwrap();
    for (file, expected) in
        [("weights.npy", "expected finite non-negative weights"), ("geodesic.npy", "expected finite distances")]
    {
        let path = prepared.join(file);
        let original = std::fs::read(&path).unwrap();
        let mut bytes = original.clone();
        let n = bytes.len();
        bytes[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let err = TrainingCharacter::read(&prepared, j).expect_err("read a damaged file").to_string();
        assert!(err.contains(file) && err.contains(expected), "{err}");
        std::fs::write(&path, &original).unwrap();
    }
    // A row that no longer sums to one.
    let path = prepared.join("weights.npy");
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    bytes[n - 4..].copy_from_slice(&0.75f32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let err = TrainingCharacter::read(&prepared, j).expect_err("read a damaged file").to_string();
    assert!(err.contains("weights.npy") && err.contains("sums to"), "{err}");
}

/// A template that cannot be a body is refused; one in other units than the skeleton's is
/// warned about (bone heat would weight it by far-away bones).
#[test]
fn templates_that_do_not_fit_the_skeleton_are_refused_or_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(&dir.path().join("capture"));
    let template = capture.template().unwrap().unwrap();
    assert_eq!(check_template_against_skeleton(&capture, &template).unwrap(), None);
    let mut centimetres = template.clone();
    centimetres.positions.iter_mut().for_each(|p| *p *= 100.0);
    let warning = check_template_against_skeleton(&capture, &centimetres).unwrap().expect("a warning");
    assert!(warning.contains("template/mesh.obj") && warning.contains("in metres"), "{warning}");
    let triangle = vinecs::TriMesh::new(template.positions[..3].to_vec(), vec![[0, 1, 2]]);
    let err = check_template_against_skeleton(&capture, &triangle).unwrap_err().to_string();
    assert!(err.contains("template/mesh.obj") && err.contains("closed body surface"), "{err}");
}

/// The canonical pose with one joint turned so that two limbs come as close as any single
/// joint can bring them (found by search, so the test needs no knowledge of the rig).
fn limbs_together(capture: &Capture) -> vinecs::Pose {
    use vinecs_reconstruct::frame_choice::{clearances, separated_bone_pairs};
    let pairs = separated_bone_pairs(&capture.skeleton);
    let others: Vec<&vinecs::Pose> = capture.subject.train.iter().map(|f| &capture.motion[f]).collect();
    let mut best = (f32::MAX, capture.canonical_pose().clone());
    for joint in 0..capture.skeleton.len() {
        for axis in [glam::Vec3::X, glam::Vec3::Y, glam::Vec3::Z] {
            for step in -15..=15 {
                let mut pose = capture.canonical_pose().clone();
                pose.rotations[joint] += axis * (step as f32 * 0.1);
                let mut poses = others.clone();
                poses.push(&pose);
                let clearance = clearances(&capture.skeleton, &pairs, &poses).last().unwrap().0;
                if clearance < best.0 {
                    best = (clearance, pose);
                }
            }
        }
    }
    best.1
}

/// Without a template, a canonical frame whose limbs touch is not reconstructed (the
/// template would fuse them): another training frame is, and becomes the character's
/// canonical frame, which whatever poses the character later adopts from `character.json`.
#[test]
fn a_canonical_frame_with_limbs_together_is_not_reconstructed() {
    use vinecs_reconstruct::frame_choice::{MIN_CANONICAL_CLEARANCE, choose_frame};
    use vinecs_train::character::{check_character_frame, open_as_prepared, read_summary};
    use vinecs_train::prepare::{canonical_frame_to_prepare, settle_canonical_frame};
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("capture");
    let mut with_template = capture(&root);
    let declared = with_template.subject.canonical_frame;
    let together = limbs_together(&with_template);
    with_template.motion.insert(declared, together.clone());
    let choice = choose_frame(&with_template);
    assert!(choice.canonical_clearance < MIN_CANONICAL_CLEARANCE, "{choice:?}");
    assert!(choice.moved() && with_template.subject.train.contains(&choice.frame), "{choice:?}");
    assert!(choice.describe().contains(&format!("training frame {}", choice.frame)), "{}", choice.describe());

    // With a template the canonical frame is the template's pose and stays.
    let options = PrepareOptions { vertices: 600, ..PrepareOptions::default() };
    assert_eq!(canonical_frame_to_prepare(&with_template, &options).unwrap(), declared);
    let test_frame = with_template.subject.test[0];
    let chosen = PrepareOptions {
        reconstruct: ReconstructOptions { frame: Some(choice.frame), ..options.reconstruct.clone() },
        ..options.clone()
    };
    let err = canonical_frame_to_prepare(&with_template, &chosen).unwrap_err().to_string();
    assert!(err.contains("--reconstruct-frame") && err.contains("has a template"), "{err}");
    // A character prepared there, and told later it is in another frame's pose.
    let prepared = dir.path().join("prepared");
    let character = prepare(&with_template, &options).unwrap();
    let summary = character.write(&prepared, &with_template, &options).unwrap();
    assert_eq!(summary.canonical_frame, Some(declared));
    let path = prepared.join("character.json");
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    json["canonical_frame"] = choice.frame.into();
    std::fs::write(&path, json.to_string()).unwrap();
    let err = open_as_prepared(with_template, &prepared).err().unwrap().to_string();
    assert!(err.contains("character.json") && err.contains("canonical_frame"), "{err}");
    // Nor can a capture with a template be given another canonical frame any other way.
    let err = Capture::open(&root).unwrap().with_canonical_frame(choice.frame).err().unwrap().to_string();
    assert!(err.contains("subject.json") && err.contains("canonical_frame") && err.contains("template"), "{err}");

    // Without a template: the chosen frame, unless one is named; never a test frame.
    std::fs::remove_file(root.join("template/mesh.obj")).unwrap();
    let mut without = Capture::open(&root).unwrap();
    without.motion.insert(declared, together);
    let reopened = |capture: &Capture| {
        let mut reopened = Capture::open(&root).unwrap();
        reopened.motion = capture.motion.clone();
        reopened
    };
    let settled = settle_canonical_frame(reopened(&without), &options).unwrap();
    assert_eq!(settled.subject.canonical_frame, choice.frame);
    let named = reopened(&without);
    let keep = PrepareOptions {
        reconstruct: ReconstructOptions { frame: Some(declared), ..options.reconstruct.clone() },
        ..options.clone()
    };
    assert_eq!(canonical_frame_to_prepare(&named, &keep).unwrap(), declared);
    let test = PrepareOptions {
        reconstruct: ReconstructOptions { frame: Some(test_frame), ..options.reconstruct.clone() },
        ..options.clone()
    };
    let err = canonical_frame_to_prepare(&reopened(&without), &test).unwrap_err().to_string();
    assert!(err.contains(&format!("--reconstruct-frame {test_frame}")) && err.contains("test frame"), "{err}");

    // Whatever opens the character later adopts its frame, and a capture opened in another is refused.
    let later = open_as_prepared(reopened(&without), &prepared).unwrap();
    assert_eq!(later.subject.canonical_frame, choice.frame);
    let recorded = read_summary(&prepared).unwrap();
    check_character_frame(&later, &recorded, &path).unwrap();
    let err = check_character_frame(&reopened(&without), &recorded, &path).unwrap_err().to_string();
    assert!(err.contains("character.json") && err.contains(&format!("frame {}", choice.frame)), "{err}");
}

/// A capture keyed from its images is opened again as its character was prepared from it:
/// with the same keying (recorded in `character.json`), so that resuming or evaluating a run
/// reads the masks it was trained on; a resume told another tolerance is refused.
#[test]
fn a_keyed_capture_is_reopened_with_the_keying_of_its_character() {
    use vinecs_datasets::KeyOptions;
    use vinecs_train::character::{open_as_prepared, read_summary};
    use vinecs_train::config::TrainConfig;
    use vinecs_train::run::{TrainOptions, check_resumed_keying};
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("capture");
    let with_masks = capture(&root);
    let options = PrepareOptions { vertices: 600, ..PrepareOptions::default() };
    let masked = dir.path().join("masked");
    prepare(&with_masks, &options).unwrap().write(&masked, &with_masks, &options).unwrap();
    assert_eq!(read_summary(&masked).unwrap().key, None, "masks read from masks/ are not keyed");

    std::fs::remove_dir_all(root.join("masks")).unwrap();
    let key = KeyOptions { tolerance: 40.0, ..KeyOptions::default() };
    let keyed = Capture::open(&root).unwrap().with_key_options(key);
    let prepared = dir.path().join("keyed");
    let summary = prepare(&keyed, &options).unwrap().write(&prepared, &keyed, &options).unwrap();
    assert_eq!(summary.key, Some(key));
    let reopened = open_as_prepared(Capture::open(&root).unwrap(), &prepared).unwrap();
    assert_eq!(*reopened.key_options(), key);
    assert_eq!(reopened.mask_recipe(), keyed.mask_recipe());
    assert_ne!(Capture::open(&root).unwrap().mask_recipe(), keyed.mask_recipe());
    // A character of an earlier build, which recorded the keying among its options.
    let path = prepared.join("character.json");
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let recorded = json.as_object_mut().unwrap().remove("key").unwrap();
    json["options"]["key"] = recorded;
    std::fs::write(&path, json.to_string()).unwrap();
    let older = open_as_prepared(Capture::open(&root).unwrap(), &prepared).unwrap();
    assert_eq!(*older.key_options(), key);

    let resume =
        |key| TrainOptions { key, ..TrainOptions::new(&root, &dir.path().join("run"), TrainConfig::default()) };
    check_resumed_keying(&resume(None), &reopened).unwrap();
    check_resumed_keying(&resume(Some(key)), &reopened).unwrap();
    let other = KeyOptions { tolerance: 60.0, ..key };
    let err = check_resumed_keying(&resume(Some(other)), &reopened).unwrap_err().to_string();
    assert!(err.contains("--key-tolerance 60") && err.contains("tolerance 40"), "{err}");
}
