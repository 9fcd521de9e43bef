//! The Blender capture generator (`scripts/blender/make_capture.py`) writes captures that our
//! reader accepts and whose skeleton and motion reproduce Blender's deformation: posed by our
//! own forward kinematics and LBS with the capture's `template/weights.npy`, the template must
//! land on every ground-truth surface of an LBS capture. Needs Debian's `blender` (installed by
//! `scripts/install-system-packages.sh`).

use std::path::Path;
use std::process::Command;

use vinecs_datasets::Capture;

fn make_capture(out: &Path, extra: &[&str]) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let script = root.join("scripts/blender/make_capture.py");
    let output = Command::new("blender")
        .args(["-b", "--factory-startup", "-t", "1", "--python"])
        .arg(&script)
        .arg("--")
        .args(["--quick", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("blender runs (scripts/install-system-packages.sh installs it)");
    assert!(
        output.status.success() && out.join("generator.json").exists(),
        "make_capture.py {extra:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The largest distance (m) between the template posed by our LBS with the capture's weights
/// and the ground truth, over every frame.
fn largest_lbs_error(capture: &Capture) -> f32 {
    let template = capture.template().unwrap().expect("a template");
    let j = capture.skeleton.len();
    let weights = vinecs_datasets::weights_file::read_weights(
        &capture.root.join("template/weights.npy"),
        template.vertex_count(),
        j,
    )
    .unwrap();
    let frames: Vec<u32> = capture.subject.train.iter().chain(&capture.subject.test).copied().collect();
    let mut largest = 0f32;
    for frame in frames {
        let gt = capture.gt(frame).unwrap().expect("every frame has a ground-truth surface");
        assert_eq!(gt.vertex_count(), template.vertex_count(), "frame {frame}: gt in the template's vertex order");
        let affines = capture.skeleton.skinning_transforms(capture.canonical_pose(), capture.pose(frame).unwrap());
        let posed = vinecs::lbs::linear_blend_skinning(&template.positions, &weights, &affines);
        for (a, b) in posed.iter().zip(&gt.positions) {
            largest = largest.max(a.distance(*b));
        }
    }
    largest
}

#[test]
fn blender_captures_are_read_and_reproduce_blenders_skinning() {
    let dir = tempfile::tempdir().unwrap();
    let lbs = dir.path().join("lbs");
    make_capture(&lbs, &["--skinning", "lbs"]);
    let capture = Capture::open(&lbs).unwrap();
    assert!(capture.has_masks && capture.cameras.len() == 2);
    let error = largest_lbs_error(&capture);
    println!("LBS capture: our kinematics and LBS within {error:.2e} m of Blender's surfaces");
    assert!(error < 1e-4, "our LBS misses Blender's LBS by {error} m");

    // Volume-preserving skinning is what no LBS weights reproduce exactly: the same rig and
    // weights, but surfaces that LBS misses by millimetres.
    let volume = dir.path().join("preserve-volume");
    make_capture(&volume, &["--skinning", "preserve-volume", "--twists"]);
    let error = largest_lbs_error(&Capture::open(&volume).unwrap());
    println!("preserve-volume capture: LBS with the artist's weights misses by up to {error:.2e} m");
    assert!(error > 1e-3, "preserve volume changed nothing ({error} m)");

    // A cloth-simulated skirt: labelled clothing in the parsing images, and no LBS follows it.
    let skirt = dir.path().join("skirt");
    make_capture(&skirt, &["--garment", "skirt"]);
    let capture = Capture::open(&skirt).unwrap();
    let labels = capture.subject.parsing_labels.clone().unwrap_or_default();
    let clothing = labels.iter().position(|l| l == "clothing").expect("a clothing label") as u8;
    let frame = capture.subject.train[1];
    let parsing = image::open(skirt.join(format!("parsing/{}/{frame:06}.png", capture.cameras[0].name))).unwrap();
    assert!(parsing.to_luma8().pixels().any(|p| p.0[0] == clothing), "no clothing pixel in frame {frame}");
    let error = largest_lbs_error(&capture);
    assert!(error > 1e-2, "the skirt follows LBS to {error} m: is the cloth simulated?");
}
