//! The CubeCL kernel of `interpolate`'s forward for burn's cubecl backend (wgpu here): one
//! unit per pixel solves its triangle's 2D homogeneous barycentrics `b = M^-1 p / (1^T M^-1 p)`
//! from the clip coordinates, as the host forward does, and blends the corners' attributes.
//! The backward on this backend is the host one of [`super::interpolate`].

use burn_cubecl::CubeBackend;
use burn_cubecl::cubecl;
use burn_cubecl::cubecl::prelude::*;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::full_client;
use burn_cubecl::tensor::CubeTensor;

use std::sync::Arc;

use super::host::Topology;
use super::interpolate::{InterpolateBackend, Layout};

#[cube(launch)]
fn interpolate_kernel(
    attributes: &Tensor<f32>,
    clip: &Tensor<f32>,
    raster: &Tensor<f32>,
    faces: &Tensor<u32>,
    output: &mut Tensor<f32>,
    vertex_count: u32,
    channels: u32,
    width: u32,
    pixels_per_view: u32,
    shared: u32,
) {
    let index = ABSOLUTE_POS;
    if index >= raster.len() / 4 {
        terminate!();
    }
    let id = raster[index * 4 + 3];
    if id <= f32::new(0.0) {
        terminate!();
    }
    let face = u32::cast_from(id) as usize - 1;
    let view = index / pixels_per_view as usize;
    let pixel = index % pixels_per_view as usize;
    let px = f32::cast_from((pixel % width as usize) as u32) + f32::new(0.5);
    let py = f32::cast_from((pixel / width as usize) as u32) + f32::new(0.5);
    let n = vertex_count as usize;
    let base = view * n * 4;
    let i0 = faces[face * 3] as usize;
    let i1 = faces[face * 3 + 1] as usize;
    let i2 = faces[face * 3 + 2] as usize;
    // M = [(x_i, y_i, w_i)] as columns.
    let m00 = clip[base + i0 * 4];
    let m01 = clip[base + i1 * 4];
    let m02 = clip[base + i2 * 4];
    let m10 = clip[base + i0 * 4 + 1];
    let m11 = clip[base + i1 * 4 + 1];
    let m12 = clip[base + i2 * 4 + 1];
    let m20 = clip[base + i0 * 4 + 3];
    let m21 = clip[base + i1 * 4 + 3];
    let m22 = clip[base + i2 * 4 + 3];
    // q = adj(M) p (the determinant cancels in the normalisation).
    let q0 = (m11 * m22 - m12 * m21) * px - (m01 * m22 - m02 * m21) * py + (m01 * m12 - m02 * m11);
    let q1 = -(m10 * m22 - m12 * m20) * px + (m00 * m22 - m02 * m20) * py - (m00 * m12 - m02 * m10);
    let q2 = (m10 * m21 - m11 * m20) * px - (m00 * m21 - m01 * m20) * py + (m00 * m11 - m01 * m10);
    let s = q0 + q1 + q2;
    if s == f32::new(0.0) {
        terminate!();
    }
    let b0 = q0 / s;
    let b1 = q1 / s;
    let b2 = q2 / s;
    let a = channels as usize;
    // shared is 0 or 1: shared attributes start at 0 for every view.
    let attribute_base = view * n * a * (1 - shared as usize);
    for c in 0..a {
        output[index * a + c] = b0 * attributes[attribute_base + i0 * a + c]
            + b1 * attributes[attribute_base + i1 * a + c]
            + b2 * attributes[attribute_base + i2 * a + c];
    }
}

const UNITS_PER_CUBE: u32 = 256;

impl InterpolateBackend for CubeBackend {
    fn interpolate(
        attributes: CubeTensor,
        clip: CubeTensor,
        raster: CubeTensor,
        topology: Arc<Topology>,
    ) -> CubeTensor {
        use burn::backend::TensorMetadata;
        let l = Layout::of(&attributes.shape().to_vec(), &clip.shape().to_vec(), &raster.shape().to_vec());
        for t in [&attributes, &clip, &raster] {
            assert_eq!(t.dtype, burn::tensor::DType::F32, "interpolate: the kernel works on f32 tensors");
        }
        let (attributes, clip, raster) = (into_contiguous(attributes), into_contiguous(clip), into_contiguous(raster));
        let (client, device) = (clip.client.clone(), clip.device.clone());
        let face_values: Vec<u32> = topology.faces.iter().flatten().copied().collect();
        let faces = <CubeBackend as burn::backend::ops::IntTensorOps<CubeBackend>>::int_from_data(
            burn::tensor::TensorData::new(face_values, [topology.faces.len(), 3]),
            &device,
        );
        let output = full_client::<f32>(
            client.clone(),
            burn::tensor::Shape::new([l.views, l.height, l.width, l.channels]),
            device,
            0.0,
        );
        let units = (l.views * l.height * l.width) as u32;
        interpolate_kernel::launch(
            &client,
            CubeCount::Static(units.div_ceil(UNITS_PER_CUBE).max(1), 1, 1),
            CubeDim::new_1d(UNITS_PER_CUBE),
            attributes.into_tensor_arg(),
            clip.into_tensor_arg(),
            raster.into_tensor_arg(),
            faces.into_tensor_arg(),
            output.clone().into_tensor_arg(),
            l.vertices as u32,
            l.channels as u32,
            l.width as u32,
            (l.height * l.width) as u32,
            l.shared as u32,
        );
        output
    }
}
