//! End to end: a Skeletool fixture character rendered by `make-dataset --character`, written
//! back out as a DynaCap-style folder (PNG folders, and mp4 videos when `ffmpeg` is there),
//! imported by `import-dynacap`, and compared with the rendered capture.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::Vec3;
use vinecs::Camera;
use vinecs_datasets::Capture;
use vinecs_datasets::mask_cleanup::clean_mask;
use vinecs_datasets::skeletool::calibration::CalibratedCamera;
use vinecs_datasets::skeletool::skin::SkinRow;
use vinecs_datasets::skeletool::{Calibration, Conversion, SkeletoolMotion, SkeletoolSkeleton, SkeletoolSkin};
use vinecs_datasets::video::ffmpeg_available;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/skeletool").join(name)
}

fn stem(name: &str) -> &str {
    name.split('_').next().unwrap()
}

/// A character on the 20-joint fixture skeleton: a textured box along every bone, skinned
/// to the bone's joint with a blend towards the child joint, and a skin file written with
/// the released files' glued vertex ids.
fn write_actor(dir: &Path) -> PathBuf {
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

fn run(binary: &str, args: &[&str]) {
    let output = Command::new(binary).args(args).output().unwrap();
    assert!(output.status.success(), "{binary} {args:?} failed:\n{}", String::from_utf8_lossy(&output.stderr));
}

fn copy_actor(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for name in
        ["actor.character", "actor.skeleton", "actor.obj", "actor.mtl", "actor.png", "actor.skin", "rest.motion"]
    {
        std::fs::copy(from.join(name), to.join(name)).unwrap();
    }
}

/// The capture as a DynaCap-style folder: calibration, actor files, motion; images and masks
/// per camera as `stream%03d` PNG folders, or as videos through ffmpeg.
fn write_dynacap(capture: &Capture, actor: &Path, dir: &Path, videos: bool) {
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

fn assert_cameras_equal(a: &[Camera], b: &[Camera]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!((&x.name, x.width, x.height), (&y.name, y.width, y.height));
        let k = |c: &Camera| [c.fx, c.fy, c.cx, c.cy, c.skew];
        for (p, q) in k(x).iter().zip(k(y)) {
            assert!((p - q).abs() <= 1e-6 * p.abs().max(1.0), "{}: K {p} vs {q}", x.name);
        }
        assert!(x.rotation.abs_diff_eq(y.rotation, 1e-6), "{}: R", x.name);
        assert!((x.translation - y.translation).abs().max_element() <= 1e-6, "{}: t", x.name);
    }
}

fn assert_same_poses(a: &Capture, b: &Capture) {
    assert_eq!(a.motion.keys().collect::<Vec<_>>(), b.motion.keys().collect::<Vec<_>>());
    for (frame, p) in &a.motion {
        let q = &b.motion[frame];
        assert!((p.root_translation - q.root_translation).abs().max_element() <= 1e-6, "frame {frame}");
        for (r, s) in p.rotations.iter().zip(&q.rotations) {
            assert!((*r - *s).abs().max_element() <= 1e-6, "frame {frame}: {r} vs {s}");
        }
    }
}

fn psnr(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    let mse: f64 = a.as_raw().iter().zip(b.as_raw()).map(|(&x, &y)| (x as f64 - y as f64).powi(2)).sum::<f64>()
        / a.as_raw().len() as f64;
    10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
}

#[test]
fn rendered_skeletool_character_survives_a_dynacap_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let actor = tmp.path().join("actor");
    let character = write_actor(&actor);
    let rendered = tmp.path().join("rendered");
    run(
        env!("CARGO_BIN_EXE_make-dataset"),
        &[
            "--character",
            character.to_str().unwrap(),
            "--motion",
            fixture("twenty.motion").to_str().unwrap(),
            "--train-frames",
            "10:13",
            "--test-frames",
            "13:14",
            "--views",
            "3",
            "--res",
            "64",
            "--out",
            rendered.to_str().unwrap(),
        ],
    );
    let source = Capture::open(&rendered).unwrap();
    assert_eq!((source.subject.train.clone(), source.subject.test.clone()), (vec![10, 11, 12], vec![13]));
    assert_eq!(source.subject.up, Vec3::Y);
    let foreground = source.mask(0, 12, &Default::default()).unwrap().foreground_count();
    assert!(foreground > 20, "the character is in view ({foreground} pixels)");

    let dynacap = tmp.path().join("dynacap");
    write_dynacap(&source, &actor, &dynacap, false);
    let imported = tmp.path().join("imported");
    run(
        env!("CARGO_BIN_EXE_import-dynacap"),
        &["--root", dynacap.to_str().unwrap(), "--out", imported.to_str().unwrap(), "--test-frames", "13:14"],
    );
    let back = Capture::open(&imported).unwrap();
    assert_cameras_equal(&source.cameras, &back.cameras);
    assert_same_poses(&source, &back);
    assert_eq!((back.subject.train.clone(), back.subject.test.clone()), (vec![10, 11, 12], vec![13]));
    assert_eq!((back.subject.canonical_frame, back.subject.up), (10, Vec3::Y));
    for c in 0..source.cameras.len() {
        for f in source.used_frames() {
            assert!(source.image(c, f).unwrap() == back.image(c, f).unwrap(), "camera {c} frame {f}");
            let mask = |capture: &Capture| image::open(capture.mask_path(c, f)).unwrap().to_luma8();
            assert!(clean_mask(&mask(&source)) == mask(&back), "mask of camera {c} frame {f}");
        }
    }
    // The template is the rendered character's canonical surface (same positions, unsplit).
    let template = back.template().unwrap().unwrap();
    let rendered_template = source.template().unwrap().unwrap();
    for p in &rendered_template.positions {
        let nearest = template.positions.iter().map(|q| (*q - *p).length()).fold(f32::MAX, f32::min);
        assert!(nearest < 1e-5, "template vertex {p} is {nearest} m from the imported template");
    }
    let weights = vinecs_datasets::weights_file::read_weights(
        &imported.join(vinecs_datasets::generator::TEMPLATE_WEIGHTS),
        template.vertex_count(),
        back.skeleton.len(),
    )
    .unwrap();
    assert!(weights.chunks(back.skeleton.len()).all(|row| (row.iter().sum::<f32>() - 1.0).abs() < 1e-5));

    // A subset of cameras, every second frame, images resized to half: intrinsics follow.
    let half = tmp.path().join("half");
    run(
        env!("CARGO_BIN_EXE_import-dynacap"),
        &[
            "--root",
            dynacap.to_str().unwrap(),
            "--out",
            half.to_str().unwrap(),
            "--cameras",
            "cam01",
            "--frames",
            "10:14",
            "--step",
            "2",
            "--resize",
            "32",
        ],
    );
    let half = Capture::open(&half).unwrap();
    assert_eq!(half.motion.keys().copied().collect::<Vec<_>>(), vec![10, 12]);
    let (full, small) = (&source.cameras[1], &half.cameras[0]);
    assert_eq!((small.name.as_str(), small.width, small.height), ("cam01", 32, 32));
    assert!((small.fx - full.fx / 2.0).abs() < 1e-4 && (small.cx - full.cx / 2.0).abs() < 1e-4);

    if !ffmpeg_available() {
        println!("ffmpeg is not installed: skipping the video half of the DynaCap round trip");
        return;
    }
    let video_root = tmp.path().join("dynacap-video");
    write_dynacap(&source, &actor, &video_root, true);
    let from_video = tmp.path().join("from-video");
    run(
        env!("CARGO_BIN_EXE_import-dynacap"),
        &["--root", video_root.to_str().unwrap(), "--out", from_video.to_str().unwrap(), "--test-frames", "13:14"],
    );
    let video = Capture::open(&from_video).unwrap();
    assert_cameras_equal(&source.cameras, &video.cameras);
    assert_same_poses(&source, &video);
    for c in 0..source.cameras.len() {
        for f in source.used_frames() {
            let quality = psnr(&source.image(c, f).unwrap(), &video.image(c, f).unwrap());
            assert!(quality > 35.0, "camera {c} frame {f}: PSNR {quality:.1} dB");
            let a = source.mask(c, f, &Default::default()).unwrap();
            let b = video.mask(c, f, &Default::default()).unwrap();
            assert!(a.iou(&b) > 0.95, "camera {c} frame {f}: mask IoU {}", a.iou(&b));
        }
    }
}
