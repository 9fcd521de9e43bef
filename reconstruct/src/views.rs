//! The canonical frame as the reconstruction sees it: per view the camera, the foreground
//! mask, its signed distance in pixels (negative inside), and the image as linear floats.
//! Views that cannot help are dropped here, each with a warning that names it.

use glam::{Vec2, Vec3};
use vinecs::camera::Camera;
use vinecs_datasets::Capture;

pub struct View {
    pub camera: Camera,
    pub width: usize,
    pub height: usize,
    pub mask: Vec<bool>,
    /// Signed distance to the silhouette boundary in pixels: negative inside, the boundary
    /// half a pixel beyond the last foreground pixel centre.
    pub signed_distance: Vec<f32>,
    /// RGB in [0, 1], row-major.
    pub rgb: Vec<[f32; 3]>,
    /// The silhouette touches the image border, so the subject may extend outside the view.
    pub touches_border: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(transparent)]
    Capture(#[from] vinecs_datasets::CaptureError),
    #[error(
        "frame {frame}: only {usable} view(s) have a usable silhouette; reconstruction needs at least 2 ({dropped})"
    )]
    TooFewViews { frame: u32, usable: usize, dropped: String },
}

impl View {
    /// Bilinear signed pixel distance at a pixel position, or `None` outside the image.
    pub fn signed_distance_at(&self, pixel: Vec2) -> Option<f32> {
        bilinear(&self.signed_distance, self.width, self.height, pixel)
    }

    pub fn mask_at(&self, x: usize, y: usize) -> bool {
        self.mask[y * self.width + x]
    }

    /// World-space signed distance to this view's silhouette cone: the pixel distance
    /// scaled by depth over focal length. `None` where the point leaves the image.
    pub fn cone_distance(&self, p: Vec3) -> Option<f32> {
        let (pixel, depth) = self.camera.project(p)?;
        let d = self.signed_distance_at(pixel)?;
        Some(d * depth / (0.5 * (self.camera.fx + self.camera.fy)))
    }
}

fn bilinear(values: &[f32], width: usize, height: usize, pixel: Vec2) -> Option<f32> {
    let (x, y) = (pixel.x - 0.5, pixel.y - 0.5);
    if !(x >= 0.0 && y >= 0.0 && x <= (width - 1) as f32 && y <= (height - 1) as f32) {
        return None;
    }
    let (x0, y0) = ((x as usize).min(width - 2), (y as usize).min(height - 2));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let at = |dx: usize, dy: usize| values[(y0 + dy) * width + x0 + dx];
    Some((at(0, 0) * (1.0 - fx) + at(1, 0) * fx) * (1.0 - fy) + (at(0, 1) * (1.0 - fx) + at(1, 1) * fx) * fy)
}

/// The views of `frame`, without those whose silhouette is empty (the subject not seen, or
/// a failed mask: it would carve everything) or covers the whole image (it carves nothing
/// and its colours are not the subject's).
pub fn load_views(capture: &Capture, frame: u32) -> Result<Vec<View>, ViewError> {
    let mut views = Vec::new();
    let mut dropped = Vec::new();
    for (i, camera) in capture.cameras.iter().enumerate() {
        // The capture's cached distance transforms (shared with training), the mask being
        // where the distance to the foreground is zero.
        let distances = capture.distances(i, frame)?;
        let (width, height) = (distances.width, distances.height);
        let mask: Vec<bool> = distances.outside.iter().map(|&d| d == 0.0).collect();
        let foreground = mask.iter().filter(|&&m| m).count();
        if foreground == 0 {
            tracing::warn!(
                "{}: camera {} sees no foreground in frame {frame}; the view is left out of the reconstruction",
                capture.mask_source_path(i, frame).display(),
                camera.name
            );
            dropped.push(format!("{}: empty mask", camera.name));
            continue;
        }
        if foreground == width * height {
            tracing::warn!(
                "{}: the mask of camera {} covers the whole image in frame {frame}; the view is left out of the reconstruction",
                capture.mask_source_path(i, frame).display(),
                camera.name
            );
            dropped.push(format!("{}: full mask", camera.name));
            continue;
        }
        let touches_border = (0..width).any(|x| mask[x] || mask[(height - 1) * width + x])
            || (0..height).any(|y| mask[y * width] || mask[y * width + width - 1]);
        if touches_border {
            tracing::warn!(
                "{}: the silhouette of camera {} touches the image border in frame {frame}; parts of the subject outside the image are kept, not carved, by this view",
                capture.mask_source_path(i, frame).display(),
                camera.name
            );
        }
        let signed_distance = distances
            .outside
            .iter()
            .zip(&distances.inside)
            .map(|(&out, &inside)| if out > 0.0 { out - 0.5 } else { 0.5 - inside })
            .collect();
        let image = capture.image(i, frame)?;
        let rgb = image.pixels().map(|p| p.0.map(|c| c as f32 / 255.0)).collect();
        views.push(View { camera: camera.clone(), width, height, mask, signed_distance, rgb, touches_border });
    }
    if views.len() < 2 {
        return Err(ViewError::TooFewViews { frame, usable: views.len(), dropped: dropped.join(", ") });
    }
    Ok(views)
}
