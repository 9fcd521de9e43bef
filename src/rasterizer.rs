//! Z-buffered triangle rasteriser on the CPU: per pixel the visible triangle, its depth and
//! perspective-correct barycentrics. It is the ndarray forward of the `rasterize` operator,
//! so it works on plain slices and matches nvdiffrast's output layout.
//!
//! Input vertices are homogeneous clip coordinates `(x, y, z, w)` whose `x / w, y / w` are
//! pixel coordinates (see [`crate::Camera::clip`]) and whose `z / w` in `[-1, 1]` is the
//! depth. Pixels are sampled at their centres (`i + 0.5`). Output per pixel:
//! `[u, v, z / w, triangle id + 1]`, all zero where no triangle covers the pixel, with the
//! attribute at the pixel being `u a0 + v a1 + (1 - u - v) a2`. Triangles with a vertex at
//! `w <= 0` are skipped (no clipping); both facings are drawn; among equal depths the lowest
//! triangle id wins.

use rayon::prelude::*;

/// Rows of pixels rasterised together by one task; triangles are binned per band.
const BAND_ROWS: usize = 16;

/// One rasterised view, `height * width` pixels in row-major order.
pub type Raster = Vec<[f32; 4]>;

/// Screen-space set-up of one triangle shared by all of its pixels: its screen barycentrics
/// and depth as planes `a x + b y + c` over pixel coordinates.
#[derive(Clone, Copy)]
struct Setup {
    /// Barycentric planes of the three corners, `[a, b, c]` each, in coordinates relative to
    /// `origin` (the first corner) so that `c` stays small and shared edges stay watertight.
    bary: [[f32; 3]; 3],
    origin: [f32; 2],
    /// `1 / a` of each barycentric plane (infinite where `a` is zero).
    inv_slope: [f32; 3],
    depth: [f32; 3],
    inv_w: [f32; 3],
    x_range: (usize, usize),
    y_range: (usize, usize),
}

fn setup(clip: &[[f32; 4]], face: [u32; 3], width: usize, height: usize) -> Option<Setup> {
    let v = face.map(|i| clip[i as usize]);
    if v.iter().any(|c| c[3].is_nan() || c[3] <= 0.0 || !c.iter().all(|x| x.is_finite())) {
        return None;
    }
    let s = v.map(|c| [c[0] / c[3], c[1] / c[3]]);
    // Twice the signed area; corner i's barycentric is the edge function of the opposite
    // edge (a, b) divided by it: ((b - a) x (p - a)) / area.
    let area = (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[1][1] - s[0][1]) * (s[2][0] - s[0][0]);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    let inv = 1.0 / area;
    let origin = s[0];
    let local = s.map(|p| [p[0] - origin[0], p[1] - origin[1]]);
    let plane = |a: [f32; 2], b: [f32; 2]| {
        [-(b[1] - a[1]) * inv, (b[0] - a[0]) * inv, ((b[1] - a[1]) * a[0] - (b[0] - a[0]) * a[1]) * inv]
    };
    let bary = [plane(local[1], local[2]), plane(local[2], local[0]), plane(local[0], local[1])];
    let z = v.map(|c| c[2] / c[3]);
    let depth = std::array::from_fn(|k| bary[0][k] * z[0] + bary[1][k] * z[1] + bary[2][k] * z[2]);
    // Pixel i is covered when its centre i + 0.5 lies inside; clamp the box to the image.
    let range = |k: usize, size: usize| {
        let lo = s.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min);
        let hi = s.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max);
        let first = (lo - 0.5).ceil().max(0.0);
        let last = (hi - 0.5).floor().min(size as f32 - 1.0);
        (first <= last).then_some((first as usize, last as usize + 1))
    };
    let inv_slope = bary.map(|p| 1.0 / p[0]);
    Some(Setup {
        bary,
        origin,
        inv_slope,
        depth,
        inv_w: v.map(|c| 1.0 / c[3]),
        x_range: range(0, width)?,
        y_range: range(1, height)?,
    })
}

/// Pixel columns of row centre `py` that may be covered: where all three barycentric planes
/// are non-negative, widened by a pixel so that the per-pixel test alone decides coverage
/// (the span only skips pixels that are certainly outside). Also returns the row's plane
/// offsets `b y + c` of the three barycentrics and of the depth.
#[inline]
fn row_span(t: &Setup, py: f32) -> Option<(usize, usize, [f32; 3], f32)> {
    let (mut lo, mut hi) = (t.x_range.0 as f32, t.x_range.1 as f32 - 1.0);
    let dy = py - t.origin[1];
    let offsets: [f32; 3] = std::array::from_fn(|i| t.bary[i][1] * dy + t.bary[i][2]);
    for i in 0..3 {
        // a (x + 0.5 - origin_x) + offset >= 0
        let (a, r) = (t.bary[i][0], offsets[i]);
        // The first covered column is ceil(v - 0.5) and the last floor(v - 0.5); truncation
        // (floor for the non-negative columns that matter, no libm call) and truncation + 1
        // bound them with up to a pixel of slack for rounding.
        if a > 0.0 {
            lo = lo.max(((-r * t.inv_slope[i] + t.origin[0] - 0.5) as i32) as f32);
        } else if a < 0.0 {
            hi = hi.min(((-r * t.inv_slope[i] + t.origin[0] - 0.5) as i32 + 1) as f32);
        } else if r < 0.0 {
            return None;
        }
    }
    let depth_offset = t.depth[1] * dy + t.depth[2];
    (lo <= hi).then(|| {
        (lo.max(t.x_range.0 as f32) as usize, (hi + 1.0).min(t.x_range.1 as f32) as usize, offsets, depth_offset)
    })
}

/// Rasterises one view. `clip` holds one entry per vertex.
pub fn rasterize(clip: &[[f32; 4]], faces: &[[u32; 3]], width: usize, height: usize) -> Raster {
    let mut out = vec![[0.0f32; 4]; width * height];
    rasterize_into(clip, faces, width, height, &mut out, false);
    out
}

/// Rasterises `clip.len() / vertices` views (clip is `[C, N, 4]` flattened) in parallel,
/// returning `[C, H, W, 4]` flattened.
pub fn rasterize_views(clip: &[[f32; 4]], vertices: usize, faces: &[[u32; 3]], width: usize, height: usize) -> Raster {
    assert!(vertices > 0 && clip.len().is_multiple_of(vertices), "clip must be [C, N, 4]");
    // Freshly allocated zeros need no clearing: pages no triangle touches are never written.
    let mut out = vec![[0.0f32; 4]; clip.len() / vertices * width * height];
    out.par_chunks_mut(width * height)
        .zip(clip.par_chunks(vertices))
        .for_each(|(view, clip)| rasterize_into(clip, faces, width, height, view, false));
    out
}

/// [`rasterize_views`] into an existing `[C, H, W, 4]` buffer (any previous content is
/// overwritten), so that repeated calls reuse memory instead of faulting in new pages, which
/// on a fresh 8 x 512 x 512 buffer costs several times the rasterisation itself.
pub fn rasterize_views_into(
    clip: &[[f32; 4]],
    vertices: usize,
    faces: &[[u32; 3]],
    width: usize,
    height: usize,
    out: &mut [[f32; 4]],
) {
    assert!(vertices > 0 && clip.len().is_multiple_of(vertices), "clip must be [C, N, 4]");
    assert_eq!(out.len(), clip.len() / vertices * width * height, "output must be [C, H, W, 4]");
    out.par_chunks_mut(width * height)
        .zip(clip.par_chunks(vertices))
        .for_each(|(view, clip)| rasterize_into(clip, faces, width, height, view, true));
}

/// Rasterises one view into `out`, band by band; with `clear` each band is zeroed first while
/// it is in cache, otherwise `out` must already be zero.
fn rasterize_into(
    clip: &[[f32; 4]],
    faces: &[[u32; 3]],
    width: usize,
    height: usize,
    out: &mut [[f32; 4]],
    clear: bool,
) {
    assert_eq!(out.len(), width * height);
    let setups: Vec<Option<Setup>> = faces.par_iter().map(|&f| setup(clip, f, width, height)).collect();
    let bands = height.div_ceil(BAND_ROWS);
    let mut binned: Vec<Vec<u32>> = vec![Vec::new(); bands];
    for (id, t) in setups.iter().enumerate() {
        if let Some(t) = t {
            for band in t.y_range.0 / BAND_ROWS..=(t.y_range.1 - 1) / BAND_ROWS {
                binned[band].push(id as u32);
            }
        }
    }
    out.par_chunks_mut(BAND_ROWS * width).zip(binned.par_iter()).enumerate().for_each(|(band, (pixels, triangles))| {
        if clear {
            pixels.fill([0.0; 4]);
        }
        let row0 = band * BAND_ROWS;
        let rows = pixels.len() / width;
        let mut depth = vec![f32::INFINITY; pixels.len()];
        for &id in triangles {
            let t = setups[id as usize].as_ref().unwrap();
            let (y0, y1) = (t.y_range.0.max(row0), t.y_range.1.min(row0 + rows));
            for y in y0..y1 {
                let Some((x0, x1, offsets, depth_offset)) = row_span(t, y as f32 + 0.5) else {
                    continue;
                };
                let row = (y - row0) * width;
                for x in x0..x1 {
                    let px = x as f32 + 0.5 - t.origin[0];
                    let b = [
                        t.bary[0][0] * px + offsets[0],
                        t.bary[1][0] * px + offsets[1],
                        t.bary[2][0] * px + offsets[2],
                    ];
                    if b[0] < 0.0 || b[1] < 0.0 || b[2] < 0.0 {
                        continue;
                    }
                    let z = t.depth[0] * px + depth_offset;
                    let k = row + x;
                    // Strict test: among equal depths the earlier (lower) triangle id stays.
                    if z < depth[k] && (-1.0..=1.0).contains(&z) {
                        depth[k] = z;
                        let p = [b[0] * t.inv_w[0], b[1] * t.inv_w[1], b[2] * t.inv_w[2]];
                        let inv = 1.0 / (p[0] + p[1] + p[2]);
                        pixels[k] = [p[0] * inv, p[1] * inv, z, (id + 1) as f32];
                    }
                }
            }
        }
    });
}

/// Triangle index covering a rasterised pixel, if any.
#[inline]
pub fn triangle_at(pixel: &[f32; 4]) -> Option<u32> {
    (pixel[3] > 0.0).then(|| pixel[3] as u32 - 1)
}

/// Interpolates per-vertex attributes (`[N, A]` row-major) at every pixel of a raster:
/// the CPU forward of the `interpolate` operator. Empty pixels get zeros.
pub fn interpolate(attributes: &[f32], channels: usize, raster: &[[f32; 4]], faces: &[[u32; 3]]) -> Vec<f32> {
    let mut out = vec![0.0f32; raster.len() * channels];
    out.par_chunks_mut(channels).zip(raster.par_iter()).for_each(|(value, pixel)| {
        if let Some(tri) = triangle_at(pixel) {
            let f = faces[tri as usize];
            let b = [pixel[0], pixel[1], 1.0 - pixel[0] - pixel[1]];
            for (corner, &w) in f.iter().zip(&b) {
                let a = &attributes[*corner as usize * channels..][..channels];
                for (o, x) in value.iter_mut().zip(a) {
                    *o += w * x;
                }
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(points: &[[f32; 3]]) -> Vec<[f32; 4]> {
        // Pixel coordinates with depth z in [-1, 1], w = 1 (orthographic).
        points.iter().map(|p| [p[0], p[1], p[2], 1.0]).collect()
    }

    #[test]
    fn nearer_triangle_wins_and_barycentrics_reproduce_position() {
        let c = clip(&[
            [1.0, 1.0, 0.5],
            [15.0, 1.0, 0.5],
            [1.0, 15.0, 0.5],
            [0.0, 0.0, -0.5],
            [16.0, 0.0, -0.5],
            [0.0, 8.0, -0.5],
        ]);
        let faces = [[0, 1, 2], [3, 4, 5]];
        let r = rasterize(&c, &faces, 16, 16);
        // Pixel (4, 2) is covered by both; triangle 1 is nearer.
        assert_eq!(triangle_at(&r[2 * 16 + 4]), Some(1));
        // Pixel (3, 12) only by triangle 0.
        let p = r[12 * 16 + 3];
        assert_eq!(triangle_at(&p), Some(0));
        let xy: Vec<f32> = c.iter().flat_map(|v| [v[0], v[1]]).collect();
        let at = interpolate(&xy, 2, &r, &faces);
        assert!((at[(12 * 16 + 3) * 2] - 3.5).abs() < 1e-5 && (at[(12 * 16 + 3) * 2 + 1] - 12.5).abs() < 1e-5);
        assert_eq!(triangle_at(&r[15 * 16 + 15]), None);
    }

    #[test]
    fn perspective_correct_barycentrics() {
        // One triangle whose vertices have different w: the interpolated 1/w must be linear in
        // screen space and attributes must be linear in camera space.
        let cam = [[0.0f32, 0.0, 1.0], [4.0, 0.0, 4.0], [0.0, 4.0, 2.0]]; // (X, Y, Z), pixel = 8 X/Z
        let c: Vec<[f32; 4]> = cam.iter().map(|p| [8.0 * p[0], 8.0 * p[1], 0.0, p[2]]).collect();
        let r = rasterize(&c, &[[0, 1, 2]], 16, 16);
        let pixel = r[3 * 16 + 3];
        assert_eq!(triangle_at(&pixel), Some(0));
        let b = [pixel[0], pixel[1], 1.0 - pixel[0] - pixel[1]];
        let x: f32 = (0..3).map(|i| b[i] * cam[i][0]).sum();
        let y: f32 = (0..3).map(|i| b[i] * cam[i][1]).sum();
        let z: f32 = (0..3).map(|i| b[i] * cam[i][2]).sum();
        // The camera-space point must project back onto the pixel centre.
        assert!((8.0 * x / z - 3.5).abs() < 1e-4 && (8.0 * y / z - 3.5).abs() < 1e-4, "{x} {y} {z}");
    }

    #[test]
    fn views_match_single_view_calls() {
        let a = clip(&[[1.0, 1.0, 0.0], [30.0, 2.0, 0.0], [3.0, 29.0, 0.0]]);
        let b = clip(&[[5.0, 5.0, 0.0], [20.0, 7.0, 0.0], [9.0, 31.0, 0.0]]);
        let both: Vec<[f32; 4]> = a.iter().chain(&b).copied().collect();
        let r = rasterize_views(&both, 3, &[[0, 1, 2]], 32, 40);
        assert_eq!(&r[..32 * 40], &rasterize(&a, &[[0, 1, 2]], 32, 40)[..]);
        assert_eq!(&r[32 * 40..], &rasterize(&b, &[[0, 1, 2]], 32, 40)[..]);
    }
}
