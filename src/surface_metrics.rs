//! Surface distances between a posed mesh and a ground-truth surface (Sec. 4): both surfaces
//! are sampled uniformly by area at a fixed density, and every sample's exact distance to
//! the other surface comes from an Embree point query.
//!
//! `M2S` = mean distance from the posed mesh's samples to the ground truth, `S2M` the
//! reverse, `Chamfer = M2S + S2M`; the Hausdorff terms are the maxima. All in cm.

use crate::TriMesh;
use crate::closest_point::SurfaceQuery;
use crate::raycast::RaycastError;
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Samples per square metre of surface (2 per cm^2): about 3 000 on CesiumMan.
pub const SAMPLES_PER_SQUARE_METRE: f32 = 20_000.0;

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SurfaceMetrics {
    pub chamfer: f64,
    pub m2s: f64,
    pub s2m: f64,
    pub hausdorff_m2s: f64,
    pub hausdorff_s2m: f64,
}

impl SurfaceMetrics {
    pub fn mean(all: &[SurfaceMetrics]) -> SurfaceMetrics {
        let n = all.len().max(1) as f64;
        let sum = |f: fn(&SurfaceMetrics) -> f64| all.iter().map(f).sum::<f64>() / n;
        SurfaceMetrics {
            chamfer: sum(|m| m.chamfer),
            m2s: sum(|m| m.m2s),
            s2m: sum(|m| m.s2m),
            hausdorff_m2s: sum(|m| m.hausdorff_m2s),
            hausdorff_s2m: sum(|m| m.hausdorff_s2m),
        }
    }
}

/// Points uniformly distributed over the surface by area: `ceil(area * density)` of them,
/// at least one per mesh, from a generator seeded by `seed` (repeatable).
pub fn sample_surface(mesh: &TriMesh, density: f32, seed: u64) -> Vec<Vec3> {
    let areas = mesh.face_areas();
    let total: f64 = areas.iter().map(|&a| a as f64).sum();
    let count = ((total * density as f64).ceil() as usize).max(1);
    let mut cumulative = Vec::with_capacity(areas.len());
    let mut running = 0.0f64;
    for &a in &areas {
        running += a as f64;
        cumulative.push(running);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let target = rng.random::<f64>() * total;
            let face = cumulative.partition_point(|&c| c < target).min(areas.len() - 1);
            let [a, b, c] = mesh.triangle(face);
            let (mut u, mut v) = (rng.random::<f32>(), rng.random::<f32>());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            a + (b - a) * u + (c - a) * v
        })
        .collect()
}

/// Mean and maximum of distances, in cm.
fn mean_max(distances: &[f32]) -> (f64, f64) {
    let mean = distances.iter().map(|&d| d as f64).sum::<f64>() / distances.len().max(1) as f64;
    let max = distances.iter().copied().fold(0.0f32, f32::max) as f64;
    (100.0 * mean, 100.0 * max)
}

/// The metrics of one posed mesh against one ground-truth mesh; `gt_query` and `gt_samples`
/// can be shared by every method evaluated on that frame.
pub fn compare(
    posed: &TriMesh,
    posed_samples: &[Vec3],
    gt_query: &SurfaceQuery,
    gt_samples: &[Vec3],
) -> Result<SurfaceMetrics, RaycastError> {
    let posed_query = SurfaceQuery::new(posed)?;
    let (m2s, hausdorff_m2s) = mean_max(&gt_query.distances(posed_samples));
    let (s2m, hausdorff_s2m) = mean_max(&posed_query.distances(gt_samples));
    Ok(SurfaceMetrics { chamfer: m2s + s2m, m2s, s2m, hausdorff_m2s, hausdorff_s2m })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(size: f32, offset: Vec3) -> TriMesh {
        let p: Vec<Vec3> = (0..8)
            .map(|i| offset + size * Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
            .collect();
        let faces = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        TriMesh::new(p, faces)
    }

    #[test]
    fn samples_cover_the_surface_uniformly() {
        let mesh = cube(1.0, Vec3::ZERO);
        let samples = sample_surface(&mesh, 2000.0, 3);
        assert_eq!(samples.len(), 12000);
        // Each face of the cube gets about a sixth.
        let bottom = samples.iter().filter(|p| p.z.abs() < 1e-6).count();
        assert!((bottom as f32 / 12000.0 - 1.0 / 6.0).abs() < 0.02, "{bottom}");
    }

    #[test]
    fn nested_cubes_are_half_a_unit_apart() {
        // A 2 m cube around a 1 m cube, centred: every point of either is 0.5 m from the other
        // surface at least, and M2S from the inner cube is exactly 0.5 m.
        let inner = cube(1.0, Vec3::splat(0.5));
        let outer = cube(2.0, Vec3::ZERO);
        let outer_query = SurfaceQuery::new(&outer).unwrap();
        let m = compare(&inner, &sample_surface(&inner, 5000.0, 1), &outer_query, &sample_surface(&outer, 5000.0, 2))
            .unwrap();
        assert!((m.m2s - 50.0).abs() < 1e-3, "{m:?}");
        assert!(m.s2m > 50.0 && m.hausdorff_s2m <= 100.0 * (0.75f64).sqrt() + 1e-3, "{m:?}");
        assert!((m.chamfer - m.m2s - m.s2m).abs() < 1e-9);
    }
}
