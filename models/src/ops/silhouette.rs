//! The silhouette term of VINECS (Sec. 3.4, a term of Eq. 10): the DDC silhouette loss
//! (Habermann et al. 2021, "Real-time Deep Dynamic Characters") on
//! clip coordinates `[V, N, 4]`, with the model's own raster `[V, H, W, 4]` (no gradient) to
//! tell which contour vertices lie on its outline.
//!
//! Per view `c`, with `s_c` the signed distance to the mask boundary (outside minus inside
//! distance transform, bilinear at pixel centres, so `s_c > 0` on background and `grad s_c`
//! points away from the mask), `B_c` the model's outline vertices (endpoints of contour
//! edges, whose two faces face opposite ways in the image, with a background pixel of the
//! model's raster next to them), `n_i` their projected outward normal and `E_c` the mask's
//! boundary points (midpoints between foreground and background pixel centres):
//!
//! `L_c = 1/|B_c| sum_{i in B_c} rho_ci h(s_c(p_i))
//!      + lambda_d2m / |E_c| sum_{q in E_c, |p(q) - q| < r} h(|p(q) - q|)`,
//!
//! with `h(x) = x^2`, as DDC has it, or the Huber function of `x` with a threshold `delta` in
//! pixels (`SilhouetteTargets::robust`), which pulls no harder than `2 delta` beyond it: a
//! segmenter's gross errors then weigh like any other pixel of the outline.
//!
//! in pixels squared, `rho_ci = 1 if n_i . grad s_c(p_i) >= 0 else 0`, `p(q)` the point of the
//! projected outline closest to `q` (on the contour edges at the outline vertex nearest to
//! `q`), `p_i` the pixel of vertex `i`, and `L = mean_c L_c`.
//!
//! The first term (model to data) pulls every outline vertex along `-s grad s` onto the mask
//! edge from either side; `rho` drops a vertex whose outline faces the other way than the
//! mask edge it is nearest to, since that edge is not its match (DDC flips its gradient there;
//! with a signed distance the pull already has the right sign on both sides of the edge, and a
//! flipped pull would push such vertices away from every edge). The second term (data to
//! model) pulls the closest point of the outline (its two edge vertices, by their shares) onto
//! every mask edge point within `r` pixels, so that parts the model misses are reached too.
//! Both terms are in pixels squared, so a model one pixel off scores about one whatever the
//! image size. Gradients are exact for fixed `B_c`, `rho` and the edge of `p(q)`, which change
//! only when the outline does.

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
use vinecs::distance_transform::SilhouetteDistances;

use super::host::{Floats, Topology, shape, tensor};

/// One view's target silhouette.
#[derive(Debug)]
pub struct SilhouetteTarget {
    pub width: usize,
    pub height: usize,
    /// Outside minus inside distance transform, in pixels, row-major.
    pub signed: Vec<f32>,
    /// Midpoints between horizontally or vertically adjacent foreground and background pixel
    /// centres, in pixel coordinates.
    pub edge_points: Vec<[f32; 2]>,
}

impl SilhouetteTarget {
    pub fn new(distances: &SilhouetteDistances) -> SilhouetteTarget {
        let (w, h) = (distances.width, distances.height);
        let signed: Vec<f32> = distances.outside.iter().zip(&distances.inside).map(|(o, i)| o - i).collect();
        let fg = |x: usize, y: usize| distances.outside[y * w + x] == 0.0;
        let mut edge_points = Vec::new();
        for y in 0..h {
            for x in 0..w {
                if x + 1 < w && fg(x, y) != fg(x + 1, y) {
                    edge_points.push([x as f32 + 1.0, y as f32 + 0.5]);
                }
                if y + 1 < h && fg(x, y) != fg(x, y + 1) {
                    edge_points.push([x as f32 + 0.5, y as f32 + 1.0]);
                }
            }
        }
        SilhouetteTarget { width: w, height: h, signed, edge_points }
    }

    /// `s` and its gradient at a pixel position, bilinear over pixel centres (clamped at the
    /// border, where the gradient across it is zero).
    fn sample(&self, p: [f32; 2]) -> (f32, [f32; 2]) {
        let axis = |v: f32, size: usize| {
            let g = (v - 0.5).clamp(0.0, (size - 1) as f32);
            let i = (g.floor() as usize).min(size.saturating_sub(2));
            let inside = v - 0.5 > 0.0 && v - 0.5 < (size - 1) as f32;
            (i, g - i as f32, inside)
        };
        let (x0, fx, in_x) = axis(p[0], self.width);
        let (y0, fy, in_y) = axis(p[1], self.height);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let at = |x: usize, y: usize| self.signed[y * self.width + x];
        let (s00, s10, s01, s11) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        let value = (1.0 - fy) * ((1.0 - fx) * s00 + fx * s10) + fy * ((1.0 - fx) * s01 + fx * s11);
        let dx = if in_x { (1.0 - fy) * (s10 - s00) + fy * (s11 - s01) } else { 0.0 };
        let dy = if in_y { (1.0 - fx) * (s01 - s00) + fx * (s11 - s10) } else { 0.0 };
        (value, [dx, dy])
    }
}

/// Targets of every view of a call (`V` entries, in the order of the clip coordinates) and
/// the loss's constants.
#[derive(Debug, Clone)]
pub struct SilhouetteTargets {
    pub views: Vec<Arc<SilhouetteTarget>>,
    /// Search radius `r` of the data-to-model term, in pixels.
    pub radius: f32,
    /// `lambda_d2m`.
    pub data_to_model_weight: f32,
    /// Huber threshold `delta` in pixels ([`huber`]): residuals beyond it pull with a constant
    /// force, so that a segmenter's gross errors (a limb it cut off, a blob it added) do not
    /// dominate; 0 keeps the squared residuals of DDC.
    pub robust: f32,
}

/// `rho(r)` and `rho'(r) / r` of a residual of `r` pixels given its square: `r^2` below
/// `delta` (and everywhere for `delta = 0`), `2 delta |r| - delta^2` above, continuous with its
/// derivative at `delta`.
fn huber(r2: f32, delta: f32) -> (f32, f32) {
    if delta <= 0.0 || r2 <= delta * delta {
        return (r2, 2.0);
    }
    let r = r2.sqrt();
    (2.0 * delta * r - delta * delta, 2.0 * delta / r)
}

#[backend_extension(Autodiff, NdArray: cfg(feature = "ndarray"), Cube: cfg(feature = "wgpu"), Fusion: cfg(feature = "wgpu"))]
pub trait SilhouetteBackend: Backend {
    #[fusion(default)]
    fn silhouette_loss(
        clip: FloatTensor<Self>,
        raster: FloatTensor<Self>,
        topology: Arc<Topology>,
        targets: Arc<SilhouetteTargets>,
    ) -> FloatTensor<Self> {
        let (dims, device) = (shape::<Self>(&clip), clip.device());
        let (c, r) = (Floats::of::<Self>(&clip), Floats::of::<Self>(&raster));
        let (loss, _) = loss_and_gradient(c.slice(), &dims, r.slice(), &topology, &targets);
        tensor::<Self>(vec![loss as f32], vec![1], &device)
    }
}

#[cfg(feature = "ndarray")]
impl SilhouetteBackend for NdArray {}

#[cfg(feature = "wgpu")]
impl SilhouetteBackend for burn::backend::Cube {}

/// The model's outline in one view: its vertices with their outward normals (unit, image
/// space) and the contour edges between two outline vertices.
struct Outline {
    vertices: Vec<(usize, [f32; 2])>,
    edges: Vec<(u32, u32)>,
}

fn outline(
    pixels: &[[f32; 2]],
    valid: &[bool],
    raster: &[f32],
    topology: &Topology,
    width: usize,
    height: usize,
) -> Outline {
    let faces = &topology.faces;
    let orientation: Vec<f32> = faces
        .iter()
        .map(|f| {
            if f.iter().any(|&i| !valid[i as usize]) {
                return 0.0;
            }
            let [a, b, c] = f.map(|i| pixels[i as usize]);
            ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])).signum()
        })
        .collect();
    let mut normals = vec![[0f32; 2]; pixels.len()];
    let mut contour_edges = Vec::new();
    for &(a, b, f, g) in &topology.edges {
        let contour =
            orientation[f as usize] != 0.0 && (g == u32::MAX || orientation[f as usize] != orientation[g as usize]);
        if !contour {
            continue;
        }
        contour_edges.push((a, b));
        let (pa, pb) = (pixels[a as usize], pixels[b as usize]);
        let third = faces[f as usize].into_iter().find(|&i| i != a && i != b).unwrap();
        let pt = pixels[third as usize];
        let mut n = [pb[1] - pa[1], pa[0] - pb[0]];
        if n[0] * (pt[0] - pa[0]) + n[1] * (pt[1] - pa[1]) > 0.0 {
            n = [-n[0], -n[1]];
        }
        for v in [a, b] {
            normals[v as usize][0] += n[0];
            normals[v as usize][1] += n[1];
        }
    }
    let empty_near = |p: [f32; 2]| {
        let (x, y) = (p[0].floor() as i64, p[1].floor() as i64);
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (u, v) = (x + dx, y + dy);
                u < 0
                    || v < 0
                    || u >= width as i64
                    || v >= height as i64
                    || raster[(v as usize * width + u as usize) * 4 + 3] <= 0.0
            })
        })
    };
    let vertices: Vec<(usize, [f32; 2])> = normals
        .iter()
        .enumerate()
        .filter_map(|(i, n)| {
            let len = (n[0] * n[0] + n[1] * n[1]).sqrt();
            let p = pixels[i];
            let inside = p[0] >= 0.0 && p[1] >= 0.0 && p[0] < width as f32 && p[1] < height as f32;
            (len > 0.0 && inside && empty_near(p)).then(|| (i, [n[0] / len, n[1] / len]))
        })
        .collect();
    let mut on_outline = vec![false; pixels.len()];
    for &(i, _) in &vertices {
        on_outline[i] = true;
    }
    contour_edges.retain(|&(a, b)| on_outline[a as usize] && on_outline[b as usize]);
    Outline { vertices, edges: contour_edges }
}

/// The point of segment `a b` closest to `q`, as the parameter `t` of `a + t (b - a)`.
fn closest_on_segment(a: [f32; 2], b: [f32; 2], q: [f32; 2]) -> f32 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let length2 = ab[0] * ab[0] + ab[1] * ab[1];
    if length2 <= 0.0 {
        return 0.0;
    }
    (((q[0] - a[0]) * ab[0] + (q[1] - a[1]) * ab[1]) / length2).clamp(0.0, 1.0)
}

/// One view: the loss `L_c` (pixels squared) and its gradient with respect to the pixel
/// positions.
fn view_terms(
    pixels: &[[f32; 2]],
    valid: &[bool],
    raster: &[f32],
    topology: &Topology,
    target: &SilhouetteTarget,
    targets: &SilhouetteTargets,
) -> (f64, Vec<[f32; 2]>) {
    let (w, h) = (target.width, target.height);
    let mut grad = vec![[0f32; 2]; pixels.len()];
    let outline = outline(pixels, valid, raster, topology, w, h);
    if outline.vertices.is_empty() {
        return (0.0, grad);
    }
    // Accumulated in f64: the sums run over thousands of small terms.
    let mut loss = 0.0f64;
    let per_vertex = 1.0 / outline.vertices.len() as f32;
    for &(i, n) in &outline.vertices {
        let (s, ds) = target.sample(pixels[i]);
        if n[0] * ds[0] + n[1] * ds[1] >= 0.0 {
            let (rho, slope) = huber(s * s, targets.robust);
            loss += (per_vertex * rho) as f64;
            grad[i][0] += per_vertex * slope * s * ds[0];
            grad[i][1] += per_vertex * slope * s * ds[1];
        }
    }
    if targets.data_to_model_weight > 0.0 && !target.edge_points.is_empty() {
        // The nearest outline vertex finds the outline near `q`; the closest point is then
        // taken on the contour edges at that vertex, so that a model lying exactly on the
        // mask edge scores zero rather than the distance to its nearest vertex.
        let mut tree: kiddo::KdTree<f32, 2> = kiddo::KdTree::with_capacity(outline.vertices.len());
        let mut incident: std::collections::HashMap<usize, Vec<usize>> = std::collections::HashMap::new();
        for (k, &(i, _)) in outline.vertices.iter().enumerate() {
            tree.add(&pixels[i], k as u64);
        }
        for (e, &(a, b)) in outline.edges.iter().enumerate() {
            incident.entry(a as usize).or_default().push(e);
            incident.entry(b as usize).or_default().push(e);
        }
        let per_point = targets.data_to_model_weight / target.edge_points.len() as f32;
        let radius2 = targets.radius * targets.radius;
        for q in &target.edge_points {
            let nearest = tree.nearest_one::<kiddo::SquaredEuclidean>(q);
            if nearest.distance >= radius2 {
                continue;
            }
            let i = outline.vertices[nearest.item as usize].0;
            // (a, b, t, squared distance) of the closest point found so far.
            let mut best = (i, i, 0.0f32, nearest.distance);
            for &e in incident.get(&i).map(Vec::as_slice).unwrap_or(&[]) {
                let (a, b) = (outline.edges[e].0 as usize, outline.edges[e].1 as usize);
                let t = closest_on_segment(pixels[a], pixels[b], *q);
                let p = [
                    pixels[a][0] + t * (pixels[b][0] - pixels[a][0]),
                    pixels[a][1] + t * (pixels[b][1] - pixels[a][1]),
                ];
                let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                if d2 < best.3 {
                    best = (a, b, t, d2);
                }
            }
            let (a, b, t, d2) = best;
            let p =
                [pixels[a][0] + t * (pixels[b][0] - pixels[a][0]), pixels[a][1] + t * (pixels[b][1] - pixels[a][1])];
            let d = [p[0] - q[0], p[1] - q[1]];
            let (rho, slope) = huber(d2, targets.robust);
            loss += (per_point * rho) as f64;
            for (v, share) in [(a, 1.0 - t), (b, t)] {
                grad[v][0] += per_point * slope * d[0] * share;
                grad[v][1] += per_point * slope * d[1] * share;
            }
        }
    }
    (loss, grad)
}

/// The loss (in f64, for finite-difference checks) and its gradient `[V, N, 4]` with respect to the clip coordinates.
pub fn loss_and_gradient(
    clip: &[f32],
    dims: &[usize],
    raster: &[f32],
    topology: &Topology,
    targets: &SilhouetteTargets,
) -> (f64, Vec<f32>) {
    assert!(dims.len() == 3 && dims[2] == 4, "silhouette_loss: clip must be [V, N, 4], got {dims:?}");
    let (views, n) = (dims[0], dims[1]);
    assert_eq!(targets.views.len(), views, "silhouette_loss: {} targets for {views} views", targets.views.len());
    let results: Vec<(f64, Vec<f32>)> = (0..views)
        .into_par_iter()
        .map(|v| {
            let target = &targets.views[v];
            let clip = &clip[v * n * 4..][..n * 4];
            let pixels: Vec<[f32; 2]> = clip.chunks_exact(4).map(|c| [c[0] / c[3], c[1] / c[3]]).collect();
            let valid: Vec<bool> = clip.chunks_exact(4).map(|c| c[3] > 0.0).collect();
            let raster = &raster[v * target.width * target.height * 4..][..target.width * target.height * 4];
            let (loss, grad_pixels) = view_terms(&pixels, &valid, raster, topology, target, targets);
            // pixel = (x / w, y / w)
            let mut grad = vec![0f32; n * 4];
            for (i, g) in grad_pixels.iter().enumerate() {
                if g[0] != 0.0 || g[1] != 0.0 {
                    let c = &clip[i * 4..][..4];
                    let inv_w = 1.0 / c[3];
                    grad[i * 4] = g[0] * inv_w;
                    grad[i * 4 + 1] = g[1] * inv_w;
                    grad[i * 4 + 3] = -(g[0] * c[0] + g[1] * c[1]) * inv_w * inv_w;
                }
            }
            (loss / views as f64, grad.into_iter().map(|x| x / views as f32).collect())
        })
        .collect();
    let loss = results.iter().map(|r| r.0).sum::<f64>();
    (loss, results.into_iter().flat_map(|r| r.1).collect())
}

#[derive(Debug)]
struct SilhouetteBackward;

impl<B: Backend> Backward<B, 1> for SilhouetteBackward {
    /// The gradient with respect to the clip coordinates, computed with the forward.
    type State = FloatTensor<B>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_clip] = ops.parents;
        let upstream = grads.consume::<B>(&ops.node);
        let scale = Floats::of::<B>(&upstream).slice()[0];
        if let Some(node) = node_clip {
            grads.register::<B>(node.id, B::float_mul_scalar(ops.state, scale.into()));
        }
    }
}

impl<B: Backend + SilhouetteBackend, C: CheckpointStrategy> SilhouetteBackend for Autodiff<B, C> {
    fn silhouette_loss(
        clip: FloatTensor<Self>,
        raster: FloatTensor<Self>,
        topology: Arc<Topology>,
        targets: Arc<SilhouetteTargets>,
    ) -> FloatTensor<Self> {
        let raster = raster.into_primitive();
        match SilhouetteBackward.prepare::<C>([clip.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let clip = clip.into_primitive();
                let (dims, device) = (shape::<B>(&clip), clip.device());
                let (c, r) = (Floats::of::<B>(&clip), Floats::of::<B>(&raster));
                let (loss, grad) = loss_and_gradient(c.slice(), &dims, r.slice(), &topology, &targets);
                prep.finish(tensor::<B>(grad, dims, &device), tensor::<B>(vec![loss as f32], vec![1], &device))
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::silhouette_loss(clip.into_primitive(), raster, topology, targets))
            }
        }
    }
}

/// The silhouette loss `[1]` of clip coordinates `[V, N, 4]` against one target per view.
pub fn silhouette_loss(
    clip: Tensor<3>,
    raster: Tensor<4>,
    topology: &Arc<Topology>,
    targets: &Arc<SilhouetteTargets>,
) -> Tensor<1> {
    Tensor::from_dispatch(<burn::backend::Dispatch as SilhouetteBackend>::silhouette_loss(
        clip.into_dispatch(),
        raster.into_dispatch(),
        topology.clone(),
        targets.clone(),
    ))
}
