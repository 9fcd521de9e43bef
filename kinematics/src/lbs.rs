//! Linear blend skinning of one point, the CPU reference of the burn `lbs` operator.

use glam::{Affine3A, Vec3};

/// Eq. 1 of the paper for one point: `v' = sum_j w_j G_j v`, with one weight per transform.
/// Zero weights are skipped (most of a vertex's are), which changes no result.
pub fn blend_point(v: Vec3, weights: &[f32], transforms: &[Affine3A]) -> Vec3 {
    let mut blended = Affine3A::ZERO;
    for (g, &w) in transforms.iter().zip(weights) {
        if w != 0.0 {
            blended.matrix3 += g.matrix3 * w;
            blended.translation += g.translation * w;
        }
    }
    blended.transform_point3(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_point_mixes_the_transforms_by_weight() {
        let shifts = [Affine3A::from_translation(Vec3::X), Affine3A::from_translation(Vec3::Y * 2.0)];
        let p = blend_point(Vec3::Z, &[0.25, 0.75], &shifts);
        assert!((p - Vec3::new(0.25, 1.5, 1.0)).length() < 1e-6, "{p}");
    }
}
