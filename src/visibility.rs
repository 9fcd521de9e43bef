//! Which vertices each camera sees: inside the image, facing the camera, and not occluded
//! by the mesh (Embree segment tests from the vertex to the camera centre).

use glam::Vec3;
use rayon::prelude::*;

use crate::camera::Camera;
use crate::raycast::RayScene;

/// `[C][N]` visibility of `positions` (with unit `normals`) from every camera. `scene` must
/// hold the same surface.
pub fn visibility_masks(positions: &[Vec3], normals: &[Vec3], scene: &RayScene, cameras: &[Camera]) -> Vec<Vec<bool>> {
    cameras
        .iter()
        .map(|camera| {
            let eye = camera.centre();
            let candidate: Vec<bool> = positions
                .par_iter()
                .zip(normals)
                .map(|(&p, &n)| {
                    let in_image = camera.project(p).is_some_and(|(px, _)| {
                        px.x >= 0.0 && px.y >= 0.0 && px.x < camera.width as f32 && px.y < camera.height as f32
                    });
                    in_image && n.dot(eye - p) > 0.0
                })
                .collect();
            let indices: Vec<usize> = (0..positions.len()).filter(|&v| candidate[v]).collect();
            let segments: Vec<(Vec3, Vec3)> = indices.iter().map(|&v| (positions[v], eye)).collect();
            let blocked = scene.segments_blocked(&segments);
            let mut visible = vec![false; positions.len()];
            for (&v, &b) in indices.iter().zip(&blocked) {
                visible[v] = !b;
            }
            visible
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::TriMesh;

    /// Möller-Trumbore: does the open segment (a, b) cross triangle (p0, p1, p2)?
    fn crosses(a: Vec3, b: Vec3, [p0, p1, p2]: [Vec3; 3], eps: f32) -> bool {
        let d = b - a;
        let (e1, e2) = (p1 - p0, p2 - p0);
        let h = d.cross(e2);
        let det = e1.dot(h);
        if det.abs() < 1e-12 {
            return false;
        }
        let s = a - p0;
        let u = s.dot(h) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        let t = e2.dot(q) / det;
        u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > eps && t < 1.0 - eps
    }

    #[test]
    fn agrees_with_brute_force_ray_tests() {
        // Two boxes, one partly hiding the other from some cameras.
        let mut mesh = TriMesh::default();
        for (offset, size) in [(Vec3::ZERO, 1.0f32), (Vec3::new(1.6, 0.3, 0.2), 0.6)] {
            let base = mesh.positions.len() as u32;
            for k in 0..8u32 {
                let corner = Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32);
                mesh.positions.push(offset + corner * size);
            }
            let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
            for q in quads {
                mesh.faces.push([base + q[0], base + q[1], base + q[2]]);
                mesh.faces.push([base + q[0], base + q[2], base + q[3]]);
            }
        }
        // Split box faces finer so that there are vertices in the open: jitter-free grid.
        let normals = mesh.vertex_normals_of(&mesh.positions);
        let scene = RayScene::new(&mesh).unwrap();
        let centre = Vec3::new(1.0, 0.5, 0.5);
        let cameras: Vec<Camera> = (0..12)
            .map(|i| {
                let a = i as f32 * std::f32::consts::TAU / 12.0;
                Camera::look_at("c", 64, 64, 60.0, centre + Vec3::new(a.cos(), a.sin(), 0.4) * 6.0, centre, Vec3::Z)
            })
            .collect();
        let masks = visibility_masks(&mesh.positions, &normals, &scene, &cameras);
        let eps = 1e-4;
        let mut visible_count = 0;
        for (c, camera) in cameras.iter().enumerate() {
            let eye = camera.centre();
            for (v, &p) in mesh.positions.iter().enumerate() {
                let front = normals[v].dot(eye - p) > 0.0;
                let occluded = (0..mesh.faces.len()).any(|f| crosses(p, eye, mesh.triangle(f), eps));
                let expected = front && !occluded && camera.project(p).is_some();
                assert_eq!(masks[c][v], expected, "camera {c}, vertex {v}");
                visible_count += expected as usize;
            }
        }
        assert!(visible_count > 20 && visible_count < 12 * 16, "{visible_count}");
    }
}
