//! `reconstruction.png`: the visual hull and the refined surface side by side from three of
//! the capture's cameras, coloured by distance to the true template where the capture has
//! one (otherwise by the reconstruction's own colours).

use glam::Vec3;
use image::{Rgb, RgbImage};
use vinecs::closest_point::SurfaceQuery;
use vinecs::{Camera, TriMesh};

use vinecs_figures::labels::{caption, grid};
use vinecs_figures::meshes::{colour_bar, colour_map, render_colors};

/// Distance (cm) above which the colour map saturates.
const MAX_CM: f32 = 2.0;

/// Rows: the hull, the refined surface (and the truth when given); columns: `cameras`.
pub fn reconstruction_figure(
    hull: &TriMesh,
    refined: &TriMesh,
    truth: Option<&TriMesh>,
    cameras: &[Camera],
) -> anyhow::Result<RgbImage> {
    let query = truth.map(SurfaceQuery::new).transpose()?;
    let mut rows: Vec<(String, &TriMesh, Vec<Vec3>)> = Vec::new();
    for (name, mesh) in [("visual hull", hull), ("refined", refined)] {
        let (colours, label) = match &query {
            Some(q) => {
                let d: Vec<f32> = q.distances(&mesh.positions).iter().map(|d| 100.0 * d).collect();
                let mean = d.iter().sum::<f32>() / d.len().max(1) as f32;
                (
                    d.iter().map(|&e| colour_map(e / MAX_CM)).collect(),
                    format!("{name}: vertex to truth, mean {mean:.2} cm"),
                )
            }
            None => {
                (mesh.colors.clone().unwrap_or_else(|| vec![Vec3::splat(0.7); mesh.vertex_count()]), name.to_string())
            }
        };
        rows.push((label, mesh, colours));
    }
    if let Some(t) = truth {
        rows.push(("true template".to_string(), t, vec![Vec3::splat(0.75); t.vertex_count()]));
    }
    let mut panels = Vec::new();
    for (label, mesh, colours) in &rows {
        for (i, camera) in cameras.iter().enumerate() {
            let render = render_colors(mesh, colours, camera);
            panels.push(if i == 0 { caption(&render, label) } else { caption(&render, &camera.name) });
        }
    }
    let sheet = grid(&panels, cameras.len());
    if query.is_none() {
        return Ok(sheet);
    }
    let bar = colour_bar(sheet.width(), MAX_CM);
    let mut out = RgbImage::from_pixel(sheet.width(), sheet.height() + bar.height(), Rgb([255, 255, 255]));
    image::imageops::overlay(&mut out, &sheet, 0, 0);
    image::imageops::overlay(&mut out, &bar, 0, sheet.height() as i64);
    Ok(out)
}

/// Three cameras spread over the capture's list.
pub fn three_cameras(cameras: &[Camera]) -> Vec<Camera> {
    let n = cameras.len();
    let mut picked: Vec<usize> = vec![0, n / 3, 2 * n / 3];
    picked.dedup();
    picked.into_iter().map(|i| cameras[i].clone()).collect()
}
