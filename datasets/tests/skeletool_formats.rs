//! Skeletool readers and writers: round trips, rejections with file, line and expectation,
//! the skin's bone-name rules and glued-id repair, calibration units and rescaling.

use std::path::{Path, PathBuf};

use glam::Vec3;
use vinecs_datasets::skeletool::calibration::CalibratedCamera;
use vinecs_datasets::skeletool::skin::{BoneRule, RuleDifference, rule_differences};
use vinecs_datasets::skeletool::{Calibration, CharacterFile, SkeletoolMotion, SkeletoolSkeleton, SkeletoolSkin};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/skeletool").join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(fixture(name)).unwrap()
}

#[test]
fn skeleton_round_trip() {
    for name in ["three.skeleton", "twenty.skeleton"] {
        let skeleton = SkeletoolSkeleton::read(&fixture(name)).unwrap();
        let again = SkeletoolSkeleton::parse(Path::new("again"), &skeleton.to_text()).unwrap();
        assert_eq!(skeleton, again, "{name}");
    }
    let twenty = SkeletoolSkeleton::read(&fixture("twenty.skeleton")).unwrap();
    assert_eq!((twenty.joints.len(), twenty.markers.len(), twenty.dofs.len()), (20, 2, 20));
    assert_eq!(twenty.scaling_joints, vec!["LeftArm_rx".to_string()]);
    assert_eq!(twenty.dofs[7].drives, vec![(7, 0.6), (8, 0.4)]);
    assert_eq!(twenty.dofs[0].limits, None);
    assert_eq!(twenty.dofs[4].limits, Some((-3.1, 3.1)));
}

#[test]
fn motion_round_trip() {
    let skeleton = SkeletoolSkeleton::read(&fixture("twenty.skeleton")).unwrap();
    let motion = SkeletoolMotion::read(&fixture("twenty.motion"), skeleton.dofs.len()).unwrap();
    assert_eq!(motion.frames.iter().map(|f| f.0).collect::<Vec<_>>(), vec![10, 11, 12, 13]);
    let again = SkeletoolMotion::parse(Path::new("again"), &motion.to_text(), skeleton.dofs.len()).unwrap();
    assert_eq!(motion, again);
}

#[test]
fn calibration_round_trip_and_units() {
    let file = fixture("two.calibration");
    let calibration = Calibration::read(&file).unwrap();
    let again = Calibration::parse(Path::new("again"), &calibration.to_text()).unwrap();
    assert_eq!(calibration, again);
    let cameras = calibration.to_cameras(&file).unwrap();
    let c = &cameras[0];
    assert_eq!((c.name.as_str(), c.width, c.height), ("stream000", 1000, 800));
    assert_eq!((c.fx, c.fy, c.cx, c.cy, c.skew), (1200.0, 1210.0, 500.5, 400.25, 0.5));
    // Translation in millimetres becomes metres.
    assert!((c.translation - Vec3::new(-0.1, 1.2, 4.0)).length() < 1e-6);
    assert_eq!(c.distortion, [-0.1, 0.02, 0.0, 0.0, 0.0]);
    // x_cam = R x_world + t, with R's rows as written.
    let x = Vec3::new(0.3, 0.7, -0.2);
    assert!((c.world_to_camera(x) - Vec3::new(0.3 - 0.1, -0.7 + 1.2, 0.2 + 4.0)).length() < 1e-6);
    assert_eq!((cameras[1].fx, cameras[1].cx, cameras[1].cy), (1100.0, 490.0, 410.0));
    // Back to a calibration and again to a camera.
    let back = CalibratedCamera::from_camera(c).to_camera(Path::new("back")).unwrap();
    assert_eq!(back.rotation, c.rotation);
    assert!((back.translation - c.translation).length() < 1e-7);
}

#[test]
fn rescaled_intrinsics_project_to_scaled_pixels() {
    let file = fixture("two.calibration");
    let camera = Calibration::read(&file).unwrap().to_cameras(&file).unwrap().remove(0);
    let small = camera.rescaled(250, 200);
    assert_eq!((small.width, small.height), (250, 200));
    for x in [Vec3::new(0.1, 0.2, 0.0), Vec3::new(-0.4, 1.1, 0.5)] {
        let (p, _) = camera.project(x).unwrap();
        let (q, _) = small.project(x).unwrap();
        assert!((q - p * 0.25).length() < 1e-3, "{p} -> {q}");
    }
    // The image edges stay the image edges (pixel (0, 0) covers [0, 1) x [0, 1)).
    let wide = camera.rescaled(1285, 1028);
    assert!((wide.cx - 500.5 * 1.285).abs() < 1e-3 && (wide.cy - 400.25 * 1.285).abs() < 1e-3);
}

#[test]
fn character_round_trip() {
    let text = "skeletool character file v1.0\nskeleton\n  actor.skeleton\nmesh\n  actor.obj\nskin\n  actor.skin\npose\n  actor_rest.motion\n";
    let character = CharacterFile::parse(Path::new("a/actor.character"), text).unwrap();
    assert_eq!(character.mesh, PathBuf::from("actor.obj"));
    assert_eq!(character.resolved(Path::new("a/actor.character")).pose, PathBuf::from("a/actor_rest.motion"));
    assert_eq!(CharacterFile::parse(Path::new("b"), &character.to_text()).unwrap(), character);
}

#[test]
fn skin_repairs_glued_ids_and_renormalises_with_counts() {
    let (skin, repairs) = SkeletoolSkin::read(&fixture("twenty.skin")).unwrap();
    assert_eq!(skin.bones.len(), 10);
    // Vertex 1 carries its id: 0.3693061 is 0.369306 then `1`.
    assert_eq!(skin.rows[1].influences, vec![(1, 0.369306), (2, 0.230694), (0, 0.4)]);
    // Vertex 2 sums to 1.006, vertex 4 to 0.75: divided by their sums.
    assert_eq!(repairs.glued_ids, 1);
    assert_eq!(repairs.renormalized, 2);
    assert!((skin.rows[2].influences[2].1 - 0.5 / 1.006).abs() < 1e-12);
    assert_eq!(skin.rows[4].influences, vec![(5, 1.0)]);
    for row in &skin.rows {
        assert!((row.influences.iter().map(|i| i.1).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn skin_written_with_glued_ids_reads_back_repaired() {
    let (skin, _) = SkeletoolSkin::read(&fixture("twenty.skin")).unwrap();
    let rounded = SkeletoolSkin {
        bones: skin.bones.clone(),
        rows: (0..40)
            .map(|v| vinecs_datasets::skeletool::skin::SkinRow {
                vertex: v * 37,
                influences: vec![(v % 10, 0.125), (3, 0.5), (9, 0.375)],
            })
            .collect(),
    };
    let (read, repairs) = SkeletoolSkin::parse(Path::new("glued"), &rounded.to_text(true)).unwrap();
    assert_eq!(read, rounded);
    // Vertex 0's glued `0` leaves the numbers unchanged; every other row is repaired.
    assert_eq!((repairs.glued_ids, repairs.renormalized), (39, 0));
    let (plain, repairs) = SkeletoolSkin::parse(Path::new("plain"), &rounded.to_text(false)).unwrap();
    assert_eq!((plain, repairs.glued_ids), (rounded, 0));
}

#[test]
fn bone_rules_and_their_differences() {
    let skeleton = SkeletoolSkeleton::read(&fixture("twenty.skeleton")).unwrap();
    let (skin, _) = SkeletoolSkin::read(&fixture("twenty.skin")).unwrap();
    let names = |rule| -> Vec<String> {
        skin.bone_joints(Path::new("s"), &skeleton, rule)
            .unwrap()
            .iter()
            .map(|&j| skeleton.joints[j].name.clone())
            .collect()
    };
    let stem = names(BoneRule::Stem);
    assert_eq!(BoneRule::default(), BoneRule::Stem);
    assert_eq!(stem[0], "root_rz");
    assert_eq!(stem[1], "Spine_rx");
    assert_eq!(stem[5], "LeftForeArm_ry");
    assert_eq!(names(BoneRule::Prefix)[5], "LeftForeArmRoll_rx");
    assert_eq!(
        rule_differences(&skin.bones, &skeleton),
        vec![RuleDifference {
            bone: "LeftForeArm".into(),
            stem: Some("LeftForeArm_ry".into()),
            prefix: Some("LeftForeArmRoll_rx".into())
        }]
    );
    let unknown = SkeletoolSkin { bones: vec!["Tail".into()], rows: vec![] };
    let error = unknown.bone_joints(Path::new("x.skin"), &skeleton, BoneRule::Stem).unwrap_err().to_string();
    assert!(error.contains("x.skin") && error.contains("`Tail`"), "{error}");
}

/// `text` with line `line` (1-based) replaced by `with`.
fn replace_line(text: &str, line: usize, with: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines[line - 1] = with;
    lines.join("\n") + "\n"
}

fn assert_rejects<T: std::fmt::Debug, E: std::fmt::Display>(result: Result<T, E>, wanted: &[&str]) {
    let error = result.unwrap_err().to_string();
    for w in wanted {
        assert!(error.contains(w), "`{error}` does not mention `{w}`");
    }
}

/// A count in a header is not a size to allocate (a fuzz finding: `joints: 2000000000`
/// reserved 200 GB before reading the first joint).
#[test]
fn header_counts_beyond_the_file_are_errors_not_allocations() {
    let good = text("three.skeleton");
    for line in ["joints: 2000000000", "joints: 18446744073709551615"] {
        let result = SkeletoolSkeleton::parse(Path::new("huge.skeleton"), &replace_line(&good, 2, line));
        assert!(result.unwrap_err().to_string().contains("huge.skeleton"));
    }
}

#[test]
fn skeleton_rejections_name_file_line_and_expectation() {
    let good = text("three.skeleton");
    let parse = |t: &str| SkeletoolSkeleton::parse(Path::new("bad.skeleton"), t);
    assert_rejects(
        parse(&replace_line(&good, 1, "Skeletool Skeleton Definition V2.0")),
        &["bad.skeleton:1:", "header"],
    );
    assert_rejects(parse(&replace_line(&good, 2, "joints: three")), &["bad.skeleton:2:", "`joints: <count>`"]);
    assert_rejects(
        parse(&replace_line(&good, 4, "Hip_rz spherical root_ty 0 0 0 0 0 1 1")),
        &[":4:", "`revolute` or `prismatic`"],
    );
    assert_rejects(
        parse(&replace_line(&good, 4, "Hip_rz revolute Pelvis 0 0 0 0 0 1 1")),
        &[":4:", "earlier joint", "`Pelvis`"],
    );
    assert_rejects(parse(&replace_line(&good, 4, "Hip_rz revolute root_ty 0 0 0 0 0 1")), &[":4:", "joint scale"]);
    assert_rejects(parse(&replace_line(&good, 4, "Hip_rz revolute root_ty 0 0 0 0 0 0 1")), &[":4:", "non-zero axis"]);
    assert_rejects(
        parse(&replace_line(&good, 4, "Hip_rz revolute root_ty 0 zero 0 0 0 1 1")),
        &[":4:", "offset", "`zero`"],
    );
    assert_rejects(
        parse(&replace_line(&good, 4, "Hip_rz revolute root_ty 0 0 0 0 0 1 1 7")),
        &[":4:", "end of the line"],
    );
    assert_rejects(parse(&replace_line(&good, 4, "root_ty revolute root_ty 0 0 0 0 0 1 1")), &[":4:", "twice"]);
    assert_rejects(parse(&replace_line(&good, 4, "Hip_rz revolute none 0 0 0 0 0 1 1")), &["bad.skeleton", "one root"]);
    assert_rejects(parse(&replace_line(&good, 7, "m_knee Ankle sphere 0 10 0 15 1 0 0")), &[":7:", "`Ankle`"]);
    assert_rejects(parse(&replace_line(&good, 7, "m_knee Knee_rx sphere 0 10 0")), &[":7:", "size and colour"]);
    assert_rejects(parse(&replace_line(&good, 11, "\tlimits -1")), &[":11:", "upper limit"]);
    assert_rejects(parse(&replace_line(&good, 11, "\tbounds -1 1")), &[":11:", "`limits lo hi` or `nolimits`"]);
    assert_rejects(parse(&replace_line(&good, 12, "\troot_tz 1000")), &[":12:", "`root_tz`"]);
    assert_rejects(parse(&replace_line(&good, 15, "\tHip_rz one")), &[":15:", "DOF weight"]);
    assert_rejects(
        parse(&good.replace("textureEntries: 0\n", "")),
        &["bad.skeleton:", "`textureEntries: <count>`", "end of the file"],
    );
    assert_rejects(parse(&(good.clone() + "surplus\n")), &[":19:", "end of the file", "`surplus`"]);
    assert!(
        SkeletoolSkeleton::read(Path::new("/nonexistent/x.skeleton")).unwrap_err().to_string().contains("x.skeleton")
    );
}

#[test]
fn motion_rejections_name_file_line_and_expectation() {
    let good = text("three.motion");
    let parse = |t: &str| SkeletoolMotion::parse(Path::new("bad.motion"), t, 3);
    assert_rejects(parse(&replace_line(&good, 1, "Skeletool Motion")), &["bad.motion:1:", "header"]);
    assert_rejects(parse(&replace_line(&good, 3, "1 0.05 0.3")), &["bad.motion:3:", "3 DOF values"]);
    assert_rejects(parse(&replace_line(&good, 3, "1 0.05 0.3 0.8 0.1")), &[":3:", "one per DOF", "4 values"]);
    assert_rejects(parse(&replace_line(&good, 3, "1.5 0.05 0.3 0.8")), &[":3:", "frame index"]);
    assert_rejects(parse(&replace_line(&good, 3, "0 0.05 0.3 0.8")), &[":3:", "twice"]);
    assert_rejects(parse(&replace_line(&good, 3, "1 0.05 nan 0.8")), &[":3:", "DOF values"]);
    assert_rejects(parse("Skeletool Motion File V1.0\n"), &["bad.motion", "at least one frame"]);
}

#[test]
fn skin_rejections_name_file_line_and_expectation() {
    let good = text("twenty.skin");
    let parse = |t: &str| SkeletoolSkin::parse(Path::new("bad.skin"), t);
    assert_rejects(parse(&replace_line(&good, 1, "Skeletool skinning")), &["bad.skin:1:", "header"]);
    assert_rejects(parse(&replace_line(&good, 2, "bone names:")), &["bad.skin:2:", "`bones:`"]);
    assert_rejects(parse(&replace_line(&good, 4, "weights:")), &[":4:", "`vertex weights:`"]);
    assert_rejects(parse(&replace_line(&good, 5, "0 0 0.5 1")), &[":5:", "pairs"]);
    assert_rejects(parse(&replace_line(&good, 5, "0 12 0.5 1 0.5")), &[":5:", "below 10"]);
    assert_rejects(parse(&replace_line(&good, 5, "0 0 -0.5 1 1.5")), &[":5:", "weight >= 0"]);
    assert_rejects(parse(&replace_line(&good, 5, "0 0 0 1 0")), &[":5:", "no positive weight"]);
    assert_rejects(parse(&replace_line(&good, 6, "0 0 1")), &[":6:", "second row"]);
    assert_rejects(parse(&replace_line(&good, 6, "v1 0 1")), &[":6:", "vertex id"]);
}

#[test]
fn calibration_rejections_name_file_line_and_expectation() {
    let good = text("two.calibration");
    let parse = |t: &str| Calibration::parse(Path::new("bad.calibration"), t);
    assert_rejects(parse(&replace_line(&good, 1, "Skeletool Calibration")), &["bad.calibration:1:", "header"]);
    assert_rejects(parse(&replace_line(&good, 2, "camera stream000")), &[":2:", "`name ...`"]);
    assert_rejects(parse(&replace_line(&good, 4, "  size 1000")), &[":4:", "image height"]);
    assert_rejects(parse(&replace_line(&good, 4, "  size 0 800")), &[":4:", "positive"]);
    assert_rejects(parse(&replace_line(&good, 5, "  animated 1")), &[":5:", "animated cameras"]);
    assert_rejects(
        parse(&replace_line(&good, 6, "  intrinsic 1200 0 500 0 0 1210 400 0 0 0 1 0 0 0 0")),
        &[":7:", "16 numbers of the intrinsic"],
    );
    assert_rejects(parse(&replace_line(&good, 8, "  radial -0.1 0.02 0 0.5")), &[":8:", "three radial"]);
    assert_rejects(parse(&replace_line(&good, 9, "name stream000")), &[":9:", "twice"]);
    // Matrix rows may wrap anywhere: a short row runs into the next key.
    assert_rejects(
        parse(&replace_line(&good, 15, "    1100 0 490")),
        &[":18:", "16 numbers of the intrinsic", "`extrinsic`"],
    );
    let to_cameras = |t: &str| parse(t).unwrap().to_cameras(Path::new("bad.calibration"));
    assert_rejects(
        to_cameras(&replace_line(&good, 7, "  extrinsic 1 0 0 -100 0 1 0 1200 0 0 -1 4000 0 0 0 1")),
        &["bad.calibration", "stream000", "rotation"],
    );
    assert_rejects(
        to_cameras(&replace_line(&good, 7, "  extrinsic 2 0 0 -100 0 -1 0 1200 0 0 -1 4000 0 0 0 1")),
        &["rotation"],
    );
    assert_rejects(
        to_cameras(&replace_line(&good, 6, "  intrinsic 1200 0 500 0 3 1210 400 0 0 0 1 0 0 0 0 1")),
        &["stream000", "intrinsic"],
    );
    assert_rejects(
        to_cameras(&replace_line(&good, 6, "  intrinsic -1200 0 500 0 0 1210 400 0 0 0 1 0 0 0 0 1")),
        &["positive focal"],
    );
}

#[test]
fn character_rejections_name_file_line_and_expectation() {
    let good =
        "skeletool character file v1.0\nskeleton\n  a.skeleton\nmesh\n  a.obj\nskin\n  a.skin\npose\n  a.motion\n";
    let parse = |t: &str| CharacterFile::parse(Path::new("bad.character"), t);
    assert_rejects(parse(&replace_line(good, 1, "character v1")), &["bad.character:1:", "header"]);
    assert_rejects(parse(&replace_line(good, 4, "model")), &[":4:", "`skeleton`, `mesh`"]);
    assert_rejects(parse(&replace_line(good, 6, "mesh")), &[":6:", "twice"]);
    assert_rejects(parse(&good.replace("pose\n  a.motion\n", "")), &["bad.character", "`pose`"]);
    assert_rejects(parse(&good.replace("\n  a.motion\n", "\n")), &["bad.character:", "path of the pose"]);
    assert_rejects(parse(&replace_line(good, 2, "skeleton a.skeleton")), &[":2:", "end of the line"]);
}
