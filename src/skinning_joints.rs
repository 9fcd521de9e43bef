//! Which joints of a production rig a surface can be bound to.
//!
//! Real rigs spread one anatomical joint over several joints at one place: Skeletool's
//! one-axis chains (`Spine4_ry -> Spine4_rz -> Spine4_rx`), prismatic offsets, scale joints,
//! the chain of a glTF node hierarchy. A weight on an inner member of such a chain turns the
//! surface by part of the joint's rotation only (a vertex on `Spine4_rz` follows the spine's
//! twist but not its bend), which no skin does, yet such blends can explain a few hundred
//! training silhouettes and then fail on new poses. The joint a body part hangs on is where the
//! next bone starts: a skinning joint is one with a child at another place, or a leaf (end
//! effectors, twist and helper bones). Everything else rotates the skinning joints below it.

use crate::skeleton::Skeleton;

/// Fraction of the median bone length below which two joints count as one place: a 1 mm
/// prismatic offset is not a bone, a 2 cm finger segment is.
const SAME_PLACE_FRACTION: f32 = 0.05;

/// Offsets shorter than this (in the skeleton's units) are one place: a twentieth of the
/// median non-zero offset.
pub fn same_place_tolerance(skeleton: &Skeleton) -> f32 {
    let mut lengths: Vec<f32> = skeleton
        .joints
        .iter()
        .filter(|j| j.parent.is_some())
        .map(|j| j.offset.length())
        .filter(|&l| l > 1e-9 && l.is_finite())
        .collect();
    if lengths.is_empty() {
        return 0.0;
    }
    lengths.sort_by(f32::total_cmp);
    SAME_PLACE_FRACTION * lengths[lengths.len() / 2]
}

/// `true` for every joint a vertex may be bound to: leaves, and joints with a child farther
/// than [`same_place_tolerance`]. A plain one-joint-per-bone skeleton gets `true` everywhere.
pub fn skinning_joints(skeleton: &Skeleton) -> Vec<bool> {
    let tolerance = same_place_tolerance(skeleton);
    let mut has_children = vec![false; skeleton.len()];
    let mut has_bone = vec![false; skeleton.len()];
    for joint in &skeleton.joints {
        if let Some(p) = joint.parent {
            has_children[p] = true;
            has_bone[p] |= joint.offset.length() > tolerance;
        }
    }
    has_children.iter().zip(&has_bone).map(|(&children, &bone)| bone || !children).collect()
}

#[cfg(test)]
mod tests {
    use glam::{Quat, Vec3};

    use super::*;
    use crate::skeleton::Joint;

    fn joint(name: &str, parent: Option<usize>, offset: Vec3) -> Joint {
        Joint { name: name.into(), parent, offset, rest_rotation: Quat::IDENTITY }
    }

    #[test]
    fn inner_members_of_one_axis_chains_are_not_skinning_joints() {
        let skeleton = Skeleton {
            joints: vec![
                joint("hips_ry", None, Vec3::new(0.0, 0.0, 1.0)),
                joint("hips_rx", Some(0), Vec3::ZERO),
                joint("spine_t", Some(1), Vec3::new(0.0, 0.0, 0.3)),
                joint("spine_t2", Some(2), Vec3::new(0.0, 0.0, 0.001)),
                joint("spine_r", Some(3), Vec3::ZERO),
                joint("head", Some(4), Vec3::new(0.0, 0.0, 0.3)),
                joint("leg", Some(1), Vec3::new(0.1, 0.0, -0.4)),
                joint("leg_scale", Some(6), Vec3::ZERO),
            ],
        };
        assert!((same_place_tolerance(&skeleton) - 0.015).abs() < 1e-6);
        let names: Vec<&str> = skinning_joints(&skeleton)
            .iter()
            .zip(&skeleton.joints)
            .filter(|(s, _)| **s)
            .map(|(_, j)| j.name.as_str())
            .collect();
        // The leaf `leg_scale` stands for the leg, whose only child is at its own place.
        assert_eq!(names, ["hips_rx", "spine_r", "head", "leg_scale"]);
    }
}
