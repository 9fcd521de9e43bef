//! Linear blend skinning over plain slices, in parallel: the CPU reference of the burn `lbs`
//! operator (each point as `vinecs_kinematics::blend_point` blends it).

use glam::{Affine3A, Vec3};
use rayon::prelude::*;

/// Eq. 1 of the paper: `v_i' = sum_j w_ij G_j v_i`, with `weights` row-major `[N, J]`.
pub fn linear_blend_skinning(vertices: &[Vec3], weights: &[f32], transforms: &[Affine3A]) -> Vec<Vec3> {
    let joints = transforms.len();
    assert_eq!(weights.len(), vertices.len() * joints, "weights must be [N, J]");
    vertices
        .par_iter()
        .zip(weights.par_chunks(joints))
        .map(|(&v, w)| vinecs_kinematics::blend_point(v, w, transforms))
        .collect()
}
