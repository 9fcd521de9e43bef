//! End to end: a Skeletool fixture character rendered by `make-dataset --character`, written
//! back out as a DynaCap-style folder (PNG folders, and mp4 videos when `ffmpeg` is there),
//! imported by `import-dynacap`, and compared with the rendered capture.

use std::process::Command;

use glam::Vec3;
use vinecs::Camera;
use vinecs_datasets::Capture;
use vinecs_datasets::mask_cleanup::clean_mask;
use vinecs_datasets::video::ffmpeg_available;

#[path = "common/skeletool_actor.rs"]
mod skeletool_actor;
use skeletool_actor::{fixture, write_actor, write_dynacap};

fn run(binary: &str, args: &[&str]) {
    let output = Command::new(binary).args(args).output().unwrap();
    assert!(output.status.success(), "{binary} {args:?} failed:\n{}", String::from_utf8_lossy(&output.stderr));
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
    let foreground = source.mask(0, 12).unwrap().foreground_count();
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
            let a = source.mask(c, f).unwrap();
            let b = video.mask(c, f).unwrap();
            assert!(a.iou(&b) > 0.95, "camera {c} frame {f}: mask IoU {}", a.iou(&b));
        }
    }
}

/// Runs `binary`, which must refuse; returns its stderr.
fn refused(binary: &str, args: &[&str]) -> String {
    let output = Command::new(binary).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!output.status.success(), "{binary} {args:?} succeeded");
    assert!(!stderr.contains("panicked") && output.status.code() == Some(1), "{binary} {args:?}: {stderr}");
    stderr
}

#[test]
fn refused_requests_write_nothing_and_can_be_retried() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("capture");
    let out_arg = out.to_str().unwrap();
    let make = env!("CARGO_BIN_EXE_make-dataset");
    // Requests that would need more memory than any machine has, refused by their flag
    // before anything is allocated or written.
    for (flag, value) in [("--res", "100000"), ("--views", "100000000"), ("--train-frames", "1000000000")] {
        let message = refused(make, &["--out", out_arg, flag, value]);
        assert!(message.contains(flag), "{flag} {value}: {message}");
        assert!(!out.exists(), "{flag} {value} left {}", out.display());
    }
    let message = refused(
        env!("CARGO_BIN_EXE_import-dynacap"),
        &["--root", "no-such-root", "--out", out_arg, "--resize", "100000"],
    );
    assert!(message.contains("--resize"), "{message}");
    let message = refused(env!("CARGO_BIN_EXE_import-dynacap"), &["--root", "no-such-root", "--out", out_arg]);
    assert!(message.contains("no-such-root"), "{message}");
    assert!(!out.exists(), "a failed import left {}", out.display());
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0, "nothing is left beside --out either");
    // The same folder then takes a request that works.
    run(make, &["--out", out_arg, "--views", "2", "--res", "32", "--train-frames", "2", "--test-frames", "1"]);
    Capture::open(&out).unwrap();
    let message = refused(make, &["--out", out_arg, "--views", "2", "--res", "32"]);
    assert!(message.contains("--out") && message.contains("not empty"), "{message}");
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let message = refused(make, &["--out", file.to_str().unwrap()]);
    assert!(message.contains("not a folder"), "{message}");

    // perturb: a bad flag, then a capture that cannot be read, leave no folder behind.
    let noisy = tmp.path().join("noisy");
    let perturb = env!("CARGO_BIN_EXE_perturb");
    let noisy_arg = noisy.to_str().unwrap();
    let message = refused(perturb, &["--data", out_arg, "--out", noisy_arg, "--pose-noise=-1"]);
    assert!(message.contains("pose") && !noisy.exists(), "{message}");
    std::fs::write(out.join("motion.json"), "{").unwrap();
    let message = refused(perturb, &["--data", out_arg, "--out", noisy_arg, "--pose-noise", "1"]);
    assert!(message.contains("motion.json") && !noisy.exists(), "{message}");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 2, "only the capture and the file");
}
