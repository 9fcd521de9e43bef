//! Differentiable projection of posed vertices into the clip coordinates of calibrated
//! cameras, as burn tensor ops (so every backend differentiates it): the OpenCV model of
//! `vinecs::Camera` (rotation, translation, radial and tangential distortion, skew), with
//! `x / w, y / w` in pixels and `z / w` the OpenGL depth of `Camera::clip`.

use burn::tensor::{Device, Tensor, TensorData};
use vinecs::Camera;

/// Camera parameters as tensors, `C` cameras.
#[derive(Clone, Debug)]
pub struct CameraTensors {
    /// `R^T`, `[C, 3, 3]`, so that `x_cam = x R^T + t`.
    rotation_t: Tensor<3>,
    translation: Tensor<3>,
    /// `[C, 1, 1]` each.
    intrinsics: [Tensor<3>; 5],
    distortion: [Tensor<3>; 5],
    pub near: f32,
    pub far: f32,
    pub count: usize,
}

impl CameraTensors {
    pub fn new(cameras: &[&Camera], near: f32, far: f32, device: &Device) -> CameraTensors {
        let c = cameras.len();
        let rotation_t: Vec<f32> = cameras.iter().flat_map(|cam| cam.rotation.to_cols_array()).collect();
        let translation: Vec<f32> = cameras.iter().flat_map(|cam| cam.translation.to_array()).collect();
        let column = |f: &dyn Fn(&Camera) -> f32| {
            Tensor::<3>::from_data(
                TensorData::new(cameras.iter().map(|cam| f(cam)).collect::<Vec<f32>>(), [c, 1, 1]),
                device,
            )
        };
        CameraTensors {
            // glam is column-major, so the column array of R is the row array of R^T.
            rotation_t: Tensor::from_data(TensorData::new(rotation_t, [c, 3, 3]), device),
            translation: Tensor::from_data(TensorData::new(translation, [c, 1, 3]), device),
            intrinsics: [
                column(&|k| k.fx),
                column(&|k| k.fy),
                column(&|k| k.cx),
                column(&|k| k.cy),
                column(&|k| k.skew),
            ],
            distortion: std::array::from_fn(|i| column(&|k| k.distortion[i])),
            near,
            far,
            count: c,
        }
    }

    /// Clip coordinates `[B C, N, 4]` (pose-major) of posed vertices `[B, N, 3]`.
    pub fn clip(&self, vertices: Tensor<3>) -> Tensor<3> {
        let [b, n, _] = vertices.dims();
        let c = self.count;
        let cam = vertices.reshape([b, 1, n, 3]).matmul(self.rotation_t.clone().reshape([1, c, 3, 3]))
            + self.translation.clone().reshape([1, c, 1, 3]);
        let cam = cam.reshape([b * c, n, 3]);
        let repeat = |t: &Tensor<3>| t.clone().reshape([1, c, 1]).repeat_dim(0, b).reshape([b * c, 1, 1]);
        let w = cam.clone().narrow(2, 2, 1);
        let x = cam.clone().narrow(2, 0, 1) / w.clone();
        let y = cam.narrow(2, 1, 1) / w.clone();
        let [k1, k2, p1, p2, k3] = self.distortion.each_ref().map(repeat);
        let [fx, fy, cx, cy, skew] = self.intrinsics.each_ref().map(repeat);
        let r2 = x.clone() * x.clone() + y.clone() * y.clone();
        let radial = (k3 * r2.clone() + k2) * r2.clone() * r2.clone() + k1 * r2.clone() + 1.0;
        let xy = x.clone() * y.clone();
        let xd = x.clone() * radial.clone()
            + p1.clone() * xy.clone() * 2.0
            + p2.clone() * (r2.clone() + x.clone() * x * 2.0);
        let yd = y.clone() * radial + p1 * (r2 + y.clone() * y * 2.0) + p2 * xy * 2.0;
        let px = fx * xd + skew * yd.clone() + cx;
        let py = fy * yd + cy;
        let (near, far) = (self.near, self.far);
        let z = (w.clone() * (far + near) - 2.0 * far * near) / (far - near);
        Tensor::cat(vec![px * w.clone(), py * w.clone(), z, w], 2)
    }
}
