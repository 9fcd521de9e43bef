//! Per-vertex attributes carried from one mesh to points near its surface: the closest
//! surface point's barycentric blend of its triangle's rows. Used to move skinning weights
//! between resolutions and from a capture's template to the prepared (welded, decimated) one.

use glam::Vec3;

use crate::closest_point::SurfaceQuery;
use crate::mesh::TriMesh;
use crate::raycast::RaycastError;

/// Barycentric coordinates of `p` (on or near the triangle) with respect to `(a, b, c)`.
pub fn barycentric(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11, d20, d21) = (v0.dot(v0), v0.dot(v1), v1.dot(v1), v2.dot(v0), v2.dot(v1));
    let denom = d00 * d11 - d01 * d01;
    if denom.abs() < 1e-20 {
        return [1.0, 0.0, 0.0];
    }
    let v = (d11 * d20 - d01 * d21) / denom;
    let w = (d00 * d21 - d01 * d20) / denom;
    [1.0 - v - w, v, w]
}

/// Skinning weights `[M, J]` at `points`, interpolated from `weights` `[N, J]` on `source`'s
/// surface; negative blends are clamped and every row renormalised to sum to one.
pub fn transfer_weights(
    source: &TriMesh,
    weights: &[f32],
    joints: usize,
    points: &[Vec3],
) -> Result<Vec<f32>, RaycastError> {
    assert_eq!(weights.len(), source.vertex_count() * joints, "weights must be [N, J]");
    let query = SurfaceQuery::new(source)?;
    let mut out = Vec::with_capacity(points.len() * joints);
    for &p in points {
        let hit = query.closest(p);
        let face = source.faces[hit.triangle as usize];
        let [a, b, c] = face.map(|i| source.positions[i as usize]);
        let bary = barycentric(hit.point, a, b, c);
        let row: Vec<f32> = (0..joints)
            .map(|k| face.iter().zip(bary).map(|(&i, w)| w * weights[i as usize * joints + k]).sum::<f32>().max(0.0))
            .collect();
        let sum: f32 = row.iter().sum();
        out.extend(row.iter().map(|w| w / sum.max(1e-12)));
    }
    Ok(out)
}
