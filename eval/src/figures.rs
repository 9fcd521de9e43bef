//! PNG figures of an evaluation: the posed meshes over the captured images (Fig. 3), the
//! learned weights painted on the posed template (Fig. 4), and per-vertex distance maps to
//! the ground truth (Fig. 5). Panels are laid out in a grid with a caption strip above each.

use glam::Vec3;
use image::{Rgb, RgbImage};
use vinecs::{Camera, TriMesh};
use vinecs_datasets::Capture;
use vinecs_figures::meshes::{colour_bar, colour_map, paint_weights, render_colors};
use vinecs_train::data::frame_pose;

use vinecs_figures::labels::{caption, grid};
use vinecs_train::loaded_run::LoadedRun;

/// Alpha-blends a shaded render of `mesh` over `image` where the mesh covers it.
fn overlay(image: &RgbImage, mesh: &TriMesh, colour: Vec3, camera: &Camera) -> RgbImage {
    let colours = vec![colour; mesh.vertex_count()];
    let render = render_colors(mesh, &colours, camera);
    let mut out = image.clone();
    for (o, r) in out.pixels_mut().zip(render.pixels()) {
        if r.0 != [255, 255, 255] {
            for c in 0..3 {
                o.0[c] = ((o.0[c] as f32) * 0.4 + (r.0[c] as f32) * 0.6) as u8;
            }
        }
    }
    out
}

/// Fig. 3: for each (frame, camera), the captured image, the initial weights' mesh over it
/// and the run's mesh over it.
pub fn posed_over_images(
    capture: &Capture,
    run: &LoadedRun,
    frames: &[u32],
    cameras: &[usize],
) -> anyhow::Result<RgbImage> {
    let mut panels = Vec::new();
    for &frame in frames {
        let pose = frame_pose(capture, frame, capture.pose(frame).expect("test frames have poses"));
        let initial = run.character.template.with_positions(run.pose_initial(&pose));
        let ours = run.character.template.with_positions(run.pose(&pose));
        for &c in cameras {
            let camera = &capture.cameras[c];
            let image = capture.image(c, frame)?;
            panels.push(caption(&image, &format!("frame {frame}, {}", camera.name)));
            panels.push(caption(&overlay(&image, &initial, Vec3::new(0.95, 0.55, 0.2), camera), "initial weights"));
            panels.push(caption(&overlay(&image, &ours, Vec3::new(0.2, 0.6, 0.95), camera), &run.name));
        }
    }
    Ok(grid(&panels, 3))
}

/// Fig. 4: the weights painted with one colour per joint, on the template posed in each
/// frame: the initial weights in the top row, the run's (pose-dependent) weights below.
pub fn weights_in_poses(
    capture: &Capture,
    run: &LoadedRun,
    frames: &[u32],
    camera: &Camera,
) -> anyhow::Result<RgbImage> {
    let j = run.character.joints;
    let mut top = Vec::new();
    let mut bottom = Vec::new();
    for &frame in frames {
        let pose = frame_pose(capture, frame, capture.pose(frame).expect("test frames have poses"));
        let initial = run.character.template.with_positions(run.pose_initial(&pose));
        top.push(caption(
            &render_colors(&initial, &paint_weights(&run.character.weights, j), camera),
            &format!("initial, frame {frame}"),
        ));
        let ours = run.character.template.with_positions(run.pose(&pose));
        bottom.push(caption(
            &render_colors(&ours, &paint_weights(&run.weights(&pose), j), camera),
            &format!("{}, frame {frame}", run.name),
        ));
    }
    top.extend(bottom);
    Ok(grid(&top, frames.len()))
}

/// Fig. 5: per-vertex distance (cm) of each method's posed template to the ground truth,
/// coloured from 0 to `max_cm`.
/// Height, pixels, below which a figure's panels are rendered larger than the capture's images:
/// a 128-pixel view shows no hem and leaves no room for its caption.
const MIN_PANEL_HEIGHT: u32 = 384;

/// `camera` with its image enlarged by a whole factor until it is at least `height` pixels high
/// (the same view, finer pixels).
fn at_least(camera: &Camera, height: u32) -> Camera {
    let factor = height.div_ceil(camera.height.max(1)).max(1);
    camera.rescaled(camera.width * factor, camera.height * factor)
}

pub fn error_maps(meshes: &[(String, TriMesh, Vec<f32>)], camera: &Camera, max_cm: f32) -> RgbImage {
    let camera = &at_least(camera, MIN_PANEL_HEIGHT);
    let panels: Vec<RgbImage> = meshes
        .iter()
        .map(|(name, mesh, errors)| {
            let colours: Vec<Vec3> = errors.iter().map(|e| colour_map(e / max_cm)).collect();
            let mean = errors.iter().sum::<f32>() / errors.len().max(1) as f32;
            caption(&render_colors(mesh, &colours, camera), &format!("{name}: mean {mean:.2} cm"))
        })
        .collect();
    let mut sheet = grid(&panels, panels.len());
    let bar = colour_bar(sheet.width(), max_cm);
    let mut out = RgbImage::from_pixel(sheet.width(), sheet.height() + bar.height(), Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, &sheet, 0, 0);
    image::imageops::overlay(&mut out, &bar, 0, sheet.height() as i64);
    sheet = out;
    sheet
}
