//! Exact Euclidean distance transforms of binary images (Felzenszwalb and Huttenlocher 2012,
//! "Distance Transforms of Sampled Functions"): separable lower envelopes of parabolas,
//! linear in the pixel count. Written here because no maintained crate provides the exact
//! transform on plain slices.

use rayon::prelude::*;

/// 1D squared distance transform of `f` (in place), using scratch buffers.
fn transform_1d(f: &mut [f32], v: &mut [usize], z: &mut [f32], d: &mut [f32]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    let parabola_cross = |f: &[f32], q: usize, p: usize| -> f32 {
        ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * q as f32 - 2.0 * p as f32)
    };
    for q in 1..n {
        if f[q] == f32::INFINITY {
            continue;
        }
        if f[v[k]] == f32::INFINITY {
            // The envelope so far has only infinite parabolas: replace it.
            v[k] = q;
            z[k] = f32::NEG_INFINITY;
            z[k + 1] = f32::INFINITY;
            continue;
        }
        let mut s = parabola_cross(f, q, v[k]);
        while s <= z[k] {
            if k == 0 {
                break;
            }
            k -= 1;
            s = parabola_cross(f, q, v[k]);
        }
        if s <= z[k] {
            // k == 0 and the new parabola dominates everywhere.
            v[0] = q;
            z[0] = f32::NEG_INFINITY;
            z[1] = f32::INFINITY;
            continue;
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let dq = q as f32 - v[k] as f32;
        *out = if f[v[k]] == f32::INFINITY { f32::INFINITY } else { dq * dq + f[v[k]] };
    }
    f.copy_from_slice(&d[..n]);
}

/// Euclidean distance, in pixels, from every pixel centre to the nearest pixel where
/// `target` is true (0 on target pixels). Images without any target pixel get the image
/// diagonal everywhere, so that the result stays finite.
pub fn distance_to(target: &[bool], width: usize, height: usize) -> Vec<f32> {
    assert_eq!(target.len(), width * height);
    if !target.iter().any(|&t| t) {
        return vec![((width * width + height * height) as f32).sqrt(); width * height];
    }
    let mut grid: Vec<f32> = target.iter().map(|&t| if t { 0.0 } else { f32::INFINITY }).collect();
    let scratch = |n: usize| (vec![0usize; n], vec![0f32; n + 1], vec![0f32; n]);
    grid.par_chunks_mut(width).for_each(|row| {
        let (mut v, mut z, mut d) = scratch(width);
        transform_1d(row, &mut v, &mut z, &mut d);
    });
    let columns: Vec<Vec<f32>> = (0..width)
        .into_par_iter()
        .map(|x| {
            let mut column: Vec<f32> = (0..height).map(|y| grid[y * width + x]).collect();
            let (mut v, mut z, mut d) = scratch(height);
            transform_1d(&mut column, &mut v, &mut z, &mut d);
            column
        })
        .collect();
    let mut out = vec![0.0; width * height];
    for (x, column) in columns.iter().enumerate() {
        for (y, d2) in column.iter().enumerate() {
            out[y * width + x] = d2.sqrt();
        }
    }
    out
}

/// Euclidean distance, in voxels, from every voxel centre of a `[nx, ny, nz]` grid (x fastest)
/// to the nearest voxel where `target` is true: the same separable transform run along each
/// of the three axes. A grid without any target voxel gets its diagonal everywhere.
pub fn distance_to_3d(target: &[bool], dims: [usize; 3]) -> Vec<f32> {
    let [nx, ny, nz] = dims;
    assert_eq!(target.len(), nx * ny * nz);
    if !target.iter().any(|&t| t) {
        return vec![((nx * nx + ny * ny + nz * nz) as f32).sqrt(); target.len()];
    }
    let mut grid: Vec<f32> = target.iter().map(|&t| if t { 0.0 } else { f32::INFINITY }).collect();
    let scratch = |n: usize| (vec![0usize; n], vec![0f32; n + 1], vec![0f32; n]);
    // x: contiguous rows.
    grid.par_chunks_mut(nx).for_each(|row| {
        let (mut v, mut z, mut d) = scratch(nx);
        transform_1d(row, &mut v, &mut z, &mut d);
    });
    // y, then z: gather each line, transform it, scatter it back (per z-slab for y).
    grid.par_chunks_mut(nx * ny).for_each(|slab| {
        let (mut v, mut z, mut d) = scratch(ny);
        let mut line = vec![0f32; ny];
        for x in 0..nx {
            for (y, value) in line.iter_mut().enumerate() {
                *value = slab[y * nx + x];
            }
            transform_1d(&mut line, &mut v, &mut z, &mut d);
            for (y, value) in line.iter().enumerate() {
                slab[y * nx + x] = *value;
            }
        }
    });
    let columns: Vec<Vec<f32>> = (0..nx * ny)
        .into_par_iter()
        .map(|xy| {
            let mut line: Vec<f32> = (0..nz).map(|z| grid[z * nx * ny + xy]).collect();
            let (mut v, mut zs, mut d) = scratch(nz);
            transform_1d(&mut line, &mut v, &mut zs, &mut d);
            line
        })
        .collect();
    for (xy, line) in columns.iter().enumerate() {
        for (z, d2) in line.iter().enumerate() {
            grid[z * nx * ny + xy] = d2.sqrt();
        }
    }
    grid
}

/// The two transforms of a silhouette used by the silhouette loss: distance to the nearest
/// foreground pixel (zero inside) and distance to the nearest background pixel (zero outside).
pub struct SilhouetteDistances {
    pub width: usize,
    pub height: usize,
    pub outside: Vec<f32>,
    pub inside: Vec<f32>,
}

impl SilhouetteDistances {
    pub fn new(mask: &[bool], width: usize, height: usize) -> SilhouetteDistances {
        let background: Vec<bool> = mask.iter().map(|&m| !m).collect();
        SilhouetteDistances {
            width,
            height,
            outside: distance_to(mask, width, height),
            inside: distance_to(&background, width, height),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(target: &[bool], width: usize, height: usize) -> Vec<f32> {
        (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                (0..width * height)
                    .filter(|&j| target[j])
                    .map(|j| (((j % width) as f32 - x).powi(2) + ((j / width) as f32 - y).powi(2)).sqrt())
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    #[test]
    fn distance_3d_matches_brute_force() {
        let dims = [7usize, 5, 6];
        let n = dims[0] * dims[1] * dims[2];
        let target: Vec<bool> = (0..n).map(|i| (i * 2654435761usize).is_multiple_of(23)).collect();
        let d = distance_to_3d(&target, dims);
        let coord = |i: usize| {
            let x = i % dims[0];
            let y = (i / dims[0]) % dims[1];
            let z = i / (dims[0] * dims[1]);
            (x as f32, y as f32, z as f32)
        };
        for i in 0..n {
            let (x, y, z) = coord(i);
            let brute = (0..n)
                .filter(|&j| target[j])
                .map(|j| {
                    let (a, b, c) = coord(j);
                    ((a - x).powi(2) + (b - y).powi(2) + (c - z).powi(2)).sqrt()
                })
                .fold(f32::INFINITY, f32::min);
            assert!((d[i] - brute).abs() < 1e-4, "voxel {i}: {} vs {brute}", d[i]);
        }
    }

    #[test]
    fn matches_brute_force_on_random_masks() {
        let (w, h) = (23, 17);
        let mut state = 12345u32;
        for density in [2u32, 10, 50] {
            let target: Vec<bool> = (0..w * h)
                .map(|_| {
                    state = state.wrapping_mul(1664525).wrapping_add(1013904223);
                    (state >> 16) % 100 < density
                })
                .collect();
            let fast = distance_to(&target, w, h);
            let slow = brute_force(&target, w, h);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).abs() < 1e-4, "{a} vs {b} at density {density}");
            }
        }
    }

    #[test]
    fn empty_target_gives_the_diagonal() {
        let d = distance_to(&[false; 12], 4, 3);
        assert!(d.iter().all(|&x| (x - 5.0).abs() < 1e-6));
    }
}
