//! Stage 1: the visual hull of the frame's silhouettes as a signed distance grid.
//!
//! Each view bounds the subject by its silhouette cone; the signed distance to one cone is
//! the silhouette's pixel distance scaled by depth over focal length. A node is inside the
//! hull when it is inside every cone but `tolerance` of those that see it (robust to one
//! view's mask error); the value kept is the matching order statistic of the cone
//! distances, which is exact to a fraction of a pixel at the surface. Away from the surface
//! the grid is re-distanced by the exact 3D distance transform so that it is a true signed
//! distance (what stage 2 starts from).

use glam::Vec3;
use rayon::prelude::*;
use vinecs::distance_transform::distance_to_3d;

use crate::grid::GridShape;
use crate::views::View;

#[derive(Debug, thiserror::Error)]
pub enum HullError {
    #[error(
        "the visual hull of frame {frame} is empty: no point is inside the silhouettes of all but {tolerance} views; check the masks and the calibration"
    )]
    Empty { frame: u32, tolerance: usize },
}

/// Cone distances of all views that see `p`, combined: the `tolerance`-th largest
/// (0 = the largest, i.e. the exact intersection). Points seen by fewer than two views are
/// outside by `outside`.
pub fn hull_distance(views: &[View], p: Vec3, tolerance: usize, outside: f32) -> f32 {
    let mut d: Vec<f32> = views.iter().filter_map(|v| v.cone_distance(p)).collect();
    if d.len() < 2 {
        return outside;
    }
    d.sort_by(|a, b| b.total_cmp(a));
    d[tolerance.min(d.len() - 2)]
}

/// The hull on `shape`: signed distance in metres, negative inside.
pub fn hull_grid(views: &[View], shape: &GridShape, tolerance: usize) -> Vec<f32> {
    let far = 4.0 * shape.spacing;
    let cone: Vec<f32> =
        (0..shape.len()).into_par_iter().map(|i| hull_distance(views, shape.node(i), tolerance, far)).collect();
    redistance(&cone, shape, 1.0)
}

/// A true signed distance with the zero level of `sdf`: the values within `keep` nodes of
/// the surface are kept (they place it to a fraction of a node), the rest come from the
/// exact distance transform of the inside set.
pub fn redistance(sdf: &[f32], shape: &GridShape, keep: f32) -> Vec<f32> {
    let dims = [shape.dims.x as usize, shape.dims.y as usize, shape.dims.z as usize];
    let inside: Vec<bool> = sdf.iter().map(|&d| d < 0.0).collect();
    let outside: Vec<bool> = inside.iter().map(|&i| !i).collect();
    let to_inside = distance_to_3d(&inside, dims);
    let to_outside = distance_to_3d(&outside, dims);
    let h = shape.spacing;
    sdf.par_iter()
        .enumerate()
        .map(|(i, &d)| {
            if d.abs() < keep * h {
                return d;
            }
            if inside[i] { -(to_outside[i] - 0.5) * h } else { (to_inside[i] - 0.5) * h }
        })
        .collect()
}

/// The box to reconstruct in: a generous box around the frame's joints, shrunk to the
/// coarse hull plus a margin, grown again while the hull touches its faces.
pub fn subject_box(views: &[View], joints: &[Vec3], frame: u32, tolerance: usize) -> Result<(Vec3, Vec3), HullError> {
    let (lo, hi) =
        joints.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), &p| (a.min(p), b.max(p)));
    let margin = 0.35 * (hi - lo).max_element() + 0.2;
    let (mut lo, mut hi) = (lo - Vec3::splat(margin), hi + Vec3::splat(margin));
    for _ in 0..4 {
        let shape = GridShape::covering(lo, hi, 48);
        let inside: Vec<usize> = (0..shape.len())
            .into_par_iter()
            .filter(|&i| hull_distance(views, shape.node(i), tolerance, 1.0) < 0.0)
            .collect();
        if inside.is_empty() {
            return Err(HullError::Empty { frame, tolerance });
        }
        let (a, b) = inside.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), &i| {
            let p = shape.node(i);
            (a.min(p), b.max(p))
        });
        let pad = Vec3::splat(2.0 * shape.spacing + 0.03 * (b - a).max_element());
        let touches = (a - shape.min).min_element() < 0.5 * shape.spacing
            || (shape.max() - b).min_element() < 0.5 * shape.spacing;
        if !touches {
            return Ok((a - pad, b + pad));
        }
        // The hull reaches the box: the joints understated the subject; grow and retry.
        let grow = 0.5 * (hi - lo);
        (lo, hi) = (lo - grow, hi + grow);
    }
    tracing::warn!("the visual hull of frame {frame} still reaches its box after growing it; it may be cut off");
    Ok((lo, hi))
}

/// Views none of whose pixels look at the box: they cannot constrain the hull.
pub fn views_missing_box(views: &[View], lo: Vec3, hi: Vec3) -> Vec<&str> {
    views
        .iter()
        .filter(|v| {
            let sees = (0..27).any(|c| {
                let t = Vec3::new((c % 3) as f32, ((c / 3) % 3) as f32, (c / 9) as f32) / 2.0;
                v.cone_distance(lo + (hi - lo) * t).is_some()
            });
            !sees
        })
        .map(|v| v.camera.name.as_str())
        .collect()
}
