//! The CubeCL kernels of `lbs` for burn's cubecl backend (wgpu here). Forward: one unit per
//! (pose, vertex) blends its joints' transforms and applies them, as the ndarray forward
//! does. Backward, with `X_bn = g_bn [v_n; 1]^T`: `dW_bnj = <X_bn, T_bj>`, one unit per (pose,
//! vertex); `dV_n = sum_b M_bn^T g_bn` (3x3 part), one unit per vertex; `dT_bj = sum_n W_bnj
//! X_bn`, one unit per (chunk of vertices, pose, joint) writing a partial sum, then one unit
//! per entry adding the chunks' partials (no f32 atomics on this wgpu path).

use burn_cubecl::cubecl;
use burn_cubecl::cubecl::prelude::*;
use burn_cubecl::kernel::into_contiguous;
use burn_cubecl::ops::numeric::empty_device_dtype;
use burn_cubecl::tensor::CubeTensor;

use super::lbs::LbsBackend;

/// The row of a 3x4 transform starting at `at`, applied to `(x, y, z, 1)`.
#[cube]
fn transformed(transforms: &Tensor<f32>, at: usize, x: f32, y: f32, z: f32) -> f32 {
    transforms[at] * x + transforms[at + 1] * y + transforms[at + 2] * z + transforms[at + 3]
}

#[cube(launch)]
fn lbs_kernel(
    vertices: &Tensor<f32>,
    weights: &Tensor<f32>,
    transforms: &Tensor<f32>,
    output: &mut Tensor<f32>,
    vertex_count: u32,
    joint_count: u32,
) {
    let index = ABSOLUTE_POS;
    let n = vertex_count as usize;
    let j = joint_count as usize;
    if index >= output.len() / 3 {
        terminate!();
    }
    let pose = index / n;
    let vertex = index % n;
    let x = vertices[vertex * 3];
    let y = vertices[vertex * 3 + 1];
    let z = vertices[vertex * 3 + 2];
    let mut o0 = f32::new(0.0);
    let mut o1 = f32::new(0.0);
    let mut o2 = f32::new(0.0);
    for k in 0..j {
        let w = weights[index * j + k];
        let t = (pose * j + k) * 12;
        o0 += w * transformed(transforms, t, x, y, z);
        o1 += w * transformed(transforms, t + 4, x, y, z);
        o2 += w * transformed(transforms, t + 8, x, y, z);
    }
    output[index * 3] = o0;
    output[index * 3 + 1] = o1;
    output[index * 3 + 2] = o2;
}

#[cube(launch)]
fn lbs_weights_grad_kernel(
    vertices: &Tensor<f32>,
    transforms: &Tensor<f32>,
    grad: &Tensor<f32>,
    output: &mut Tensor<f32>,
    vertex_count: u32,
    joint_count: u32,
) {
    let index = ABSOLUTE_POS;
    let n = vertex_count as usize;
    let j = joint_count as usize;
    if index >= grad.len() / 3 {
        terminate!();
    }
    let pose = index / n;
    let vertex = index % n;
    let x = vertices[vertex * 3];
    let y = vertices[vertex * 3 + 1];
    let z = vertices[vertex * 3 + 2];
    let g0 = grad[index * 3];
    let g1 = grad[index * 3 + 1];
    let g2 = grad[index * 3 + 2];
    for k in 0..j {
        let t = (pose * j + k) * 12;
        output[index * j + k] = g0 * transformed(transforms, t, x, y, z)
            + g1 * transformed(transforms, t + 4, x, y, z)
            + g2 * transformed(transforms, t + 8, x, y, z);
    }
}

#[cube(launch)]
fn lbs_vertices_grad_kernel(
    weights: &Tensor<f32>,
    transforms: &Tensor<f32>,
    grad: &Tensor<f32>,
    output: &mut Tensor<f32>,
    pose_count: u32,
    vertex_count: u32,
    joint_count: u32,
) {
    let vertex = ABSOLUTE_POS;
    let n = vertex_count as usize;
    let j = joint_count as usize;
    if vertex >= n {
        terminate!();
    }
    let mut d0 = f32::new(0.0);
    let mut d1 = f32::new(0.0);
    let mut d2 = f32::new(0.0);
    for pose in 0..pose_count as usize {
        let row = pose * n + vertex;
        let g0 = grad[row * 3];
        let g1 = grad[row * 3 + 1];
        let g2 = grad[row * 3 + 2];
        for k in 0..j {
            let w = weights[row * j + k];
            let t = (pose * j + k) * 12;
            d0 += w * (g0 * transforms[t] + g1 * transforms[t + 4] + g2 * transforms[t + 8]);
            d1 += w * (g0 * transforms[t + 1] + g1 * transforms[t + 5] + g2 * transforms[t + 9]);
            d2 += w * (g0 * transforms[t + 2] + g1 * transforms[t + 6] + g2 * transforms[t + 10]);
        }
    }
    output[vertex * 3] = d0;
    output[vertex * 3 + 1] = d1;
    output[vertex * 3 + 2] = d2;
}

/// `partial [C, B, J, 12]`: chunk `c`'s share `sum_{n in c} W_bnj X_bn` of `dT_bj`.
#[cube(launch)]
fn lbs_transforms_partial_kernel(
    vertices: &Tensor<f32>,
    weights: &Tensor<f32>,
    grad: &Tensor<f32>,
    partial: &mut Tensor<f32>,
    pose_count: u32,
    vertex_count: u32,
    joint_count: u32,
    chunk: u32,
) {
    let index = ABSOLUTE_POS;
    let n = vertex_count as usize;
    let j = joint_count as usize;
    let pose_joints = pose_count as usize * j;
    if index >= partial.len() / 12 {
        terminate!();
    }
    let c = index / pose_joints;
    let pose = (index % pose_joints) / j;
    let k = index % j;
    let mut acc = Array::<f32>::new(12usize);
    for e in 0..12usize {
        acc[e] = f32::new(0.0);
    }
    for step in 0..chunk as usize {
        let vertex = c * chunk as usize + step;
        if vertex < n {
            let row = pose * n + vertex;
            let w = weights[row * j + k];
            let x = vertices[vertex * 3];
            let y = vertices[vertex * 3 + 1];
            let z = vertices[vertex * 3 + 2];
            for i in 0..3usize {
                let wg = w * grad[row * 3 + i];
                acc[i * 4] += wg * x;
                acc[i * 4 + 1] += wg * y;
                acc[i * 4 + 2] += wg * z;
                acc[i * 4 + 3] += wg;
            }
        }
    }
    for e in 0..12usize {
        partial[index * 12 + e] = acc[e];
    }
}

/// `output_e = sum_c partial[c * len + e]` for `len = output.len()`.
#[cube(launch)]
fn sum_chunks_kernel(partial: &Tensor<f32>, output: &mut Tensor<f32>, chunks: u32) {
    let index = ABSOLUTE_POS;
    let len = output.len();
    if index >= len {
        terminate!();
    }
    let mut total = f32::new(0.0);
    for c in 0..chunks as usize {
        total += partial[c * len + index];
    }
    output[index] = total;
}

const UNITS_PER_CUBE: u32 = 256;

/// Vertices per partial sum of the transforms' gradient.
const VERTICES_PER_CHUNK: usize = 256;

fn cubes(units: usize) -> CubeCount {
    CubeCount::Static((units as u32).div_ceil(UNITS_PER_CUBE).max(1), 1, 1)
}

impl LbsBackend for burn_cubecl::CubeBackend {
    fn lbs(vertices: CubeTensor, weights: CubeTensor, transforms: CubeTensor) -> CubeTensor {
        use burn::backend::TensorMetadata;
        let (b, n, j) =
            super::lbs::dims(&vertices.shape().to_vec(), &weights.shape().to_vec(), &transforms.shape().to_vec());
        for t in [&vertices, &weights, &transforms] {
            assert_eq!(t.dtype, burn::tensor::DType::F32, "lbs: the kernel works on f32 tensors");
        }
        let (vertices, weights, transforms) =
            (into_contiguous(vertices), into_contiguous(weights), into_contiguous(transforms));
        let client = vertices.client.clone();
        let output = empty_device_dtype(
            client.clone(),
            vertices.device.clone(),
            burn::tensor::Shape::new([b, n, 3]),
            vertices.dtype,
        );
        let units = b * n;
        lbs_kernel::launch(
            &client,
            cubes(units),
            CubeDim::new_1d(UNITS_PER_CUBE),
            vertices.into_tensor_arg(),
            weights.into_tensor_arg(),
            transforms.into_tensor_arg(),
            output.clone().into_tensor_arg(),
            n as u32,
            j as u32,
        );
        output
    }

    /// All three gradients, whatever `wanted` says: each is one small kernel here, and the
    /// shapes must be those the Fusion wrapper announced (`super::lbs::gradient_specs`).
    fn lbs_backward(
        vertices: CubeTensor,
        weights: CubeTensor,
        transforms: CubeTensor,
        grad: CubeTensor,
        _wanted: [bool; 3],
    ) -> (CubeTensor, CubeTensor, CubeTensor) {
        use burn::backend::TensorMetadata;
        let (b, n, j) =
            super::lbs::dims(&vertices.shape().to_vec(), &weights.shape().to_vec(), &transforms.shape().to_vec());
        assert_eq!(grad.shape().to_vec(), vec![b, n, 3], "lbs backward: the upstream gradient must be [B, N, 3]");
        let (vertices, weights, transforms, grad) =
            (into_contiguous(vertices), into_contiguous(weights), into_contiguous(transforms), into_contiguous(grad));
        let (client, device, dtype) = (vertices.client.clone(), vertices.device.clone(), vertices.dtype);
        let empty = |dims: Vec<usize>| {
            empty_device_dtype(client.clone(), device.clone(), burn::tensor::Shape::from(dims), dtype)
        };
        let dw = empty(vec![b, n, j]);
        lbs_weights_grad_kernel::launch(
            &client,
            cubes(b * n),
            CubeDim::new_1d(UNITS_PER_CUBE),
            vertices.clone().into_tensor_arg(),
            transforms.clone().into_tensor_arg(),
            grad.clone().into_tensor_arg(),
            dw.clone().into_tensor_arg(),
            n as u32,
            j as u32,
        );
        let dv = empty(vec![n, 3]);
        lbs_vertices_grad_kernel::launch(
            &client,
            cubes(n),
            CubeDim::new_1d(UNITS_PER_CUBE),
            weights.clone().into_tensor_arg(),
            transforms.into_tensor_arg(),
            grad.clone().into_tensor_arg(),
            dv.clone().into_tensor_arg(),
            b as u32,
            n as u32,
            j as u32,
        );
        let chunks = n.div_ceil(VERTICES_PER_CHUNK).max(1);
        let partial = empty(vec![chunks, b, j, 12]);
        lbs_transforms_partial_kernel::launch(
            &client,
            cubes(chunks * b * j),
            CubeDim::new_1d(UNITS_PER_CUBE),
            vertices.into_tensor_arg(),
            weights.into_tensor_arg(),
            grad.into_tensor_arg(),
            partial.clone().into_tensor_arg(),
            b as u32,
            n as u32,
            j as u32,
            VERTICES_PER_CHUNK as u32,
        );
        let dt = empty(vec![b, j, 3, 4]);
        sum_chunks_kernel::launch(
            &client,
            cubes(b * j * 12),
            CubeDim::new_1d(UNITS_PER_CUBE),
            partial.into_tensor_arg(),
            dt.clone().into_tensor_arg(),
            chunks as u32,
        );
        (dv, dw, dt)
    }
}
