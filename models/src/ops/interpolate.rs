//! `interpolate(attributes [V, N, A] or [N, A], clip [V, N, 4], raster [V, H, W, 4], topology)
//! -> [V, H, W, A]`: the attributes of each pixel's triangle blended by its perspective-correct
//! barycentrics, zero on empty pixels.
//!
//! The barycentrics are recomputed from the clip coordinates (the raster only says which
//! triangle covers a pixel), so gradients reach the vertex positions as well as the
//! attributes. For a pixel centre `p = (px, py, 1)` and the triangle's 2D homogeneous corners
//! `M = [(x_i, y_i, w_i)]` (columns), `q = M^-1 p` and `b = q / (1^T q)` (Olano and Greer's
//! 2D homogeneous rasterisation). With `g_b = dL/db`:
//! `dL/dq = (g_b - (b . g_b) 1) / (1^T q)` and `dL/dM = -M^-T (dL/dq) q^T`.
//! The backward accumulates per view straight into per-vertex gradients: nothing per pixel
//! and per vertex is ever materialised. The forward runs as host loops on ndarray and as a
//! CubeCL kernel on the cubecl backend (`interpolate_cube.rs`); the backward is host loops.

#![allow(deprecated)] // burn 0.22 deprecates ndarray in favour of flex; the product card targets ndarray.

use std::sync::Arc;

#[cfg(feature = "ndarray")]
use burn::backend::NdArray;
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, TensorMetadata, backend_extension};
use burn::tensor::Tensor;
use rayon::prelude::*;

use super::host::{Floats, Topology, shape, tensor};

#[backend_extension(Autodiff, NdArray: cfg(feature = "ndarray"), Cube: cfg(feature = "wgpu"), Fusion: cfg(feature = "wgpu"))]
pub trait InterpolateBackend: Backend {
    #[fusion(dtype = clip, shape = super::interpolate::output_shape(attributes, raster))]
    fn interpolate(
        attributes: FloatTensor<Self>,
        clip: FloatTensor<Self>,
        raster: FloatTensor<Self>,
        topology: Arc<Topology>,
    ) -> FloatTensor<Self> {
        let layout = Layout::of(&shape::<Self>(&attributes), &shape::<Self>(&clip), &shape::<Self>(&raster));
        let device = clip.device();
        let (a, c, r) = (Floats::of::<Self>(&attributes), Floats::of::<Self>(&clip), Floats::of::<Self>(&raster));
        let out = forward(a.slice(), c.slice(), r.slice(), &topology.faces, &layout);
        tensor::<Self>(out, vec![layout.views, layout.height, layout.width, layout.channels], &device)
    }
}

#[cfg(feature = "ndarray")]
impl InterpolateBackend for NdArray {}

/// `[V, H, W, A]` for attributes `[N, A]` or `[V, N, A]` and a raster `[V, H, W, 4]`.
#[cfg(feature = "wgpu")] // read by the Fusion wrapper only
pub(crate) fn output_shape(attributes: &burn::tensor::Shape, raster: &burn::tensor::Shape) -> burn::tensor::Shape {
    let channels = attributes[attributes.num_dims() - 1];
    burn::tensor::Shape::new([raster[0], raster[1], raster[2], channels])
}

/// Sizes of one call, checked.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub views: usize,
    pub vertices: usize,
    pub channels: usize,
    pub height: usize,
    pub width: usize,
    /// Attributes are `[N, A]`, shared by every view.
    pub shared: bool,
}

impl Layout {
    pub fn of(attributes: &[usize], clip: &[usize], raster: &[usize]) -> Layout {
        assert!(clip.len() == 3 && clip[2] == 4, "interpolate: clip must be [V, N, 4], got {clip:?}");
        let (views, vertices) = (clip[0], clip[1]);
        assert!(
            raster.len() == 4 && raster[0] == views && raster[3] == 4,
            "interpolate: raster must be [{views}, H, W, 4], got {raster:?}"
        );
        let (shared, channels) = match attributes {
            [n, a] if *n == vertices => (true, *a),
            [v, n, a] if *v == views && *n == vertices => (false, *a),
            _ => panic!(
                "interpolate: attributes must be [{vertices}, A] or [{views}, {vertices}, A], got {attributes:?}"
            ),
        };
        Layout { views, vertices, channels, height: raster[1], width: raster[2], shared }
    }

    fn attributes_of_view<'a>(&self, attributes: &'a [f32], view: usize) -> &'a [f32] {
        if self.shared {
            attributes
        } else {
            &attributes[view * self.vertices * self.channels..][..self.vertices * self.channels]
        }
    }
}

/// The corners' 2D homogeneous coordinates `M` (rows x, y, w; one column per corner).
fn corner_matrix(clip: &[f32], face: [u32; 3]) -> [[f32; 3]; 3] {
    let c = face.map(|i| &clip[i as usize * 4..][..4]);
    [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][3], c[1][3], c[2][3]]]
}

fn inverse(m: &[[f32; 3]; 3]) -> Option<[[f32; 3]; 3]> {
    let cof = |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
        [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
        [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
    ];
    let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
    (det != 0.0 && det.is_finite()).then(|| adj.map(|row| row.map(|x| x / det)))
}

/// `(q, b)` of a pixel centre for one triangle.
fn barycentrics(inv: &[[f32; 3]; 3], pixel: [f32; 2]) -> ([f32; 3], [f32; 3]) {
    let p = [pixel[0], pixel[1], 1.0];
    let q: [f32; 3] = std::array::from_fn(|i| inv[i][0] * p[0] + inv[i][1] * p[1] + inv[i][2] * p[2]);
    let s = q[0] + q[1] + q[2];
    (q, q.map(|x| x / s))
}

fn pixel_centre(index: usize, width: usize) -> [f32; 2] {
    [(index % width) as f32 + 0.5, (index / width) as f32 + 0.5]
}

/// Forward on slices; returns `[V, H, W, A]`.
pub fn forward(attributes: &[f32], clip: &[f32], raster: &[f32], faces: &[[u32; 3]], l: &Layout) -> Vec<f32> {
    let (pixels, a) = (l.height * l.width, l.channels);
    let mut out = vec![0f32; l.views * pixels * a];
    out.par_chunks_mut(pixels * a).enumerate().for_each(|(view, image)| {
        let clip = &clip[view * l.vertices * 4..][..l.vertices * 4];
        let attributes = l.attributes_of_view(attributes, view);
        let raster = &raster[view * pixels * 4..][..pixels * 4];
        for (k, value) in image.chunks_exact_mut(a).enumerate() {
            let id = raster[k * 4 + 3];
            if id <= 0.0 {
                continue;
            }
            let face = faces[id as usize - 1];
            let Some(inv) = inverse(&corner_matrix(clip, face)) else {
                continue;
            };
            let (_, b) = barycentrics(&inv, pixel_centre(k, l.width));
            for (corner, w) in face.iter().zip(b) {
                for (o, x) in value.iter_mut().zip(&attributes[*corner as usize * a..][..a]) {
                    *o += w * x;
                }
            }
        }
    });
    out
}

/// Backward on slices for the upstream gradient `g [V, H, W, A]`: returns the gradients of
/// the attributes (same shape as they came) and of the clip coordinates `[V, N, 4]` (the z
/// column stays zero: depth only orders triangles).
pub fn backward(
    attributes: &[f32],
    clip: &[f32],
    raster: &[f32],
    faces: &[[u32; 3]],
    grad: &[f32],
    l: &Layout,
) -> (Vec<f32>, Vec<f32>) {
    let (pixels, a, n) = (l.height * l.width, l.channels, l.vertices);
    let per_view: Vec<(Vec<f32>, Vec<f32>)> = (0..l.views)
        .into_par_iter()
        .map(|view| {
            let clip = &clip[view * n * 4..][..n * 4];
            let attributes = l.attributes_of_view(attributes, view);
            let raster = &raster[view * pixels * 4..][..pixels * 4];
            let grad = &grad[view * pixels * a..][..pixels * a];
            let (mut d_attr, mut d_clip) = (vec![0f32; n * a], vec![0f32; n * 4]);
            for k in 0..pixels {
                let id = raster[k * 4 + 3];
                if id <= 0.0 {
                    continue;
                }
                let g = &grad[k * a..][..a];
                if g.iter().all(|&x| x == 0.0) {
                    continue;
                }
                let face = faces[id as usize - 1];
                let m = corner_matrix(clip, face);
                let Some(inv) = inverse(&m) else { continue };
                let (q, b) = barycentrics(&inv, pixel_centre(k, l.width));
                let mut g_b = [0f32; 3];
                for (i, &corner) in face.iter().enumerate() {
                    let attr = &attributes[corner as usize * a..][..a];
                    let da = &mut d_attr[corner as usize * a..][..a];
                    for c in 0..a {
                        g_b[i] += g[c] * attr[c];
                        da[c] += b[i] * g[c];
                    }
                }
                let s = q[0] + q[1] + q[2];
                let bg = b[0] * g_b[0] + b[1] * g_b[1] + b[2] * g_b[2];
                let g_q = g_b.map(|x| (x - bg) / s);
                // dL/dM = -M^-T g_q q^T: row r of M^-T g_q is sum_i inv[i][r] g_q[i].
                let t: [f32; 3] =
                    std::array::from_fn(|r| -(inv[0][r] * g_q[0] + inv[1][r] * g_q[1] + inv[2][r] * g_q[2]));
                for (i, &corner) in face.iter().enumerate() {
                    let dc = &mut d_clip[corner as usize * 4..][..4];
                    dc[0] += t[0] * q[i];
                    dc[1] += t[1] * q[i];
                    dc[3] += t[2] * q[i];
                }
            }
            (d_attr, d_clip)
        })
        .collect();
    let d_clip: Vec<f32> = per_view.iter().flat_map(|(_, c)| c.iter().copied()).collect();
    let d_attr = if l.shared {
        per_view.iter().fold(vec![0f32; n * a], |mut sum, (d, _)| {
            sum.iter_mut().zip(d).for_each(|(s, x)| *s += x);
            sum
        })
    } else {
        per_view.into_iter().flat_map(|(d, _)| d).collect()
    };
    (d_attr, d_clip)
}

#[derive(Debug)]
struct InterpolateBackward;

impl<B: Backend> Backward<B, 2> for InterpolateBackward {
    type State = (FloatTensor<B>, FloatTensor<B>, FloatTensor<B>, Arc<Topology>);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_attributes, node_clip] = ops.parents;
        let grad = grads.consume::<B>(&ops.node);
        let (attributes, clip, raster, topology) = ops.state;
        let device = grad.device();
        let (attribute_shape, clip_shape) = (shape::<B>(&attributes), shape::<B>(&clip));
        let layout = Layout::of(&attribute_shape, &clip_shape, &shape::<B>(&raster));
        let (a, c, r, g) =
            (Floats::of::<B>(&attributes), Floats::of::<B>(&clip), Floats::of::<B>(&raster), Floats::of::<B>(&grad));
        let (d_attr, d_clip) = backward(a.slice(), c.slice(), r.slice(), &topology.faces, g.slice(), &layout);
        if let Some(node) = node_attributes {
            grads.register::<B>(node.id, tensor::<B>(d_attr, attribute_shape, &device));
        }
        if let Some(node) = node_clip {
            grads.register::<B>(node.id, tensor::<B>(d_clip, clip_shape, &device));
        }
    }
}

impl<B: Backend + InterpolateBackend, C: CheckpointStrategy> InterpolateBackend for Autodiff<B, C> {
    fn interpolate(
        attributes: FloatTensor<Self>,
        clip: FloatTensor<Self>,
        raster: FloatTensor<Self>,
        topology: Arc<Topology>,
    ) -> FloatTensor<Self> {
        let raster = raster.into_primitive();
        match InterpolateBackward.prepare::<C>([attributes.node(), clip.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (a, c) = (attributes.into_primitive(), clip.into_primitive());
                let output =
                    <B as InterpolateBackend>::interpolate(a.clone(), c.clone(), raster.clone(), topology.clone());
                prep.finish((a, c, raster, topology), output)
            }
            OpsKind::UnTracked(prep) => prep.finish(<B as InterpolateBackend>::interpolate(
                attributes.into_primitive(),
                clip.into_primitive(),
                raster,
                topology,
            )),
        }
    }
}

/// Interpolates `[N, A]` or `[V, N, A]` attributes over a raster from [`super::rasterize`];
/// differentiable in the attributes and in the clip coordinates.
pub fn interpolate<const D: usize>(
    attributes: Tensor<D>,
    clip: Tensor<3>,
    raster: Tensor<4>,
    topology: &Arc<Topology>,
) -> Tensor<4> {
    Tensor::from_dispatch(<burn::backend::Dispatch as InterpolateBackend>::interpolate(
        attributes.into_dispatch(),
        clip.into_dispatch(),
        raster.into_dispatch(),
        topology.clone(),
    ))
}
