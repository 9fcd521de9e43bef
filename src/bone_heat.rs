//! Initial skinning weights by bone heat (Baran and Popovic 2007, "Automatic rigging and
//! animation of 3D characters", the Pinocchio method).
//!
//! Bones run from each joint to each of its children. Pinocchio gives leaf joints no bone, but
//! real rigs hang whole body parts on leaf joints (CesiumMan's head, hands and feet: 55% of its
//! vertices), so by default a leaf joint gets a bone that continues its parent bone's direction
//! to 90% of the way to the surface (an Embree ray cast from the joint), unless it is a helper
//! beside a real bone. Production rigs put several joints at one place (one-axis chains,
//! scale and offset joints, `crate::skinning_joints`): those make no point-sized bones. Each vertex
//! is heated by its nearest bone whose closest point it can see (the segment between them is
//! not blocked by the mesh, tested with Embree), with `H_ii = c / d_i^2`. For every bone `b`
//! the weights solve `(-Delta + H) w_b = H p_b` with the area-weighted cotangent Laplacian,
//! written symmetric as `(L + M H) w_b = M H p_b`; one sparse Cholesky factorisation serves all
//! bones. A joint's weight is the sum over its bones; rows are then normalised.
//!
//! Parts that no bone reaches still get sensible weights: a vertex without a visible bone is
//! filled by the diffusion itself when its connected component has heated vertices; a whole
//! component without any (a garment whose bones are all hidden, a marching-cubes island) copies
//! the weights of the nearest vertex of a solved component.

use glam::Vec3;
use rayon::prelude::*;

use crate::laplacian::{FactorError, SpdSolver, add_diagonal, cotangent_laplacian_clamped, lumped_mass};
use crate::mesh::TriMesh;
use crate::raycast::RayScene;
use crate::skeleton::Skeleton;
use crate::skinning_joints::same_place_tolerance;
use crate::topology::connected_components;

/// Pinocchio's heat constant `c` in `H_ii = c / d_i^2`.
const HEAT: f64 = 1.0;
/// Bones within this factor of the nearest visible bone's distance share the vertex equally.
const TIE_TOLERANCE: f32 = 1.0001;

/// How each vertex got its weights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BoneHeatReport {
    /// Heated directly: the vertex sees its nearest bone.
    pub heated: usize,
    /// No visible bone, weights diffused from heated vertices of its component.
    pub diffused: usize,
    /// Its whole component saw no bone; weights copied from the nearest solved vertex.
    pub transferred: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum BoneHeatError {
    #[error("the skeleton has no bones (no joint has a child)")]
    NoBones,
    #[error("no vertex can see any bone: is the skeleton inside the mesh?")]
    NothingVisible,
    #[error(transparent)]
    Factor(#[from] FactorError),
}

/// A bone: the segment from a joint to one of its children, owned by the joint.
#[derive(Clone, Copy, Debug)]
pub struct Bone {
    pub joint: usize,
    pub start: Vec3,
    pub end: Vec3,
}

/// Fraction of the distance from a leaf joint to the surface that its bone covers.
const LEAF_REACH: f32 = 0.9;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoneHeatOptions {
    /// Give leaf joints a bone towards the surface (see the module documentation).
    pub leaf_bones: bool,
}

impl Default for BoneHeatOptions {
    fn default() -> Self {
        BoneHeatOptions { leaf_bones: true }
    }
}

/// Bones of `skeleton` with joint positions `joints` (for example in the canonical pose):
/// one per parent-child pair, owned by the parent, and with `leaf_bones` one per leaf joint.
/// Joints at one place (within [`same_place_tolerance`]: one-axis chains, prismatic offsets)
/// make no bone, since a point-sized bone ties with the real bone that starts there and
/// splits its vertices between the chain's members; a helper leaf beside a real bone makes
/// none ([`helper_leaves`]).
pub fn bones(skeleton: &Skeleton, joints: &[Vec3], scene: &RayScene, options: &BoneHeatOptions) -> Vec<Bone> {
    let tolerance = same_place_tolerance(skeleton);
    let helper = helper_leaves(skeleton, joints, tolerance);
    let mut bones: Vec<Bone> = skeleton
        .joints
        .iter()
        .enumerate()
        .filter_map(|(child, j)| {
            let parent = j.parent?;
            ((joints[child] - joints[parent]).length() > tolerance && !helper[child]).then(|| Bone {
                joint: parent,
                start: joints[parent],
                end: joints[child],
            })
        })
        .collect();
    if options.leaf_bones {
        for (leaf, joint) in skeleton.joints.iter().enumerate() {
            if joint.parent.is_none() || helper[leaf] || skeleton.children(leaf).next().is_some() {
                continue;
            }
            // The bone continues the last bone above the leaf (a leaf at its parent's place
            // continues the one above).
            let mut above = joint.parent;
            while let Some(a) = above.filter(|&a| (joints[leaf] - joints[a]).length() <= tolerance) {
                above = skeleton.joints[a].parent;
            }
            let Some(above) = above else { continue };
            let direction = (joints[leaf] - joints[above]).normalize_or_zero();
            if direction == Vec3::ZERO {
                continue;
            }
            let hit = scene.closest_hits(&[(joints[leaf], direction)], 0.0, f32::INFINITY)[0];
            let reach = hit.map_or((joints[leaf] - joints[above]).length(), |h| LEAF_REACH * h.t);
            bones.push(Bone { joint: leaf, start: joints[leaf], end: joints[leaf] + direction * reach });
        }
    }
    bones
}

/// Leaves beside a real bone (a sibling farther than `tolerance` from their parent): helpers
/// such as twist or roll bones half way along a limb. They make no bone: one towards them runs
/// along the real bone, and one continuing them would run down the limb and take the next
/// part's vertices.
fn helper_leaves(skeleton: &Skeleton, joints: &[Vec3], tolerance: f32) -> Vec<bool> {
    (0..skeleton.len())
        .map(|leaf| {
            let Some(parent) = skeleton.joints[leaf].parent else { return false };
            skeleton.children(leaf).next().is_none()
                && skeleton
                    .children(parent)
                    .any(|sibling| sibling != leaf && (joints[sibling] - joints[parent]).length() > tolerance)
        })
        .collect()
}

fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 { ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    a + d * t
}

/// Dense `[N, J]` bone-heat weights for `mesh` (posed like `joints`) and a report of how each
/// vertex got them.
pub fn bone_heat_weights(
    mesh: &TriMesh,
    scene: &RayScene,
    skeleton: &Skeleton,
    joints: &[Vec3],
    options: &BoneHeatOptions,
) -> Result<(Vec<f32>, BoneHeatReport), BoneHeatError> {
    let bones = bones(skeleton, joints, scene, options);
    if bones.is_empty() {
        return Err(BoneHeatError::NoBones);
    }
    let n = mesh.vertex_count();
    let joint_count = skeleton.len();

    // Nearest visible bone(s) of every vertex: test bones in order of distance until one is
    // visible; ties within the tolerance share the vertex.
    let nearest: Vec<Option<(f32, Vec<usize>)>> = mesh
        .positions
        .par_iter()
        .map(|&p| {
            let mut order: Vec<(f32, usize, Vec3)> = bones
                .iter()
                .enumerate()
                .map(|(b, bone)| {
                    let q = closest_on_segment(p, bone.start, bone.end);
                    ((q - p).length(), b, q)
                })
                .collect();
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
            let segments: Vec<(Vec3, Vec3)> = order.iter().map(|&(_, _, q)| (p, q)).collect();
            let blocked = scene.segments_blocked(&segments);
            let first = blocked.iter().position(|&b| !b)?;
            let d = order[first].0.max(1e-6);
            let ties = order
                .iter()
                .zip(&blocked)
                .filter(|(o, bl)| !**bl && o.0 <= d * TIE_TOLERANCE)
                .map(|(o, _)| o.1)
                .collect();
            Some((d, ties))
        })
        .collect();
    if nearest.iter().all(Option::is_none) {
        return Err(BoneHeatError::NothingVisible);
    }

    let (component, component_count) = connected_components(mesh);
    let mut component_heated = vec![false; component_count];
    for (v, near) in nearest.iter().enumerate() {
        component_heated[component[v] as usize] |= near.is_some();
    }

    // (L + M H) w = M H p. Vertices of components without any heat get an identity row
    // (w = 0) and are filled by transfer afterwards.
    let laplacian = cotangent_laplacian_clamped(mesh);
    let mass = lumped_mass(mesh);
    let mean_mass = mass.iter().sum::<f64>() / n as f64;
    let diagonal: Vec<f64> = (0..n)
        .map(|v| match &nearest[v] {
            Some((d, _)) => mass[v] * HEAT / (*d as f64 * *d as f64),
            None if component_heated[component[v] as usize] => 0.0,
            None => mean_mass,
        })
        .collect();
    let solver = SpdSolver::new(&add_diagonal(&laplacian, &diagonal))?;
    let mut columns: Vec<Vec<f64>> = (0..bones.len()).map(|_| vec![0.0; n]).collect();
    for (v, near) in nearest.iter().enumerate() {
        if let Some((_, ties)) = near {
            for &b in ties {
                columns[b][v] = diagonal[v] / ties.len() as f64;
            }
        }
    }
    solver.solve_columns(&mut columns);

    let mut weights = vec![0f32; n * joint_count];
    for (b, column) in columns.iter().enumerate() {
        let joint = bones[b].joint;
        for v in 0..n {
            weights[v * joint_count + joint] += column[v].max(0.0) as f32;
        }
    }
    let mut report = BoneHeatReport::default();
    let mut solved = vec![false; n];
    for v in 0..n {
        let row = &mut weights[v * joint_count..][..joint_count];
        let sum: f32 = row.iter().sum();
        if component_heated[component[v] as usize] && sum > 1e-8 {
            row.iter_mut().for_each(|w| *w /= sum);
            solved[v] = true;
            if nearest[v].is_some() {
                report.heated += 1;
            } else {
                report.diffused += 1;
            }
        }
    }
    transfer_from_nearest_solved(mesh, &solved, &mut weights, joint_count);
    report.transferred = n - report.heated - report.diffused;
    Ok((weights, report))
}

/// Copies each unsolved vertex's weights from the nearest solved vertex (Euclidean).
fn transfer_from_nearest_solved(mesh: &TriMesh, solved: &[bool], weights: &mut [f32], joint_count: usize) {
    let sources: Vec<usize> = (0..solved.len()).filter(|&v| solved[v]).collect();
    let targets: Vec<usize> = (0..solved.len()).filter(|&v| !solved[v]).collect();
    if targets.is_empty() {
        return;
    }
    let mut tree: kiddo::KdTree<f32, 3> = kiddo::KdTree::with_capacity(sources.len());
    for &s in &sources {
        tree.add(&mesh.positions[s].to_array(), s as u64);
    }
    let nearest: Vec<usize> = targets
        .par_iter()
        .map(|&t| tree.nearest_one::<kiddo::SquaredEuclidean>(&mesh.positions[t].to_array()).item as usize)
        .collect();
    for (&t, &s) in targets.iter().zip(&nearest) {
        let row: Vec<f32> = weights[s * joint_count..][..joint_count].to_vec();
        weights[t * joint_count..][..joint_count].copy_from_slice(&row);
    }
}

/// The joint with the largest weight in every row of `[N, J]` weights.
pub fn argmax_joints(weights: &[f32], joint_count: usize) -> Vec<usize> {
    weights
        .chunks(joint_count)
        .map(|row| row.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(j, _)| j))
        .collect()
}
