//! Linear blend skinning as a burn operator (Eq. 1): `v'_bn = sum_j W_bnj T_bj [v_n; 1]` for
//! `vertices [N, 3]`, `weights [B, N, J]`, `transforms [B, J, 3, 4]` -> `[B, N, 3]`.
//!
//! The ndarray backend runs fused loops (forward and backward) over plain slices
//! (`lbs_cpu.rs`), the cubecl backend (wgpu) CubeCL kernels (`lbs_cube.rs`); autodiff gets a
//! hand-written backward (`lbs_backward`, a method of the extension so that each backend
//! runs its own) that never materialises the blended `[B, N, 3, 4]` matrices.
//! [`lbs_composite`] composes the same maths from burn tensor ops, as the reference.

// burn 0.22 deprecates ndarray in favour of flex; the product card targets ndarray.
#![allow(deprecated)]

#[cfg(feature = "ndarray")]
use burn::backend::NdArray;
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, backend_extension};
use burn::tensor::Tensor;

#[cfg(feature = "wgpu")]
use burn::backend::fusion::custom::TensorSpec;

#[cfg(feature = "ndarray")]
use super::host::{Floats, shape, tensor};
pub use super::lbs_cpu::{lbs_backward_slices, lbs_forward_slices};

#[backend_extension(Autodiff, NdArray: cfg(feature = "ndarray"), Cube: cfg(feature = "wgpu"), Fusion: cfg(feature = "wgpu"))]
pub trait LbsBackend: Backend {
    #[fusion(dtype = vertices, shape = super::lbs::output_shape(weights))]
    fn lbs(vertices: FloatTensor<Self>, weights: FloatTensor<Self>, transforms: FloatTensor<Self>)
    -> FloatTensor<Self>;

    /// The gradients of `lbs` for the upstream gradient `grad [B, N, 3]`, shaped as the
    /// inputs: vertices `[N, 3]`, weights `[B, N, J]`, transforms `[B, J, 3, 4]`. Those not
    /// `wanted` may come back empty (the host loops skip them).
    #[fusion(meta = super::lbs::gradient_specs)]
    fn lbs_backward(
        vertices: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        transforms: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        wanted: [bool; 3],
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// Shapes of `lbs_backward`'s outputs under burn's Fusion: those of the inputs.
#[cfg(feature = "wgpu")]
pub(crate) fn gradient_specs(
    vertices: &TensorSpec,
    weights: &TensorSpec,
    transforms: &TensorSpec,
    _grad: &TensorSpec,
    _wanted: &[bool; 3],
) -> (TensorSpec, TensorSpec, TensorSpec) {
    (vertices.clone(), weights.clone(), transforms.clone())
}

/// Shapes `(B, N, J)` of a call, checked.
pub(crate) fn dims(vertices: &[usize], weights: &[usize], transforms: &[usize]) -> (usize, usize, usize) {
    assert!(vertices.len() == 2 && vertices[1] == 3, "lbs: vertices must be [N, 3], got {vertices:?}");
    assert!(
        weights.len() == 3 && weights[1] == vertices[0],
        "lbs: weights must be [B, N, J] with N = {}, got {weights:?}",
        vertices[0]
    );
    assert!(
        transforms.len() == 4
            && transforms[0] == weights[0]
            && transforms[1] == weights[2]
            && transforms[2] == 3
            && transforms[3] == 4,
        "lbs: transforms must be [B, J, 3, 4] matching weights {weights:?}, got {transforms:?}"
    );
    (weights[0], weights[1], weights[2])
}

/// `[B, N, 3]` for weights `[B, N, J]`.
#[cfg(feature = "wgpu")] // read by the Fusion wrapper only
pub(crate) fn output_shape(weights: &burn::tensor::Shape) -> burn::tensor::Shape {
    let [b, n, _] = weights.dims::<3>();
    burn::tensor::Shape::new([b, n, 3])
}

#[cfg(feature = "ndarray")]
impl LbsBackend for NdArray {
    fn lbs(
        vertices: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        transforms: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        use burn::backend::TensorMetadata;
        let device = vertices.device();
        let d = dims(&shape::<Self>(&vertices), &shape::<Self>(&weights), &shape::<Self>(&transforms));
        let (v, w, t) = (Floats::of::<Self>(&vertices), Floats::of::<Self>(&weights), Floats::of::<Self>(&transforms));
        tensor::<Self>(lbs_forward_slices(v.slice(), w.slice(), t.slice(), d), vec![d.0, d.1, 3], &device)
    }

    fn lbs_backward(
        vertices: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        transforms: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        wanted: [bool; 3],
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        use burn::backend::TensorMetadata;
        let device = grad.device();
        let (vs, ws, ts) = (shape::<Self>(&vertices), shape::<Self>(&weights), shape::<Self>(&transforms));
        let d = dims(&vs, &ws, &ts);
        let (v, w, t, g) = (
            Floats::of::<Self>(&vertices),
            Floats::of::<Self>(&weights),
            Floats::of::<Self>(&transforms),
            Floats::of::<Self>(&grad),
        );
        let (dv, dw, dt) = lbs_backward_slices(v.slice(), w.slice(), t.slice(), g.slice(), d, wanted);
        let make = |values: Vec<f32>, shape: Vec<usize>, wanted: bool| {
            tensor::<Self>(values, if wanted { shape } else { vec![0] }, &device)
        };
        (make(dv, vs, wanted[0]), make(dw, ws, wanted[1]), make(dt, ts, wanted[2]))
    }
}

#[derive(Debug)]
struct LbsBackward;

impl<B: Backend + LbsBackend> Backward<B, 3> for LbsBackward {
    type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_v, node_w, node_t] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (v, w, t) = ops.state;
        let wanted = [node_v.is_some(), node_w.is_some(), node_t.is_some()];
        let (dv, dw, dt) = B::lbs_backward(v, w, t, grad, wanted);
        for (node, gradient) in [(node_v, dv), (node_w, dw), (node_t, dt)] {
            if let Some(node) = node {
                grads.register::<B>(node.id, gradient);
            }
        }
    }
}

impl<B: Backend + LbsBackend, C: CheckpointStrategy> LbsBackend for Autodiff<B, C> {
    fn lbs(
        vertices: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        transforms: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        match LbsBackward.prepare::<C>([vertices.node(), weights.node(), transforms.node()]).compute_bound().stateful()
        {
            OpsKind::Tracked(prep) => {
                let (v, w, t) =
                    (vertices.primitive().clone(), weights.primitive().clone(), transforms.primitive().clone());
                let output = B::lbs(v.clone(), w.clone(), t.clone());
                prep.finish((v, w, t), output)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::lbs(vertices.into_primitive(), weights.into_primitive(), transforms.into_primitive()))
            }
        }
    }

    /// Gradients as constants of the graph (no gradients of gradients).
    fn lbs_backward(
        vertices: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        transforms: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        wanted: [bool; 3],
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        use burn::backend::AutodiffBackend;
        let (dv, dw, dt) = B::lbs_backward(
            Self::inner(vertices),
            Self::inner(weights),
            Self::inner(transforms),
            Self::inner(grad),
            wanted,
        );
        (Self::from_inner(dv), Self::from_inner(dw), Self::from_inner(dt))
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

/// Linear blend skinning `[B, N, 3]` on any compiled device: fused loops on ndarray, the
/// CubeCL kernel on wgpu, with the hand-written backward under autodiff.
pub fn lbs(vertices: Tensor<2>, weights: Tensor<3>, transforms: Tensor<4>) -> Tensor<3> {
    Tensor::from_dispatch(<burn::backend::Dispatch as LbsBackend>::lbs(
        vertices.into_dispatch(),
        weights.into_dispatch(),
        transforms.into_dispatch(),
    ))
}
