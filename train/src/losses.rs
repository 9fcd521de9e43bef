//! The loss terms of Sec. 3.4, one function each. The silhouette loss is the operator of
//! `vinecs_models::ops::silhouette` (DDC); the others are written in burn tensor ops.

use burn::tensor::{Device, Int, Tensor, TensorData};
use vinecs::TriMesh;
use vinecs_models::burn;

/// Eq. 5: L1 between rendered colours `albedo * shadow` and the captured pixels, `[M, 3]`
/// each, averaged over pixels and channels.
pub fn rendering_loss(rendered: Tensor<2>, captured: Tensor<2>) -> Tensor<1> {
    (rendered - captured).abs().mean()
}

/// The uniform Laplacian `delta_i = v_i - mean of v_i's neighbours` as padded neighbour
/// lists, so that it applies to a batch of posed meshes with one gather.
#[derive(Clone, Debug)]
pub struct UniformLaplacian {
    neighbours: Tensor<1, Int>,
    weights: Tensor<4>,
    valence: usize,
    /// Mean edge length of the template: the loss is measured in units of it.
    pub edge_length: f32,
    host: Vec<Vec<u32>>,
}

impl UniformLaplacian {
    pub fn new(template: &TriMesh, device: &Device) -> UniformLaplacian {
        let rings = vinecs::topology::one_ring(template);
        let n = rings.len();
        let valence = rings.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let mut indices = Vec::with_capacity(n * valence);
        let mut weights = Vec::with_capacity(n * valence);
        for (i, ring) in rings.iter().enumerate() {
            for k in 0..valence {
                indices.push(*ring.get(k).unwrap_or(&(i as u32)) as i64);
                weights.push(if k < ring.len() { 1.0 / ring.len() as f32 } else { 0.0 });
            }
        }
        let edges = vinecs::topology::edges(template);
        let p = &template.positions;
        let edge_length =
            edges.iter().map(|&(a, b)| p[a as usize].distance(p[b as usize])).sum::<f32>() / edges.len().max(1) as f32;
        UniformLaplacian {
            neighbours: Tensor::from_data(TensorData::new(indices, [n * valence]), device),
            weights: Tensor::from_data(TensorData::new(weights, [1, n, valence, 1]), device),
            valence,
            edge_length: edge_length.max(1e-9),
            host: rings,
        }
    }

    /// `[B, N, 3]` -> `[B, N, 3]`.
    pub fn apply(&self, vertices: Tensor<3>) -> Tensor<3> {
        let [b, n, _] = vertices.dims();
        let gathered = vertices.clone().select(1, self.neighbours.clone()).reshape([b, n, self.valence, 3]);
        vertices - (gathered * self.weights.clone()).sum_dim(2).reshape([b, n, 3])
    }

    /// The same on the host, for constant reference meshes.
    pub fn apply_host(&self, vertices: &[glam::Vec3]) -> Vec<glam::Vec3> {
        self.host
            .iter()
            .enumerate()
            .map(|(i, ring)| {
                if ring.is_empty() {
                    glam::Vec3::ZERO
                } else {
                    vertices[i] - ring.iter().map(|&j| vertices[j as usize]).sum::<glam::Vec3>() / ring.len() as f32
                }
            })
            .collect()
    }
}

/// Eq. 6: smoothness of the posed meshes `[B, N, 3]` through their uniform Laplacian
/// coordinates, in units of the mean template edge length `l`. With `reference_deltas`
/// (`[B, N, 3]`, the same poses skinned with the initial weights) it penalises the change of
/// the coordinates from those instead of the coordinates themselves:
/// `L_lap = 1 / (B N) sum_b sum_i |delta_i(V_b) - delta_i(V^0_b)|^2 / l^2` (or without `V^0`).
pub fn laplacian_loss(
    posed: Tensor<3>,
    reference_deltas: Option<Tensor<3>>,
    laplacian: &UniformLaplacian,
) -> Tensor<1> {
    let deltas = laplacian.apply(posed);
    let difference = match reference_deltas {
        Some(reference) => deltas - reference,
        None => deltas,
    } / laplacian.edge_length;
    (difference.clone() * difference).sum_dim(2).mean()
}

/// Exponent r of the geodesic regulariser (Eq. 7).
pub const GEODESIC_EXPONENT: i32 = 3;

/// `(d_geo(i, A_j) / d_geomax)^r`, `[N, J]`, from geodesic distances `[J][N]` (Eq. 8's sets
/// A_j are the vertices whose largest initial weight is joint j).
pub fn geodesic_penalty(geodesic: &[Vec<f32>], max_geodesic: f32, device: &Device) -> Tensor<2> {
    let (j, n) = (geodesic.len(), geodesic[0].len());
    let mut values = vec![0f32; n * j];
    for (joint, distances) in geodesic.iter().enumerate() {
        for (i, d) in distances.iter().enumerate() {
            values[i * j + joint] = (d / max_geodesic.max(1e-9)).clamp(0.0, 1.0).powi(GEODESIC_EXPONENT);
        }
    }
    Tensor::from_data(TensorData::new(values, [n, j]), device)
}

/// Eq. 7: weight given to joints geodesically far from a vertex,
/// `L_geo = 1 / (B N) sum_b sum_i sum_j W_bij (d_ij / d_geomax)^r`.
pub fn geodesic_loss(weights: Tensor<3>, penalty: Tensor<2>) -> Tensor<1> {
    let [b, n, j] = weights.dims();
    (weights * penalty.reshape([1, n, j])).sum() / (b * n) as f32
}

/// The rigid skin set R of Eq. 9 with the initial weights of its vertices.
#[derive(Clone, Debug)]
pub struct RigidSet {
    indices: Tensor<1, Int>,
    initial: Tensor<3>,
    pub len: usize,
}

impl RigidSet {
    pub fn new(rigid: &[bool], initial_weights: &[f32], joints: usize, device: &Device) -> Option<RigidSet> {
        let members: Vec<usize> = rigid.iter().enumerate().filter(|(_, r)| **r).map(|(i, _)| i).collect();
        if members.is_empty() {
            return None;
        }
        let initial: Vec<f32> =
            members.iter().flat_map(|&i| initial_weights[i * joints..][..joints].iter().copied()).collect();
        Some(RigidSet {
            indices: Tensor::from_data(
                TensorData::new(members.iter().map(|&i| i as i64).collect::<Vec<_>>(), [members.len()]),
                device,
            ),
            initial: Tensor::from_data(TensorData::new(initial, [1, members.len(), joints]), device),
            len: members.len(),
        })
    }
}

/// Eq. 9: rigid skin vertices (skin whose largest initial weight exceeds u = 0.95) keep
/// their initial weights in every pose: `L_part = 1 / (B |R|) sum_b sum_{i in R} |W_bi - W^0_i|^2`.
pub fn part_loss(weights: Tensor<3>, rigid: &RigidSet) -> Tensor<1> {
    let [b, _, _] = weights.dims();
    let difference = weights.select(1, rigid.indices.clone()) - rigid.initial.clone();
    (difference.clone() * difference).sum() / (b * rigid.len) as f32
}
