//! Camera rigs for synthetic captures: two rings around the subject.

use glam::Vec3;
use vinecs::Camera;

/// Field of view (full angle) of the generated cameras.
const FIELD_OF_VIEW_DEGREES: f32 = 40.0;

/// `views` cameras on two rings around a subject whose motion stays inside the sphere
/// (`centre`, `radius`): the first ring at chest height looking slightly down, the second
/// higher and steeper, its azimuths offset by half a step so that every view is distinct.
pub fn two_rings(views: usize, resolution: u32, centre: Vec3, radius: f32, up: Vec3) -> Vec<Camera> {
    let up = up.normalize();
    let half_fov = (FIELD_OF_VIEW_DEGREES.to_radians()) / 2.0;
    let focal = resolution as f32 / 2.0 / half_fov.tan();
    // Fit the bounding sphere inside the field of view with a 10% margin.
    let distance = 1.1 * radius / half_fov.sin();
    let reference = if up.dot(Vec3::X).abs() < 0.9 { Vec3::X } else { Vec3::Y };
    let side = up.cross(reference).normalize();
    let front = side.cross(up);
    let first_ring = views.div_ceil(2);
    (0..views)
        .map(|i| {
            let (ring, index, count) =
                if i < first_ring { (0, i, first_ring) } else { (1, i - first_ring, views - first_ring) };
            let elevation: f32 = if ring == 0 { 10f32.to_radians() } else { 35f32.to_radians() };
            let azimuth = std::f32::consts::TAU * (index as f32 + 0.5 * ring as f32) / count as f32;
            let horizontal = front * azimuth.cos() + side * azimuth.sin();
            let eye = centre + distance * (horizontal * elevation.cos() + up * elevation.sin());
            Camera::look_at(&format!("cam{i:02}"), resolution, resolution, focal, eye, centre, up)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_camera_sees_the_whole_sphere() {
        let centre = Vec3::new(0.1, -0.2, 0.9);
        let cameras = two_rings(8, 256, centre, 1.0, Vec3::Z);
        assert_eq!(cameras.len(), 8);
        for cam in &cameras {
            for d in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
                let (p, _) = cam.project(centre + d).unwrap();
                assert!(p.x > 0.0 && p.y > 0.0 && p.x < 256.0 && p.y < 256.0, "{} misses {d}: {p}", cam.name);
            }
        }
        let names: std::collections::BTreeSet<_> = cameras.iter().map(|c| c.name.clone()).collect();
        assert_eq!(names.len(), 8);
    }
}
