//! The CubeCL kernels of `rasterize` for burn's cubecl backend (wgpu here), in three passes
//! over one unit per (view, triangle), each walking the triangle's pixel box with the same
//! set-up as the CPU rasteriser (`vinecs::rasterizer`), so that both cover the same pixels:
//!
//! 1. depth: `atomicMin` of an order-preserving u32 key of `z / w` per pixel;
//! 2. ids: among the triangles whose key equals the pixel's, `atomicMin` of the id (the lowest
//!    id wins ties, as on the CPU);
//! 3. output: the winning triangle writes `[u, v, z / w, id + 1]` (no other unit writes the
//!    pixel, so no race).
//!
//! Only 32-bit integer atomics exist on this path, hence the key instead of a float minimum.

use burn_cubecl::CubeBackend;
use burn_cubecl::cubecl;
use burn_cubecl::cubecl::prelude::*;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::full_client;
use burn_cubecl::tensor::CubeTensor;

use std::sync::Arc;

use super::host::Topology;
use super::rasterize::RasterizeBackend;

/// An order-preserving map of f32 to u32 (negative values flipped entirely, non-negative
/// ones with the sign bit set), so that unsigned comparisons order depths like floats.
#[cube]
fn depth_key(z: f32) -> u32 {
    let bits = u32::reinterpret(z);
    let sign = u32::new(1) << u32::new(31);
    if z >= f32::new(0.0) { bits | sign } else { !bits }
}

#[cube(launch)]
fn raster_pass(
    clip: &Tensor<f32>,
    faces: &Tensor<u32>,
    depth: &mut Tensor<Atomic<u32>>,
    ids: &mut Tensor<Atomic<u32>>,
    output: &mut Tensor<f32>,
    vertex_count: u32,
    face_count: u32,
    width: u32,
    height: u32,
    #[comptime] pass: u32,
) {
    let index = ABSOLUTE_POS;
    let f_count = face_count as usize;
    let views = clip.len() / (vertex_count as usize * 4);
    if index >= views * f_count {
        terminate!();
    }
    let view = index / f_count;
    let face = index % f_count;
    let base = view * vertex_count as usize * 4;
    let i0 = faces[face * 3] as usize;
    let i1 = faces[face * 3 + 1] as usize;
    let i2 = faces[face * 3 + 2] as usize;
    let w0 = clip[base + i0 * 4 + 3];
    let w1 = clip[base + i1 * 4 + 3];
    let w2 = clip[base + i2 * 4 + 3];
    if !(w0 > f32::new(0.0) && w1 > f32::new(0.0) && w2 > f32::new(0.0)) {
        terminate!();
    }
    let s0x = clip[base + i0 * 4] / w0;
    let s0y = clip[base + i0 * 4 + 1] / w0;
    let s1x = clip[base + i1 * 4] / w1;
    let s1y = clip[base + i1 * 4 + 1] / w1;
    let s2x = clip[base + i2 * 4] / w2;
    let s2y = clip[base + i2 * 4 + 1] / w2;
    let area = (s1x - s0x) * (s2y - s0y) - (s1y - s0y) * (s2x - s0x);
    if area == f32::new(0.0) {
        terminate!();
    }
    let inv = f32::new(1.0) / area;
    // Corners relative to the first, as on the CPU.
    let l1x = s1x - s0x;
    let l1y = s1y - s0y;
    let l2x = s2x - s0x;
    let l2y = s2y - s0y;
    // plane(a, b) = [-(b.y - a.y) inv, (b.x - a.x) inv, ((b.y - a.y) a.x - (b.x - a.x) a.y) inv]
    // corner 0: plane(l1, l2); corner 1: plane(l2, l0); corner 2: plane(l0, l1), l0 = 0.
    let a0 = -(l2y - l1y) * inv;
    let b0 = (l2x - l1x) * inv;
    let c0 = ((l2y - l1y) * l1x - (l2x - l1x) * l1y) * inv;
    let a1 = -(f32::new(0.0) - l2y) * inv;
    let b1 = (f32::new(0.0) - l2x) * inv;
    let c1 = ((f32::new(0.0) - l2y) * l2x - (f32::new(0.0) - l2x) * l2y) * inv;
    let a2 = -(l1y - f32::new(0.0)) * inv;
    let b2 = (l1x - f32::new(0.0)) * inv;
    let c2 = ((l1y - f32::new(0.0)) * f32::new(0.0) - (l1x - f32::new(0.0)) * f32::new(0.0)) * inv;
    let z0 = clip[base + i0 * 4 + 2] / w0;
    let z1 = clip[base + i1 * 4 + 2] / w1;
    let z2 = clip[base + i2 * 4 + 2] / w2;
    let da = a0 * z0 + a1 * z1 + a2 * z2;
    let db = b0 * z0 + b1 * z1 + b2 * z2;
    let dc = c0 * z0 + c1 * z1 + c2 * z2;
    // Pixel i is covered when its centre i + 0.5 lies inside; the box is clamped to the image.
    let lo_x = f32::min(f32::min(s0x, s1x), s2x);
    let hi_x = f32::max(f32::max(s0x, s1x), s2x);
    let lo_y = f32::min(f32::min(s0y, s1y), s2y);
    let hi_y = f32::max(f32::max(s0y, s1y), s2y);
    let first_x = f32::max(f32::ceil(lo_x - f32::new(0.5)), f32::new(0.0));
    let last_x = f32::min(f32::floor(hi_x - f32::new(0.5)), f32::cast_from(width) - f32::new(1.0));
    let first_y = f32::max(f32::ceil(lo_y - f32::new(0.5)), f32::new(0.0));
    let last_y = f32::min(f32::floor(hi_y - f32::new(0.5)), f32::cast_from(height) - f32::new(1.0));
    if first_x > last_x || first_y > last_y {
        terminate!();
    }
    let x0 = u32::cast_from(first_x);
    let x1 = u32::cast_from(last_x) + 1;
    let y0 = u32::cast_from(first_y);
    let y1 = u32::cast_from(last_y) + 1;
    let pixels = (width * height) as usize;
    for y in y0..y1 {
        let dy = f32::cast_from(y) + f32::new(0.5) - s0y;
        let o0 = b0 * dy + c0;
        let o1 = b1 * dy + c1;
        let o2 = b2 * dy + c2;
        let depth_offset = db * dy + dc;
        for x in x0..x1 {
            let px = f32::cast_from(x) + f32::new(0.5) - s0x;
            let e0 = a0 * px + o0;
            let e1 = a1 * px + o1;
            let e2 = a2 * px + o2;
            let z = da * px + depth_offset;
            if e0 >= f32::new(0.0)
                && e1 >= f32::new(0.0)
                && e2 >= f32::new(0.0)
                && z >= f32::new(-1.0)
                && z <= f32::new(1.0)
            {
                let k = view * pixels + (y * width + x) as usize;
                let key = depth_key(z);
                if pass == 0 {
                    depth[k].fetch_min(key);
                } else if pass == 1 {
                    if depth[k].load() == key {
                        ids[k].fetch_min(face as u32);
                    }
                } else if depth[k].load() == key && ids[k].load() == face as u32 {
                    let p0 = e0 / w0;
                    let p1 = e1 / w1;
                    let p2 = e2 / w2;
                    let norm = f32::new(1.0) / (p0 + p1 + p2);
                    output[k * 4] = p0 * norm;
                    output[k * 4 + 1] = p1 * norm;
                    output[k * 4 + 2] = z;
                    output[k * 4 + 3] = f32::cast_from(face as u32 + 1);
                }
            }
        }
    }
}

const UNITS_PER_CUBE: u32 = 64;

impl RasterizeBackend for CubeBackend {
    fn rasterize(clip: CubeTensor, topology: Arc<Topology>, height: usize, width: usize) -> CubeTensor {
        use burn::backend::TensorMetadata;
        let dims = clip.shape().to_vec();
        assert!(dims.len() == 3 && dims[2] == 4, "rasterize: clip must be [V, N, 4], got {dims:?}");
        assert_eq!(clip.dtype, burn::tensor::DType::F32, "rasterize: the kernel works on f32 tensors");
        let (views, vertices) = (dims[0], dims[1]);
        let clip = into_contiguous(clip);
        let (client, device) = (clip.client.clone(), clip.device.clone());
        let face_values: Vec<u32> = topology.faces.iter().flatten().copied().collect();
        let faces = <CubeBackend as burn::backend::ops::IntTensorOps<CubeBackend>>::int_from_data(
            burn::tensor::TensorData::new(face_values, [topology.faces.len(), 3]),
            &device,
        );
        let shape = burn::tensor::Shape::new([views, height, width]);
        let depth = full_client::<u32>(client.clone(), shape.clone(), device.clone(), u32::MAX);
        let ids = full_client::<u32>(client.clone(), shape, device.clone(), u32::MAX);
        let output =
            full_client::<f32>(client.clone(), burn::tensor::Shape::new([views, height, width, 4]), device, 0.0);
        let units = (views * topology.faces.len()) as u32;
        for pass in 0..3u32 {
            raster_pass::launch(
                &client,
                CubeCount::Static(units.div_ceil(UNITS_PER_CUBE).max(1), 1, 1),
                CubeDim::new_1d(UNITS_PER_CUBE),
                clip.clone().into_tensor_arg(),
                faces.clone().into_tensor_arg(),
                depth.clone().into_tensor_arg(),
                ids.clone().into_tensor_arg(),
                output.clone().into_tensor_arg(),
                vertices as u32,
                topology.faces.len() as u32,
                width as u32,
                height as u32,
                pass,
            );
        }
        output
    }
}
