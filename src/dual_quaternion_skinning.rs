//! Dual quaternion skinning (Kavan et al. 2007, "Skinning with Dual Quaternions"): blends the
//! joints' rigid transforms as unit dual quaternions instead of matrices. Its results are no
//! linear blend of the joint transforms, so no static LBS weights reproduce them: the
//! generator uses it for ground truth that needs pose-dependent weights.

use glam::{Affine3A, Quat, Vec3};
use rayon::prelude::*;

/// A unit dual quaternion `real + eps dual`: rotation `real`, translation
/// `t = 2 dual conj(real)`.
#[derive(Clone, Copy, Debug)]
struct DualQuat {
    real: Quat,
    dual: Quat,
}

impl DualQuat {
    /// From a rigid transform (the rotation part is orthonormalised).
    fn from_affine(transform: &Affine3A) -> DualQuat {
        let real = Quat::from_mat3a(&transform.matrix3).normalize();
        let t = transform.translation;
        let dual = Quat::from_xyzw(t.x, t.y, t.z, 0.0) * real * 0.5;
        DualQuat { real, dual }
    }

    fn transform_point(&self, p: Vec3) -> Vec3 {
        let t = self.dual * self.real.conjugate() * 2.0;
        self.real * p + Vec3::new(t.x, t.y, t.z)
    }
}

/// `v_i' = DQ(sum_j w_ij q_j) v_i` with `weights` row-major `[N, J]` and rigid joint
/// transforms; each joint's quaternion is flipped into the hemisphere of the vertex's
/// strongest joint first (antipodal quaternions are the same rotation).
pub fn dual_quaternion_skinning(vertices: &[Vec3], weights: &[f32], transforms: &[Affine3A]) -> Vec<Vec3> {
    let joints = transforms.len();
    assert_eq!(weights.len(), vertices.len() * joints, "weights must be [N, J]");
    let quats: Vec<DualQuat> = transforms.iter().map(DualQuat::from_affine).collect();
    vertices
        .par_iter()
        .zip(weights.par_chunks(joints))
        .map(|(&v, w)| {
            let pivot = (0..joints).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
            let reference = quats[pivot].real;
            let (mut real, mut dual) = (Quat::from_xyzw(0.0, 0.0, 0.0, 0.0), Quat::from_xyzw(0.0, 0.0, 0.0, 0.0));
            for (q, &wj) in quats.iter().zip(w) {
                if wj != 0.0 {
                    let s = if q.real.dot(reference) < 0.0 { -wj } else { wj };
                    real += q.real * s;
                    dual += q.dual * s;
                }
            }
            let norm = real.length();
            if norm < 1e-12 {
                return v;
            }
            DualQuat { real: real * (1.0 / norm), dual: dual * (1.0 / norm) }.transform_point(v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lbs::linear_blend_skinning;

    #[test]
    fn one_joint_is_its_rigid_transform_and_blends_keep_length() {
        let a = Affine3A::from_rotation_translation(Quat::from_rotation_z(1.2), Vec3::new(0.3, -0.1, 0.2));
        let b = Affine3A::from_rotation_translation(Quat::from_rotation_x(-0.7), Vec3::new(-0.2, 0.4, 0.0));
        let v = [Vec3::new(0.1, 0.5, -0.3)];
        let rigid = dual_quaternion_skinning(&v, &[1.0, 0.0], &[a, b]);
        assert!((rigid[0] - a.transform_point3(v[0])).length() < 1e-5);
        // A 50/50 blend of two rotations about the origin: DQS keeps the distance to the
        // origin (no candy-wrapper collapse), LBS shrinks it.
        let (ra, rb) =
            (Affine3A::from_quat(Quat::from_rotation_z(1.5)), Affine3A::from_quat(Quat::from_rotation_z(-1.5)));
        let p = [Vec3::new(1.0, 0.0, 0.0)];
        let dqs = dual_quaternion_skinning(&p, &[0.5, 0.5], &[ra, rb]);
        let lbs = linear_blend_skinning(&p, &[0.5, 0.5], &[ra, rb]);
        assert!((dqs[0].length() - 1.0).abs() < 1e-5, "{}", dqs[0]);
        assert!(lbs[0].length() < 0.1, "{}", lbs[0]);
    }
}
