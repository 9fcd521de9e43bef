//! A Skeletool actor written from scratch for the DynaCap tests (shared by
//! `datasets/tests/dynacap_round_trip.rs` and `train/tests/imported_capture.rs`): the
//! 20-joint fixture skeleton with a textured box along every bone, and a capture written back
//! out as a DynaCap-style folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use vinecs_datasets::Capture;
use vinecs_datasets::skeletool::calibration::CalibratedCamera;
use vinecs_datasets::skeletool::skin::SkinRow;
use vinecs_datasets::skeletool::{Calibration, Conversion, SkeletoolMotion, SkeletoolSkeleton, SkeletoolSkin};

pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/tests/fixtures/skeletool").join(name)
}

fn stem(name: &str) -> &str {
    name.split('_').next().unwrap()
}

/// A character on the 20-joint fixture skeleton: a textured box along every bone, skinned
/// to the bone's joint with a blend towards the child joint, and a skin file written with
/// the released files' glued vertex ids.
pub fn write_actor(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::copy(fixture("twenty.skeleton"), dir.join("actor.skeleton")).unwrap();
    let skeleton = SkeletoolSkeleton::read(&fixture("twenty.skeleton")).unwrap();
    let mut rest = vec![0.0; skeleton.dofs.len()];
    rest[10] = 15.0;
    rest[16] = 7.5;
    let rest_motion = SkeletoolMotion { frames: vec![(0, rest.clone())] };
    rest_motion.write(&dir.join("rest.motion")).unwrap();
    let conversion = Conversion::new(&skeleton, Path::new("actor.skeleton"), &[]).unwrap();
    let ours = &conversion.skeleton;
    let positions = ours.joint_positions(&conversion.pose(&rest));

    let mut bones: Vec<String> = Vec::new();
    let mut bone_of = |name: &str| -> usize {
        let s = stem(name).to_string();
        bones.iter().position(|b| *b == s).unwrap_or_else(|| {
            bones.push(s);
            bones.len() - 1
        })
    };
    let mut obj = String::from("mtllib actor.mtl\nusemtl body\n");
    let mut rows = Vec::new();
    let mut vertex = 0usize;
    for (j, joint) in ours.joints.iter().enumerate() {
        let Some(p) = joint.parent else { continue };
        let (a, b) = (positions[p] * 1000.0, positions[j] * 1000.0);
        if (b - a).length() < 1.0 {
            continue;
        }
        let axis = (b - a).normalize();
        let side = axis.any_orthonormal_vector() * 35.0;
        let other = axis.cross(side);
        let (parent_bone, child_bone) = (bone_of(&ours.joints[p].name), bone_of(&joint.name));
        for (end, centre) in [a, b].into_iter().enumerate() {
            for (k, (s, o)) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)].into_iter().enumerate() {
                let v = centre + side * s + other * o;
                writeln!(obj, "v {} {} {}", v.x, v.y, v.z).unwrap();
                let u = ((j % 4) as f32 + 0.2 + 0.6 * (k as f32 / 3.0)) / 4.0;
                writeln!(obj, "vt {u} {}", ((j / 4) as f32 + 0.2 + 0.6 * end as f32) / 5.0).unwrap();
                let influences = if end == 0 || parent_bone == child_bone {
                    vec![(parent_bone, 1.0)]
                } else {
                    vec![(parent_bone, 0.625), (child_bone, 0.375)]
                };
                rows.push(SkinRow { vertex: vertex + 4 * end + k, influences });
            }
        }
        let f = |i: usize| vertex + i + 1;
        for k in 0..4 {
            let (c0, c1) = (k, (k + 1) % 4);
            let quad = [f(c0), f(c1), f(c1 + 4), f(c0 + 4)];
            writeln!(obj, "f {0}/{0} {1}/{1} {2}/{2} {3}/{3}", quad[0], quad[1], quad[2], quad[3]).unwrap();
        }
        writeln!(obj, "f {0}/{0} {1}/{1} {2}/{2}\nf {0}/{0} {2}/{2} {3}/{3}", f(3), f(2), f(1), f(0)).unwrap();
        writeln!(obj, "f {0}/{0} {1}/{1} {2}/{2}\nf {0}/{0} {2}/{2} {3}/{3}", f(4), f(5), f(6), f(7)).unwrap();
        vertex += 8;
    }
    std::fs::write(dir.join("actor.obj"), obj).unwrap();
    std::fs::write(dir.join("actor.mtl"), "newmtl body\nKd 0.8 0.8 0.8\nmap_Kd actor.png\n").unwrap();
    let texture = image::RgbImage::from_fn(64, 80, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 3) as u8, 90 + ((x / 8 + y / 8) % 2) as u8 * 120])
    });
    texture.save(dir.join("actor.png")).unwrap();
    SkeletoolSkin { bones, rows }.write(&dir.join("actor.skin"), true).unwrap();
    let character = dir.join("actor.character");
    std::fs::write(
        &character,
        "skeletool character file v1.0\nskeleton\n  actor.skeleton\nmesh\n  actor.obj\nskin\n  actor.skin\npose\n  rest.motion\n",
    )
    .unwrap();
    character
}

pub fn copy_actor(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for name in
        ["actor.character", "actor.skeleton", "actor.obj", "actor.mtl", "actor.png", "actor.skin", "rest.motion"]
    {
        std::fs::copy(from.join(name), to.join(name)).unwrap();
    }
}

/// The capture as a DynaCap-style folder: calibration, actor files, motion; images and masks
/// per camera as `stream%03d` PNG folders, or as videos through ffmpeg.
pub fn write_dynacap(capture: &Capture, actor: &Path, dir: &Path, videos: bool) {
    copy_actor(actor, &dir.join("actor"));
    std::fs::copy(fixture("twenty.motion"), dir.join("tracked.motion")).unwrap();
    let calibration = Calibration { cameras: capture.cameras.iter().map(CalibratedCamera::from_camera).collect() };
    calibration.write(&dir.join("calibration")).unwrap();
    let frames = capture.used_frames();
    for (c, _) in capture.cameras.iter().enumerate() {
        for (folder, path) in
            [("images", Capture::image_path as fn(&Capture, usize, u32) -> PathBuf), ("masks", Capture::mask_path)]
        {
            let base = dir.join(folder);
            std::fs::create_dir_all(&base).unwrap();
            if videos {
                let first = frames[0];
                let pattern = path(capture, c, first).parent().unwrap().join("%06d.png");
                let status = Command::new("ffmpeg")
                    .args(["-v", "error", "-framerate", "25", "-start_number", &first.to_string(), "-i"])
                    .arg(&pattern)
                    .args(["-c:v", "libx264", "-crf", "4", "-pix_fmt", "yuv444p"])
                    .arg(base.join(format!("stream{c:03}.mp4")))
                    .status()
                    .unwrap();
                assert!(status.success());
            } else {
                let folder = base.join(format!("stream{c:03}"));
                std::fs::create_dir_all(&folder).unwrap();
                for &f in &frames {
                    std::fs::copy(path(capture, c, f), folder.join(format!("img_c{c}_f{f:05}.png"))).unwrap();
                }
            }
        }
    }
}
