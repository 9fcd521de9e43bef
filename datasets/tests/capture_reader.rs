//! The capture reader accepts exactly the format and rejects each kind of bad input with an
//! error naming the file, the field and what was expected.

use std::path::{Path, PathBuf};

use serde_json::Value;
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, generate};

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

struct Fixture {
    dir: tempfile::TempDir,
    good: PathBuf,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good");
        let options = GeneratorOptions {
            views: 2,
            resolution: 32,
            train_frames: 2,
            test_frames: 1,
            ..GeneratorOptions::default()
        };
        generate(&cesium_man().unwrap(), &options, &good, false).unwrap();
        Fixture { dir, good }
    }

    /// A copy of the good capture with one change, and the error opening it gives.
    fn error_after(&self, name: &str, change: impl FnOnce(&Path)) -> String {
        let bad = self.dir.path().join(name);
        copy_dir(&self.good, &bad);
        change(&bad);
        match Capture::open(&bad) {
            Ok(_) => panic!("{name}: the reader accepted a bad capture"),
            Err(e) => e.to_string(),
        }
    }
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut Value)) {
    let mut value: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut value);
    std::fs::write(path, serde_json::to_string_pretty(&value).unwrap()).unwrap();
}

fn assert_mentions(error: &str, words: &[&str]) {
    for w in words {
        assert!(error.contains(w), "error does not mention '{w}': {error}");
    }
}

#[test]
fn reader_accepts_the_generated_capture() {
    let fixture = Fixture::new();
    let capture = Capture::open(&fixture.good).unwrap();
    assert_eq!(capture.skeleton.len(), 19);
    assert_eq!(capture.used_frames(), vec![0, 1, 2]);
}

#[test]
fn reader_rejects_bad_captures_precisely() {
    let f = Fixture::new();

    let e = f.error_after("missing", |d| std::fs::remove_file(d.join("cameras.json")).unwrap());
    assert_mentions(&e, &["cameras.json", "missing"]);

    let e = f.error_after("joints", |d| {
        edit_json(&d.join("motion.json"), |v| drop(v["frames"][1]["rotations"].as_array_mut().unwrap().pop()))
    });
    assert_mentions(&e, &["motion.json", "frames[1].rotations", "expected 19", "found 18"]);

    let e = f.error_after("nan", |d| {
        let path = d.join("motion.json");
        let text = std::fs::read_to_string(&path).unwrap().replacen(
            "\"root_translation\": [\n        ",
            "\"root_translation\": [\n        NaN, ",
            1,
        );
        std::fs::write(&path, text).unwrap();
    });
    assert_mentions(&e, &["motion.json", "frames[0].root_translation", "line"]);

    let e = f.error_after("quaternion", |d| {
        edit_json(&d.join("skeleton.json"), |v| v["joints"][3]["rotation"] = serde_json::json!([0.0, 0.0, 0.5, 0.5]))
    });
    assert_mentions(&e, &["skeleton.json", "joints[3].rotation", "unit quaternion", "norm 0.707"]);

    let e = f.error_after("focal", |d| {
        edit_json(&d.join("cameras.json"), |v| v["cameras"][1]["K"][0][0] = serde_json::json!(-5.0))
    });
    assert_mentions(&e, &["cameras.json", "cameras[1].K[0][0]", "positive focal length", "-5"]);

    let e = f.error_after("size", |d| image::RgbImage::new(16, 16).save(d.join("images/cam01/000002.png")).unwrap());
    assert_mentions(&e, &["images/cam01/000002.png", "size", "32x32", "16x16"]);

    let e = f.error_after("splits", |d| {
        edit_json(&d.join("subject.json"), |v| v["splits"]["test"].as_array_mut().unwrap().push(serde_json::json!(1)))
    });
    assert_mentions(&e, &["subject.json", "splits.test[1]", "one split only", "also in \"train\""]);
}

#[test]
fn reader_rejects_other_departures_from_the_format() {
    let f = Fixture::new();
    let e =
        f.error_after("unknown-field", |d| edit_json(&d.join("subject.json"), |v| v["fsp"] = serde_json::json!(24)));
    assert_mentions(&e, &["subject.json", "unknown field `fsp`"]);
    let e = f.error_after("version", |d| edit_json(&d.join("subject.json"), |v| v["version"] = serde_json::json!(2)));
    assert_mentions(&e, &["subject.json", "`version`", "expected 1, found 2"]);
    let e = f.error_after("rotation", |d| {
        edit_json(&d.join("cameras.json"), |v| v["cameras"][0]["R"][0][0] = serde_json::json!(2.0))
    });
    assert_mentions(&e, &["cameras.json", "cameras[0].R", "rotation matrix"]);
    let e = f.error_after("parent", |d| {
        edit_json(&d.join("skeleton.json"), |v| v["joints"][2]["parent"] = serde_json::json!(5))
    });
    assert_mentions(&e, &["skeleton.json", "joints[2].parent", "earlier joint"]);
    let e = f.error_after("no-mask-no-key", |d| {
        std::fs::remove_dir_all(d.join("masks")).unwrap();
        edit_json(&d.join("subject.json"), |v| drop(v.as_object_mut().unwrap().remove("background")));
    });
    assert_mentions(&e, &["subject.json", "background", "no masks/"]);
    let e = f.error_after("stray-camera", |d| std::fs::create_dir_all(d.join("images/cam99")).unwrap());
    assert_mentions(&e, &["images/cam99", "no camera of that name"]);
    let e =
        f.error_after("grey-image", |d| image::GrayImage::new(32, 32).save(d.join("images/cam00/000000.png")).unwrap());
    assert_mentions(&e, &["images/cam00/000000.png", "colour type", "8-bit RGB"]);
}

/// What the writer writes, the reader reads back unchanged.
#[test]
fn writer_and_reader_round_trip() {
    let f = Fixture::new();
    let original = Capture::open(&f.good).unwrap();
    let copy = f.dir.path().join("copy");
    copy_dir(&f.good, &copy);
    for file in ["subject.json", "cameras.json", "skeleton.json", "motion.json"] {
        std::fs::remove_file(copy.join(file)).unwrap();
    }
    vinecs_datasets::writer::write_metadata(
        &copy,
        &original.subject,
        &original.cameras,
        &original.skeleton,
        &original.motion,
    )
    .unwrap();
    let back = Capture::open(&copy).unwrap();
    assert_eq!(back.cameras, original.cameras);
    assert_eq!(back.skeleton, original.skeleton);
    assert_eq!(back.motion, original.motion);
    assert_eq!(
        (back.subject.train.clone(), back.subject.test.clone()),
        (original.subject.train.clone(), original.subject.test.clone())
    );
    assert_eq!(back.subject.up, original.subject.up);
}

#[test]
fn implausible_cameras_are_opened_with_a_warning_naming_the_camera_and_field() {
    let fixture = Fixture::new();
    assert_eq!(Capture::open(&fixture.good).unwrap().implausible_cameras(), Vec::<String>::new());
    let odd = fixture.dir.path().join("odd-cameras");
    copy_dir(&fixture.good, &odd);
    edit_json(&odd.join("cameras.json"), |v| {
        // Camera 0: K for an image ten times larger; camera 1: the subject behind it.
        v["cameras"][0]["K"][0][2] = serde_json::json!(160.0);
        v["cameras"][1]["t"] = serde_json::json!([0.0, 0.0, -50.0]);
    });
    let warnings = Capture::open(&odd).unwrap().implausible_cameras();
    let about = |field: &str| warnings.iter().find(|w| w.contains(field)).cloned().unwrap_or_default();
    assert_mentions(&about("cameras[0].K"), &["cameras.json", "principal point (160,", "32x32"]);
    assert_mentions(&about("cameras[1].R/t"), &["cameras.json", "none of the 19 joints"]);
    // (Camera 0's shifted principal point also moves the subject out of its image.)
    assert!(!warnings.iter().any(|w| w.contains("cameras[1].K")), "{warnings:?}");
}

/// Numbers are held as f32: a value that is a finite f64 but overflows f32 (1e300) is refused
/// where it is read, naming the file and field, not found later as a non-finite loss.
#[test]
fn numbers_beyond_the_f32_range_are_refused_naming_the_field() {
    let f = Fixture::new();
    let huge = serde_json::json!(1e300);
    let distortion = serde_json::json!([1e300, 0, 0, 0, 0]);
    let cases = [
        ("fps", "subject.json", "/fps", &huge, "`fps`"),
        ("t", "cameras.json", "/cameras/0/t/0", &huge, "cameras[0].t"),
        ("distortion", "cameras.json", "/cameras/1/distortion", &distortion, "cameras[1].distortion"),
        ("offset", "skeleton.json", "/joints/1/offset/0", &huge, "joints[1].offset"),
        ("rotation", "motion.json", "/frames/1/rotations/2/0", &huge, "frames[1].rotations[2]"),
    ];
    for (name, file, pointer, value, field) in cases {
        let set = |v: &mut Value| {
            // The last segment may be an optional field the generator left out.
            let (parent, key) = pointer.rsplit_once('/').unwrap();
            match v.pointer_mut(parent).unwrap() {
                Value::Array(items) => items[key.parse::<usize>().unwrap()] = value.clone(),
                object => object[key] = value.clone(),
            }
        };
        let e = f.error_after(name, |d| edit_json(&d.join(file), set));
        assert_mentions(&e, &[file, field, "f32 range", "1e300"]);
    }
}

#[test]
fn frames_far_outside_the_cameras_are_opened_with_a_warning() {
    let fixture = Fixture::new();
    assert_eq!(Capture::open(&fixture.good).unwrap().implausible_frames(), Vec::<String>::new());
    let odd = fixture.dir.path().join("odd-motion");
    copy_dir(&fixture.good, &odd);
    // Frame 1's root translation in millimetres, as some exporters write it.
    edit_json(&odd.join("motion.json"), |v| v["frames"][1]["root_translation"] = serde_json::json!([0.0, 900.0, 0.0]));
    let warnings = Capture::open(&odd).unwrap().implausible_frames();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert_mentions(&warnings[0], &["motion.json", "frame 1:", "root joint lies", "root_translation in metres"]);
}

#[test]
fn a_frame_with_both_a_ply_and_an_obj_ground_truth_is_an_error() {
    let fixture = Fixture::new();
    let capture = Capture::open(&fixture.good).unwrap();
    let frame = capture.subject.test[0];
    assert!(capture.gt(frame).unwrap().is_some());
    let obj = fixture.good.join("gt").join(format!("{frame:06}.obj"));
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let e = capture.gt(frame).unwrap_err().to_string();
    assert_mentions(&e, &[&format!("{frame:06}.obj"), &format!("{frame:06}.ply"), "keep one"]);
}
