//! Calibrated pinhole cameras in the OpenCV convention of the capture format:
//! `x_cam = R x_world + t`, `pixel = K x_cam / z` (after lens distortion), x right, y down,
//! z forward, pixel (0, 0) covering [0, 1) x [0, 1) so its centre is at (0.5, 0.5).

use glam::{Mat3, Vec2, Vec3};

/// Intrinsics, extrinsics and OpenCV distortion `[k1, k2, p1, p2, k3]` of one camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    /// `K[0][1]`; zero for nearly every real camera.
    pub skew: f32,
    /// World-to-camera rotation.
    pub rotation: Mat3,
    /// World-to-camera translation.
    pub translation: Vec3,
    pub distortion: [f32; 5],
}

impl Camera {
    /// The camera with its images resized to `width` x `height`: focal lengths, skew and
    /// principal point scale with the image, as pixel (0, 0) covers [0, 1) x [0, 1) in both.
    pub fn rescaled(&self, width: u32, height: u32) -> Camera {
        let sx = width as f32 / self.width as f32;
        let sy = height as f32 / self.height as f32;
        Camera {
            width,
            height,
            fx: self.fx * sx,
            skew: self.skew * sx,
            cx: self.cx * sx,
            fy: self.fy * sy,
            cy: self.cy * sy,
            ..self.clone()
        }
    }

    /// A camera at `eye` looking at `target`, with `up` pointing up in the image.
    pub fn look_at(name: &str, width: u32, height: u32, focal: f32, eye: Vec3, target: Vec3, up: Vec3) -> Camera {
        let forward = (target - eye).normalize();
        let right = forward.cross(up).normalize();
        let down = forward.cross(right);
        // Rows of R are the camera axes in world coordinates.
        let rotation = Mat3::from_cols(right, down, forward).transpose();
        Camera {
            name: name.to_string(),
            width,
            height,
            fx: focal,
            fy: focal,
            cx: width as f32 / 2.0,
            cy: height as f32 / 2.0,
            skew: 0.0,
            rotation,
            translation: -(rotation * eye),
            distortion: [0.0; 5],
        }
    }

    pub fn has_distortion(&self) -> bool {
        self.distortion.iter().any(|&k| k != 0.0)
    }

    /// Camera centre in world coordinates.
    pub fn centre(&self) -> Vec3 {
        -(self.rotation.transpose() * self.translation)
    }

    pub fn world_to_camera(&self, x: Vec3) -> Vec3 {
        self.rotation * x + self.translation
    }

    pub fn camera_to_world(&self, x: Vec3) -> Vec3 {
        self.rotation.transpose() * (x - self.translation)
    }

    /// OpenCV's distortion of normalised image coordinates.
    pub fn distort(&self, p: Vec2) -> Vec2 {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = p.length_squared();
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        Vec2::new(
            p.x * radial + 2.0 * p1 * p.x * p.y + p2 * (r2 + 2.0 * p.x * p.x),
            p.y * radial + p1 * (r2 + 2.0 * p.y * p.y) + 2.0 * p2 * p.x * p.y,
        )
    }

    /// Inverse of [`Camera::distort`] by fixed-point iteration (as OpenCV's undistortPoints).
    pub fn undistort(&self, distorted: Vec2) -> Vec2 {
        if !self.has_distortion() {
            return distorted;
        }
        let mut p = distorted;
        for _ in 0..20 {
            let error = self.distort(p) - distorted;
            p -= error;
            if error.length_squared() < 1e-14 {
                break;
            }
        }
        p
    }

    fn normalised_to_pixel(&self, p: Vec2) -> Vec2 {
        Vec2::new(self.fx * p.x + self.skew * p.y + self.cx, self.fy * p.y + self.cy)
    }

    fn pixel_to_normalised(&self, pixel: Vec2) -> Vec2 {
        let y = (pixel.y - self.cy) / self.fy;
        Vec2::new((pixel.x - self.cx - self.skew * y) / self.fx, y)
    }

    /// Pixel coordinates and camera depth of a world point, or `None` behind the camera.
    pub fn project(&self, x: Vec3) -> Option<(Vec2, f32)> {
        let c = self.world_to_camera(x);
        if c.z <= 0.0 {
            return None;
        }
        let p = self.distort(Vec2::new(c.x / c.z, c.y / c.z));
        Some((self.normalised_to_pixel(p), c.z))
    }

    /// The world point seen at `pixel` at camera depth `depth`.
    pub fn unproject(&self, pixel: Vec2, depth: f32) -> Vec3 {
        let p = self.undistort(self.pixel_to_normalised(pixel));
        self.camera_to_world(Vec3::new(p.x * depth, p.y * depth, depth))
    }

    /// Origin and unit direction (world) of the ray through `pixel`.
    pub fn pixel_ray(&self, pixel: Vec2) -> (Vec3, Vec3) {
        let p = self.undistort(self.pixel_to_normalised(pixel));
        let direction = self.rotation.transpose() * Vec3::new(p.x, p.y, 1.0);
        (self.centre(), direction.normalize())
    }

    /// Homogeneous clip coordinates for the rasteriser: `x / w, y / w` are distorted pixel
    /// coordinates and `z / w` maps camera depth `near..far` to `-1..1` as OpenGL does, so
    /// that depth interpolates linearly in screen space.
    pub fn clip(&self, x: Vec3, near: f32, far: f32) -> [f32; 4] {
        let c = self.world_to_camera(x);
        let w = c.z;
        let pixel =
            if w > 0.0 { self.normalised_to_pixel(self.distort(Vec2::new(c.x / w, c.y / w))) } else { Vec2::ZERO };
        let z = (w * (far + near) - 2.0 * far * near) / (far - near);
        [pixel.x * w, pixel.y * w, z, w]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        let mut cam =
            Camera::look_at("c", 320, 240, 300.0, Vec3::new(2.0, -3.0, 1.5), Vec3::new(0.0, 0.0, 1.0), Vec3::Z);
        cam.distortion = [-0.12, 0.03, 0.001, -0.002, 0.004];
        cam.skew = 0.5;
        cam
    }

    #[test]
    fn project_unproject_round_trip() {
        let cam = camera();
        let x = Vec3::new(0.3, 0.2, 1.2);
        let (pixel, depth) = cam.project(x).unwrap();
        let back = cam.unproject(pixel, depth);
        assert!((back - x).length() < 1e-5, "{back} vs {x}");
    }

    #[test]
    fn pixel_ray_passes_through_point() {
        let cam = camera();
        let x = Vec3::new(-0.2, 0.1, 0.8);
        let (pixel, _) = cam.project(x).unwrap();
        let (o, d) = cam.pixel_ray(pixel);
        let off = (x - o) - d * (x - o).dot(d);
        assert!(off.length() < 1e-5);
    }

    #[test]
    fn look_at_puts_target_at_principal_point_and_up_is_image_up() {
        let cam = Camera::look_at("c", 100, 80, 90.0, Vec3::new(0.0, -4.0, 1.0), Vec3::new(0.0, 0.0, 1.0), Vec3::Z);
        let (p, d) = cam.project(Vec3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((p - Vec2::new(50.0, 40.0)).length() < 1e-4 && (d - 4.0).abs() < 1e-5);
        let (above, _) = cam.project(Vec3::new(0.0, 0.0, 1.5)).unwrap();
        assert!(above.y < 40.0, "higher points must appear higher in the image (smaller y)");
        assert!(cam.rotation.determinant() > 0.99);
    }

    #[test]
    fn clip_depth_is_monotonic() {
        let cam = camera();
        let a = cam.clip(Vec3::new(0.0, 0.0, 1.0), 0.1, 10.0);
        let b = cam.clip(Vec3::new(-0.5, 0.5, 1.0), 0.1, 10.0);
        let da = cam.project(Vec3::new(0.0, 0.0, 1.0)).unwrap().1;
        let db = cam.project(Vec3::new(-0.5, 0.5, 1.0)).unwrap().1;
        assert_eq!(a[2] / a[3] < b[2] / b[3], da < db);
    }
}
