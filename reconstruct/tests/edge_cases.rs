//! Reconstruction on generated CesiumMan captures: refinement beats the hull, and views that
//! cannot help (empty or full masks, a camera looking away, a silhouette cut by the image
//! border) are warned about and left out, never a panic or an empty mesh.

use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex};

use glam::Vec3;
use vinecs::camera::Camera;
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::{cesium_man, ensure_default_capture};
use vinecs_datasets::generator::{GeneratorOptions, generate};
use vinecs_reconstruct::{ReconstructError, ReconstructOptions, Reconstruction, chamfer_to_truth, reconstruct};

fn capture(dir: &Path, views: usize, resolution: u32) -> Capture {
    let options =
        GeneratorOptions { views, resolution, train_frames: 1, test_frames: 1, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, dir, false).unwrap();
    Capture::open(dir).unwrap()
}

/// Everything logged while `f` runs, as text.
#[derive(Clone, Default)]
struct Log(Arc<Mutex<Vec<u8>>>);

impl Write for Log {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn logged<T>(f: impl FnOnce() -> T) -> (T, String) {
    let log = Log::default();
    let writer = log.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_ansi(false)
        .with_writer(move || writer.clone())
        .with_max_level(tracing::Level::WARN);
    let value = tracing::subscriber::with_default(subscriber.finish(), f);
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    (value, text)
}

fn quick(capture: &Capture, resolution: u32, iterations: usize) -> Result<Reconstruction, ReconstructError> {
    let options = ReconstructOptions { resolution, iterations, ..ReconstructOptions::default() };
    reconstruct(capture, &options, &indicatif::ProgressBar::hidden())
}

fn write_mask(capture: &Capture, camera: usize, value: impl Fn(u32, u32, u8) -> u8) {
    let frame = capture.subject.canonical_frame;
    let path = capture.mask_path(camera, frame);
    let mut mask = image::open(&path).unwrap().into_luma8();
    for (x, y, p) in mask.enumerate_pixels_mut() {
        p.0[0] = value(x, y, p.0[0]);
    }
    mask.save(&path).unwrap();
}

fn truth(capture: &Capture) -> vinecs::TriMesh {
    capture.template().unwrap().unwrap()
}

/// The default capture (8 views, 256 px) at the default options: the floor of the README's
/// table (refined under 0.8 cm, and under the hull).
#[test]
fn refinement_beats_the_visual_hull() {
    let capture = Capture::open(&ensure_default_capture(false).unwrap()).unwrap();
    let options = ReconstructOptions::default();
    let r = reconstruct(&capture, &options, &indicatif::ProgressBar::hidden()).unwrap();
    let (hull, refined) = chamfer_to_truth(&r, &truth(&capture)).unwrap();
    println!("hull {hull:.3} cm, refined {refined:.3} cm");
    assert!(refined < hull, "refined {refined:.3} cm is not better than the hull {hull:.3} cm");
    assert!(refined < 0.8, "refined surface {refined:.3} cm from the truth");
    assert_eq!(r.report.views_used.len(), 8);
    assert!(r.mesh.colors.is_some());
    // Closed (watertight): no edge on the border of the surface, every edge in an even number
    // of triangles. Surface nets makes an edge non-manifold (4 triangles) where two sheets of
    // the surface touch along a grid edge; those stay rare.
    let mut edges = std::collections::HashMap::new();
    for t in &r.mesh.faces {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let border = edges.values().filter(|&&n| n % 2 == 1).count();
    let non_manifold = edges.values().filter(|&&n| n > 2).count();
    assert_eq!(border, 0, "the refined mesh has {border} border edges");
    assert!(non_manifold * 100 < edges.len(), "{non_manifold} of {} edges are non-manifold", edges.len());
}

#[test]
fn empty_and_full_masks_are_left_out_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(dir.path(), 6, 128);
    write_mask(&capture, 0, |_, _, _| 0);
    write_mask(&capture, 1, |_, _, _| 255);
    let (r, log) = logged(|| quick(&capture, 48, 40));
    let r = r.unwrap();
    assert!(log.contains("sees no foreground") && log.contains(&capture.cameras[0].name), "{log}");
    assert!(log.contains("covers the whole image") && log.contains(&capture.cameras[1].name), "{log}");
    let used: Vec<&String> = r.report.views_used.iter().collect();
    assert_eq!(used.len(), 4);
    assert!(!used.contains(&&capture.cameras[0].name) && !used.contains(&&capture.cameras[1].name));
    // Four views still bound the subject: a mesh near it, not an empty or a box-sized one.
    let (_, refined) = chamfer_to_truth(&r, &truth(&capture)).unwrap();
    assert!(refined < 6.0, "{refined:.2} cm");
}

#[test]
fn too_few_usable_views_is_an_error_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(dir.path(), 3, 96);
    write_mask(&capture, 0, |_, _, _| 0);
    write_mask(&capture, 1, |_, _, _| 0);
    let (r, log) = logged(|| quick(&capture, 32, 10));
    let err = r.err().expect("reconstructed from one view").to_string();
    assert!(err.contains("only 1 view(s)") && err.contains(&capture.cameras[0].name), "{err}");
    assert!(log.contains("sees no foreground"), "{log}");
}

#[test]
fn a_camera_looking_away_is_reported_and_does_not_carve() {
    let dir = tempfile::tempdir().unwrap();
    let mut capture = capture(dir.path(), 6, 128);
    let truth = truth(&capture);
    let c = &capture.cameras[2];
    let eye = c.centre();
    let away = eye + (eye - Vec3::new(0.0, eye.y, 0.0)).normalize();
    let original = c.clone();
    capture.cameras[2] = Camera::look_at(&c.name, c.width, c.height, c.fx, eye, away, Vec3::Y);
    let (looking_away, log) = logged(|| quick(&capture, 48, 0));
    let looking_away = looking_away.unwrap();
    assert!(log.contains("does not see the subject's box") && log.contains(&capture.cameras[2].name), "{log}");
    // The same as leaving that camera out altogether.
    capture.cameras[2] = original;
    write_mask(&capture, 2, |_, _, _| 0);
    let left_out = quick(&capture, 48, 0).unwrap();
    let (a, _) = chamfer_to_truth(&looking_away, &truth).unwrap();
    let (b, _) = chamfer_to_truth(&left_out, &truth).unwrap();
    assert_eq!(looking_away.hull.vertex_count(), left_out.hull.vertex_count());
    assert!((a - b).abs() < 1e-3, "hull {a:.3} cm with the camera looking away, {b:.3} cm without it");
}

#[test]
fn a_silhouette_touching_the_border_is_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture(dir.path(), 6, 128);
    let frame = capture.subject.canonical_frame;
    // A foreground strip along the left border, as when the subject leaves the image.
    write_mask(&capture, 3, |x, y, v| if x < 3 && (40..80).contains(&y) { 255 } else { v });
    let (r, log) = logged(|| quick(&capture, 48, 20));
    r.unwrap();
    let path = capture.mask_path(3, frame);
    assert!(log.contains("touches the image border") && log.contains(&path.display().to_string()), "{log}");
}
