//! Linear blend skinning as a burn operator (Eq. 1): `v'_bn = sum_j W_bnj T_bj [v_n; 1]` for
//! `vertices [N, 3]`, `weights [B, N, J]`, `transforms [B, J, 3, 4]` -> `[B, N, 3]`.
//!
//! The ndarray backend runs fused loops (forward and backward) over plain slices; autodiff
//! gets a hand-written backward that never materialises the blended `[B, N, 3, 4]` matrices.
//! Other backends compose the same maths from burn tensor ops ([`lbs_composite`]).

// burn 0.22 deprecates ndarray in favour of flex; the product card targets ndarray.
#![allow(deprecated)]

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::Autodiff;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, NdArray};
use burn::tensor::{Tensor, TensorData};
use rayon::prelude::*;

#[backend_extension(Autodiff, NdArray)]
pub trait LbsBackend: Backend {
    fn lbs(vertices: FloatTensor<Self>, weights: FloatTensor<Self>, transforms: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// Shapes `(B, N, J)` of a call, checked.
fn dims(vertices: &[usize], weights: &[usize], transforms: &[usize]) -> (usize, usize, usize) {
    assert!(vertices.len() == 2 && vertices[1] == 3, "lbs: vertices must be [N, 3], got {vertices:?}");
    assert!(weights.len() == 3 && weights[1] == vertices[0], "lbs: weights must be [B, N, J] with N = {}, got {weights:?}", vertices[0]);
    assert!(transforms.len() == 4 && transforms[0] == weights[0] && transforms[1] == weights[2] && transforms[2] == 3 && transforms[3] == 4, "lbs: transforms must be [B, J, 3, 4] matching weights {weights:?}, got {transforms:?}");
    (weights[0], weights[1], weights[2])
}

/// A float tensor of backend `B` as `(values, shape)` (on ndarray the read is immediate).
fn values<B: Backend>(tensor: FloatTensor<B>) -> (Vec<f32>, Vec<usize>) {
    let data = burn::backend::read_sync(B::float_into_data(tensor)).expect("lbs: reading a tensor");
    let shape = data.shape().to_vec();
    (data.try_into_vec::<f32>().expect("lbs works on f32 tensors"), shape)
}

fn tensor<B: Backend>(values: Vec<f32>, shape: Vec<usize>, device: &B::Device) -> FloatTensor<B> {
    B::float_from_data(TensorData::new(values, shape), device)
}

/// Fused forward on slices: for each (b, n), blend the 12 matrix entries, apply to v.
pub fn lbs_forward_slices(v: &[f32], w: &[f32], t: &[f32], (b, n, j): (usize, usize, usize)) -> Vec<f32> {
    let mut out = vec![0f32; b * n * 3];
    out.par_chunks_mut(3).enumerate().for_each(|(bn, o)| {
        let (bi, ni) = (bn / n, bn % n);
        let mut m = [0f32; 12];
        for (ji, &wj) in w[bn * j..][..j].iter().enumerate() {
            if wj != 0.0 {
                let tj = &t[(bi * j + ji) * 12..][..12];
                for k in 0..12 {
                    m[k] += wj * tj[k];
                }
            }
        }
        let p = &v[ni * 3..][..3];
        for i in 0..3 {
            o[i] = m[4 * i] * p[0] + m[4 * i + 1] * p[1] + m[4 * i + 2] * p[2] + m[4 * i + 3];
        }
    });
    out
}

/// Fused backward on slices for the upstream gradient `g [B, N, 3]`:
/// `dV_n = sum_b M_bn^T g_bn` (3x3 part), `dW_bnj = g_bn . (T_bj v_n)`,
/// `dT_bj = sum_n W_bnj g_bn [v_n; 1]^T`.
pub fn lbs_backward_slices(v: &[f32], w: &[f32], t: &[f32], g: &[f32], (b, n, j): (usize, usize, usize)) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    // dW and the per-vertex dV, parallel over vertices.
    let per_vertex: Vec<([f32; 3], Vec<f32>)> = (0..n)
        .into_par_iter()
        .map(|ni| {
            let p = [v[ni * 3], v[ni * 3 + 1], v[ni * 3 + 2], 1.0];
            let mut dv = [0f32; 3];
            let mut dw = vec![0f32; b * j];
            for bi in 0..b {
                let bn = bi * n + ni;
                let gb = &g[bn * 3..][..3];
                for ji in 0..j {
                    let tj = &t[(bi * j + ji) * 12..][..12];
                    let mut dot = 0f32;
                    for i in 0..3 {
                        let row = &tj[4 * i..][..4];
                        dot += gb[i] * (row[0] * p[0] + row[1] * p[1] + row[2] * p[2] + row[3]);
                    }
                    dw[bi * j + ji] = dot;
                    let wj = w[bn * j + ji];
                    if wj != 0.0 {
                        for k in 0..3 {
                            dv[k] += wj * (gb[0] * tj[k] + gb[1] * tj[4 + k] + gb[2] * tj[8 + k]);
                        }
                    }
                }
            }
            (dv, dw)
        })
        .collect();
    let mut dv = vec![0f32; n * 3];
    let mut dw = vec![0f32; b * n * j];
    for (ni, (v3, w_bj)) in per_vertex.iter().enumerate() {
        dv[ni * 3..][..3].copy_from_slice(v3);
        for bi in 0..b {
            dw[(bi * n + ni) * j..][..j].copy_from_slice(&w_bj[bi * j..][..j]);
        }
    }
    // dT, parallel over (b, j).
    let dt: Vec<f32> = (0..b * j)
        .into_par_iter()
        .flat_map_iter(|bj| {
            let (bi, ji) = (bj / j, bj % j);
            let mut acc = [0f32; 12];
            for ni in 0..n {
                let bn = bi * n + ni;
                let wj = w[bn * j + ji];
                if wj == 0.0 {
                    continue;
                }
                let p = [v[ni * 3], v[ni * 3 + 1], v[ni * 3 + 2], 1.0];
                for i in 0..3 {
                    let gi = wj * g[bn * 3 + i];
                    for k in 0..4 {
                        acc[4 * i + k] += gi * p[k];
                    }
                }
            }
            acc
        })
        .collect();
    (dv, dw, dt)
}

impl LbsBackend for NdArray {
    fn lbs(vertices: FloatTensor<Self>, weights: FloatTensor<Self>, transforms: FloatTensor<Self>) -> FloatTensor<Self> {
        use burn::backend::TensorMetadata;
        let device = vertices.device();
        let (v, vs) = values::<Self>(vertices);
        let (w, ws) = values::<Self>(weights);
        let (t, ts) = values::<Self>(transforms);
        let d = dims(&vs, &ws, &ts);
        tensor::<Self>(lbs_forward_slices(&v, &w, &t, d), vec![d.0, d.1, 3], &device)
    }
}

#[derive(Debug)]
struct LbsBackward;

impl<B: Backend> Backward<B, 3> for LbsBackward {
    type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_v, node_w, node_t] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (v, w, t) = ops.state;
        use burn::backend::TensorMetadata;
        let device = grad.device();
        let (vv, vs) = values::<B>(v);
        let (wv, ws) = values::<B>(w);
        let (tv, ts) = values::<B>(t);
        let (gv, _) = values::<B>(grad);
        let d = dims(&vs, &ws, &ts);
        let (dv, dw, dt) = lbs_backward_slices(&vv, &wv, &tv, &gv, d);
        let make = |values: Vec<f32>, shape: Vec<usize>| tensor::<B>(values, shape, &device);
        if let Some(node) = node_v {
            grads.register::<B>(node.id, make(dv, vs));
        }
        if let Some(node) = node_w {
            grads.register::<B>(node.id, make(dw, ws));
        }
        if let Some(node) = node_t {
            grads.register::<B>(node.id, make(dt, ts));
        }
    }
}

impl<B: Backend + LbsBackend, C: CheckpointStrategy> LbsBackend for Autodiff<B, C> {
    fn lbs(vertices: FloatTensor<Self>, weights: FloatTensor<Self>, transforms: FloatTensor<Self>) -> FloatTensor<Self> {
        match LbsBackward.prepare::<C>([vertices.node(), weights.node(), transforms.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (v, w, t) = (vertices.primitive().clone(), weights.primitive().clone(), transforms.primitive().clone());
                let output = B::lbs(v.clone(), w.clone(), t.clone());
                prep.finish((v, w, t), output)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::lbs(vertices.into_primitive(), weights.into_primitive(), transforms.into_primitive())),
        }
    }
}

/// The same maths composed from burn tensor ops: the reference for tests and benchmarks,
/// and the path for backends without a fused operator.
pub fn lbs_composite(vertices: Tensor<2>, weights: Tensor<3>, transforms: Tensor<4>) -> Tensor<3> {
    let [b, j, _, _] = transforms.dims();
    let n = vertices.dims()[0];
    let blended = weights.matmul(transforms.reshape([b, j, 12])).reshape([b, n, 3, 4]);
    let ones = Tensor::<2>::ones([n, 1], &vertices.device());
    let homogeneous = Tensor::cat(vec![vertices, ones], 1).reshape([1, n, 1, 4]);
    (blended * homogeneous).sum_dim(3).reshape([b, n, 3])
}

/// Linear blend skinning `[B, N, 3]` on any device: the fused operator where one exists
/// (ndarray, with or without autodiff), the composite elsewhere (wgpu for now).
pub fn lbs(vertices: Tensor<2>, weights: Tensor<3>, transforms: Tensor<4>) -> Tensor<3> {
    if crate::ComputeDevice::of(&vertices.device()) == Some(crate::ComputeDevice::Ndarray) {
        Tensor::from_dispatch(<burn::backend::Dispatch as LbsBackend>::lbs(vertices.into_dispatch(), weights.into_dispatch(), transforms.into_dispatch()))
    } else {
        lbs_composite(vertices, weights, transforms)
    }
}
