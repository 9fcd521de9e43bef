//! PNG figures of a character: per-vertex colours (such as skinning weights painted with one
//! colour per joint) rendered with the CPU rasteriser from a ring of views.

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

/// `losses.png`: each loss term, the stepped network's gradient norm and its relative update
/// against the iteration (log scale), one panel per series that was ever non-zero, the four
/// stages one after another on the x axis.
pub fn plot_losses(records: &[crate::loss_log::LossRecord], path: &std::path::Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    crate::labels::ensure_font();
    type Series = Box<dyn Fn(&crate::loss_log::LossRecord) -> f32>;
    let mut terms: Vec<(String, Series)> = crate::config::LossTerm::ALL
        .into_iter()
        .map(|term| {
            (term.name().replace('_', " "), Box::new(move |r: &crate::loss_log::LossRecord| r.term(term)) as Series)
        })
        .collect();
    terms.push(("total".into(), Box::new(|r| r.total)));
    terms.push(("gradient norm of the stepped network".into(), Box::new(|r| r.gradient_norm)));
    terms.push(("update / parameter norm".into(), Box::new(|r| r.update_ratio)));
    terms.push(("mean pose correction (degrees)".into(), Box::new(|r| r.pose_correction)));
    let shown: Vec<_> = terms.iter().filter(|(_, f)| records.iter().any(|r| f(r) > 0.0)).collect();
    let (width, height) = (900u32, 220 * shown.len().max(1) as u32);
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((shown.len().max(1), 1));
    let stages: Vec<(crate::stage::Stage, usize, usize)> = {
        let mut spans: Vec<(crate::stage::Stage, usize, usize)> = Vec::new();
        for (i, r) in records.iter().enumerate() {
            match spans.last_mut() {
                Some(last) if last.0 == r.stage => last.2 = i,
                _ => spans.push((r.stage, i, i)),
            }
        }
        spans
    };
    for ((name, term), panel) in shown.iter().zip(panels.iter()) {
        let values: Vec<(usize, f32)> =
            records.iter().enumerate().map(|(i, r)| (i, term(r))).filter(|(_, v)| *v > 0.0 && v.is_finite()).collect();
        let (lo, hi) = values.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), (_, v)| (lo.min(*v), hi.max(*v)));
        let (lo, hi) = if lo < hi { (lo * 0.8, hi * 1.25) } else { (lo.max(1e-12) * 0.5, lo.max(1e-12) * 2.0) };
        let (first_value, last_value) = (values.first().map_or(0.0, |v| v.1), values.last().map_or(0.0, |v| v.1));
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{name}: first {first_value:.3e}, last {last_value:.3e}"),
                (crate::labels::FONT_FAMILY, 16),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(70)
            .build_cartesian_2d(0usize..records.len().max(1), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("iteration (all stages)")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .label_style((crate::labels::FONT_FAMILY, 12))
            .draw()?;
        for (k, (stage, first, last)) in stages.iter().enumerate() {
            let shade = if k % 2 == 0 { RGBColor(240, 240, 250) } else { RGBColor(250, 245, 235) };
            chart.draw_series(std::iter::once(Rectangle::new([(*first, lo), (*last + 1, hi)], shade.filled())))?;
            chart.draw_series(std::iter::once(Text::new(
                stage.name(),
                (*first, hi / 1.15),
                (crate::labels::FONT_FAMILY, 12),
            )))?;
        }
        // One line per stage, so that stages without the term leave a gap.
        for (stage, _, _) in &stages {
            let points: Vec<(usize, f32)> =
                values.iter().copied().filter(|(i, _)| records[*i].stage == *stage).collect();
            chart.draw_series(LineSeries::new(points, &BLUE))?;
        }
    }
    root.present()?;
    Ok(())
}

/// A bar chart of the mean pose correction of each joint (degrees), one bar a joint.
pub fn plot_pose_corrections(joints: &[&str], degrees: &[f32], path: &std::path::Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    crate::labels::ensure_font();
    let height = (90 + 16 * joints.len()) as u32;
    let root = BitMapBackend::new(path, (760, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let top = degrees.iter().copied().fold(0.0f32, f32::max).max(1e-3) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption("mean correction of the tracked pose per joint (degrees)", (crate::labels::FONT_FAMILY, 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(170)
        .build_cartesian_2d(0f32..top, (0..joints.len()).into_segmented())?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(joints.len())
        .y_label_formatter(&|y| match y {
            SegmentValue::CenterOf(i) => joints.get(*i).map_or(String::new(), |n| n.to_string()),
            _ => String::new(),
        })
        .label_style((crate::labels::FONT_FAMILY, 12))
        .draw()?;
    chart.draw_series(degrees.iter().enumerate().map(|(i, &d)| {
        Rectangle::new([(0.0, SegmentValue::Exact(i)), (d, SegmentValue::Exact(i + 1))], BLUE.mix(0.6).filled())
    }))?;
    root.present()?;
    Ok(())
}
