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

    /// `[B, N, C]` -> `[B, N, C]` (vertices: `C = 3`; weights: `C = J`).
    pub fn apply(&self, values: Tensor<3>) -> Tensor<3> {
        let [b, n, c] = values.dims();
        let gathered = values.clone().select(1, self.neighbours.clone()).reshape([b, n, self.valence, c]);
        values - (gathered * self.weights.clone()).sum_dim(2).reshape([b, n, c])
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

/// Smoothness of offsets `d` `[B, N, 3]` of the template's vertices (the template
/// refinement's, `crate::template_refinement`, with `B = 1`, or each frame's motion offsets):
/// `1 / (B N) sum_b sum_i |delta_i(d_b)|^2 / l^2`, the uniform Laplacian of the offsets in units
/// of the mean edge length. It keeps corrections smooth over the surface without pulling the
/// template itself towards a smoother one (the Laplacian of the corrected template would
/// shrink it).
pub fn offset_smoothness_loss(offsets: Tensor<3>, laplacian: &UniformLaplacian) -> Tensor<1> {
    let deltas = laplacian.apply(offsets) / laplacian.edge_length;
    (deltas.clone() * deltas).sum_dim(2).mean()
}

/// Size of the motion offsets `o` `[B, N, 3]`: `1 / (B N) sum_b sum_i c_i |o_bi|^2 / s^2`,
/// with `s` the offset that costs one unit and per-vertex costs `c` `[N]` (1, and more on skin,
/// which does not swing). Nothing but the images asks for an offset, so where they do not
/// (a tight garment, the body) the offsets stay near zero and the skinning explains the frame.
pub fn offset_magnitude_loss(offsets: Tensor<3>, costs: Tensor<1>, scale_meters: f32) -> Tensor<1> {
    let [b, n, _] = offsets.dims();
    let squared = (offsets.clone() * offsets).sum_dim(2).reshape([b, n]) / (scale_meters * scale_meters);
    (squared * costs.reshape([1, n])).mean()
}

/// Smoothness of what learning changed in the weights `[B, N, J]` over the template:
/// `L_ws = 1 / (B N) sum_b sum_i |delta_i(W_b - W^0)|^2`, the uniform Laplacian of the change
/// from the initial weights `W^0` `[N, J]` (not in the paper). The images determine the weights
/// only where the training poses move joints apart; where they do not (a joint the training
/// frames hardly bend, a skirt between the legs), nothing else keeps neighbouring vertices from
/// drifting to different joints, and a test pose that bends there tears the surface. Bone heat
/// is smooth, so a smooth change keeps the weights smooth without pulling them back to it.
pub fn weight_smoothness_loss(weights: Tensor<3>, initial: Tensor<2>, laplacian: &UniformLaplacian) -> Tensor<1> {
    let [n, j] = initial.dims();
    let deltas = laplacian.apply(weights - initial.reshape([1, n, j]));
    (deltas.clone() * deltas).sum_dim(2).mean()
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

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;

    fn device() -> Device {
        vinecs_models::ComputeDevice::default_compiled().burn_device().unwrap()
    }

    fn value(t: Tensor<1>) -> f32 {
        t.into_scalar::<f32>()
    }

    /// A tetrahedron: every vertex's one-ring is the other three.
    fn tetrahedron(scale: f32) -> TriMesh {
        let positions = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
            .map(|p| Vec3::from(p) * scale)
            .to_vec();
        TriMesh { positions, faces: vec![[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], colors: None, normals: None }
    }

    fn posed(mesh: &TriMesh, device: &Device) -> Tensor<3> {
        let values: Vec<f32> = mesh.positions.iter().flat_map(|p| p.to_array()).collect();
        Tensor::from_data(TensorData::new(values, [1, mesh.positions.len(), 3]), device)
    }

    #[test]
    fn rendering_loss_is_the_mean_absolute_colour_difference() {
        let device = device();
        let rendered = Tensor::<2>::from_floats([[0.5, 0.5, 0.5], [1.0, 0.0, 0.0]], &device);
        let captured = Tensor::<2>::from_floats([[0.5, 0.25, 0.5], [0.0, 0.0, 0.5]], &device);
        assert!((value(rendering_loss(rendered, captured)) - 1.75 / 6.0).abs() < 1e-6);
    }

    #[test]
    fn laplacian_is_in_units_of_the_edge_length_and_zero_against_its_own_reference() {
        let device = device();
        let small = tetrahedron(1.0);
        let laplacian = UniformLaplacian::new(&small, &device);
        // delta_i = v_i - mean(others) = (4/3) v_i for a tetrahedron centred at the origin,
        // |v_i|^2 = 3 and the edge length is 2 sqrt(2): (16/9 * 3) / 8 = 2/3.
        assert!((laplacian.edge_length - 8f32.sqrt()).abs() < 1e-5);
        let loss = value(laplacian_loss(posed(&small, &device), None, &laplacian));
        assert!((loss - 2.0 / 3.0).abs() < 1e-5, "{loss}");
        let big = tetrahedron(10.0);
        let scaled = value(laplacian_loss(posed(&big, &device), None, &UniformLaplacian::new(&big, &device)));
        assert!((scaled - loss).abs() < 1e-5, "the loss should not depend on the mesh's scale: {scaled} vs {loss}");
        // The tensor form equals the host form, and a mesh against its own deltas scores zero.
        let host: Vec<f32> = laplacian.apply_host(&small.positions).iter().flat_map(|d| d.to_array()).collect();
        let tensor = laplacian.apply(posed(&small, &device)).into_data().try_into_vec::<f32>().unwrap();
        assert!(host.iter().zip(&tensor).all(|(a, b)| (a - b).abs() < 1e-6));
        let reference = Tensor::from_data(TensorData::new(host, [1, 4, 3]), &device);
        assert!(value(laplacian_loss(posed(&small, &device), Some(reference), &laplacian)).abs() < 1e-10);
    }

    #[test]
    fn weight_smoothness_charges_changes_that_differ_from_the_neighbours() {
        let device = device();
        let laplacian = UniformLaplacian::new(&tetrahedron(1.0), &device);
        let initial = Tensor::<2>::from_floats([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0], [0.25, 0.75]], &device);
        let batch = |w: Tensor<2>| w.reshape([1, 4, 2]).repeat_dim(0, 2);
        // No change, or the same change everywhere: nothing to charge.
        assert_eq!(value(weight_smoothness_loss(batch(initial.clone()), initial.clone(), &laplacian)), 0.0);
        let shifted = initial.clone() + Tensor::<2>::from_floats([[-0.1, 0.1]; 4], &device);
        assert!(value(weight_smoothness_loss(batch(shifted), initial.clone(), &laplacian)).abs() < 1e-12);
        // Vertex 0 alone moves 0.5 of its weight: its delta is (-0.5, 0.5), each other vertex's
        // (1/6, -1/6); (0.5 + 3 * 2/36) / 4 vertices.
        let torn =
            initial.clone() + Tensor::<2>::from_floats([[-0.5, 0.5], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]], &device);
        let loss = value(weight_smoothness_loss(batch(torn), initial, &laplacian));
        assert!((loss - (0.5 + 6.0 / 36.0) / 4.0).abs() < 1e-6, "{loss}");
    }

    #[test]
    fn geodesic_loss_charges_weight_by_the_cubed_relative_distance() {
        let device = device();
        // Two vertices, two joints: vertex 0 at distance 0 / 1 (of max 2) from the joints' sets,
        // vertex 1 at 2 / 0.
        let penalty = geodesic_penalty(&[vec![0.0, 2.0], vec![1.0, 0.0]], 2.0, &device);
        let values = penalty.clone().into_data().try_into_vec::<f32>().unwrap();
        assert_eq!(values, [0.0, 0.125, 1.0, 0.0]);
        let own = Tensor::<3>::from_floats([[[1.0, 0.0], [0.0, 1.0]]], &device);
        assert_eq!(value(geodesic_loss(own, penalty.clone())), 0.0);
        let far = Tensor::<3>::from_floats([[[0.0, 1.0], [1.0, 0.0]]], &device);
        assert!((value(geodesic_loss(far, penalty)) - (0.125 + 1.0) / 2.0).abs() < 1e-6);
    }

    #[test]
    fn part_loss_is_zero_at_the_initial_weights_and_counts_rigid_vertices_only() {
        let device = device();
        let initial = [1.0, 0.0, 0.5, 0.5, 0.0, 1.0];
        assert!(RigidSet::new(&[false, false, false], &initial, 2, &device).is_none());
        let rigid = RigidSet::new(&[true, false, true], &initial, 2, &device).unwrap();
        let at_initial = Tensor::<3>::from_data(TensorData::new(initial.to_vec(), [1, 3, 2]), &device);
        assert_eq!(value(part_loss(at_initial, &rigid)), 0.0);
        // Vertex 1 is not rigid and may change freely; vertex 0 moves 0.25 of its weight.
        let moved = Tensor::<3>::from_floats([[[0.75, 0.25], [0.0, 1.0], [0.0, 1.0]]], &device);
        assert!((value(part_loss(moved, &rigid)) - 2.0 * 0.0625 / 2.0).abs() < 1e-6);
    }
}
