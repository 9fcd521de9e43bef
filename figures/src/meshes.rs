//! Meshes rendered with per-vertex colours into a camera or a turntable of them, the joints'
//! palette that paints skinning weights, and the colour map and bar of error figures.

use glam::Vec3;
use image::{Rgb, RgbImage};
use vinecs::rasterizer::{rasterize, triangle_at};
use vinecs::{Camera, TriMesh};
use vinecs_datasets::generator::rig;

use crate::labels::caption;

/// A distinct colour per joint: hues spread by the golden angle, so neighbours differ.
pub fn joint_palette(joints: usize) -> Vec<Vec3> {
    (0..joints)
        .map(|j| {
            let h = (j as f32 * 0.618_034).fract() * 6.0;
            let (s, v) = (0.75, 0.95);
            let c = v * s;
            let x = c * (1.0 - (h % 2.0 - 1.0).abs());
            let (r, g, b) = match h as u32 {
                0 => (c, x, 0.0),
                1 => (x, c, 0.0),
                2 => (0.0, c, x),
                3 => (0.0, x, c),
                4 => (x, 0.0, c),
                _ => (c, 0.0, x),
            };
            Vec3::new(r, g, b) + Vec3::splat(v - c)
        })
        .collect()
}

/// Blends the palette by `[N, J]` weights.
pub fn paint_weights(weights: &[f32], joints: usize) -> Vec<Vec3> {
    let palette = joint_palette(joints);
    weights.chunks(joints).map(|row| row.iter().zip(&palette).map(|(w, c)| *c * *w).sum()).collect()
}

/// A perceptually ordered map from 0 (dark blue) to 1 (yellow), piecewise linear through
/// viridis' key colours.
pub fn colour_map(t: f32) -> Vec3 {
    const KEYS: [[f32; 3]; 5] = [
        [0.267, 0.005, 0.329],
        [0.230, 0.322, 0.546],
        [0.128, 0.567, 0.551],
        [0.369, 0.789, 0.383],
        [0.993, 0.906, 0.144],
    ];
    let t = t.clamp(0.0, 1.0) * (KEYS.len() - 1) as f32;
    let (i, f) = ((t as usize).min(KEYS.len() - 2), t - (t as usize).min(KEYS.len() - 2) as f32);
    Vec3::from(KEYS[i]).lerp(Vec3::from(KEYS[i + 1]), f)
}

/// A horizontal strip of the colour map labelled with its range.
pub fn colour_bar(width: u32, max_cm: f32) -> RgbImage {
    let mut bar = RgbImage::from_pixel(width, 14, Rgb([255, 255, 255]));
    for x in 0..width {
        let c = colour_map(x as f32 / (width - 1).max(1) as f32) * 255.0;
        for y in 0..14 {
            bar.put_pixel(x, y, Rgb([c.x as u8, c.y as u8, c.z as u8]));
        }
    }
    caption(&bar, &format!("0 cm .. {max_cm:.1} cm"))
}

/// Renders `mesh` with per-vertex `colors` (sRGB, lightly shaded) into one camera.
pub fn render_colors(mesh: &TriMesh, colors: &[Vec3], camera: &Camera) -> RgbImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let centre = camera.centre();
    let far = mesh.positions.iter().map(|p| (*p - centre).length()).fold(0.0, f32::max) * 1.5;
    let clip: Vec<[f32; 4]> = mesh.positions.iter().map(|&p| camera.clip(p, 0.01, far.max(0.1))).collect();
    let raster = rasterize(&clip, &mesh.faces, w, h);
    let normals = mesh.vertex_normals_of(&mesh.positions);
    let mut image = RgbImage::from_pixel(camera.width, camera.height, Rgb([255, 255, 255]));
    for (k, pixel) in raster.iter().enumerate() {
        let Some(face) = triangle_at(pixel) else {
            continue;
        };
        let f = mesh.faces[face as usize];
        let b = [pixel[0], pixel[1], 1.0 - pixel[0] - pixel[1]];
        let color: Vec3 = f.iter().zip(b).map(|(&i, w)| colors[i as usize] * w).sum();
        let point: Vec3 = f.iter().zip(b).map(|(&i, w)| mesh.positions[i as usize] * w).sum();
        let normal: Vec3 = f.iter().zip(b).map(|(&i, w)| normals[i as usize] * w).sum::<Vec3>().normalize_or_zero();
        let shade = 0.55 + 0.45 * normal.dot((centre - point).normalize()).abs();
        let rgb = (color * shade).clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
        image.put_pixel((k % w) as u32, (k / w) as u32, Rgb([rgb.x as u8, rgb.y as u8, rgb.z as u8]));
    }
    image
}

/// `views` renders side by side, cameras on a ring around the mesh looking at its centre.
pub fn turntable(mesh: &TriMesh, colors: &[Vec3], up: Vec3, views: usize, size: u32) -> RgbImage {
    let (lo, hi) = mesh.bounds();
    let cameras = rig::two_rings(2 * views, size, (lo + hi) / 2.0, (hi - lo).length() / 2.0, up);
    let mut sheet = RgbImage::from_pixel(size * views as u32, size, Rgb([255, 255, 255]));
    for (i, camera) in cameras.iter().take(views).enumerate() {
        image::imageops::overlay(&mut sheet, &render_colors(mesh, colors, camera), (i as u32 * size) as i64, 0);
    }
    sheet
}
