//! Joints the training motion does not move against their parents.
//!
//! A joint whose local rotation stays at its canonical value has its parent's skinning
//! transform in every training frame (`G_j G_j(c)^-1 = G_p G_p(c)^-1` when the local transform is
//! constant), so no training image can tell a weight on one from a weight on the other. A
//! network free to split them drifts there, and a test pose that bends the joint shows the
//! drift: a capture whose training frames keep the fingers straight and one knee within 3
//! degrees, with test frames that curl the fingers and bend the knee 66 degrees. Such a joint
//! joins its parent's group: SkinNet learns one correction per group, so within a group the
//! weights keep the initial weights' ratios (`SkinNetConfig::joint_groups`).

use vinecs::skeleton::{Pose, Skeleton, axis_angle_to_quat};

/// Largest angle (degrees) by which joint `joint`'s local rotation departs from its canonical
/// one over `poses`.
fn largest_turn_degrees(joint: usize, canonical: &Pose, poses: &[Pose]) -> f32 {
    let reference = axis_angle_to_quat(canonical.rotations[joint]);
    poses
        .iter()
        .map(|pose| {
            let dot = axis_angle_to_quat(pose.rotations[joint]).dot(reference).abs().min(1.0);
            2.0 * dot.acos().to_degrees()
        })
        .fold(0.0, f32::max)
}

/// Group index of every joint: a joint that turns less than `degrees` against its parent over
/// `poses` (the training frames) is in its parent's group; the others (and the root) start
/// their own. Groups are numbered in joint order, `0..G`.
pub fn joint_groups(skeleton: &Skeleton, canonical: &Pose, poses: &[Pose], degrees: f32) -> Vec<usize> {
    let mut groups = Vec::with_capacity(skeleton.len());
    let mut count = 0;
    for (j, joint) in skeleton.joints.iter().enumerate() {
        let still = joint.parent.filter(|_| largest_turn_degrees(j, canonical, poses) < degrees);
        groups.push(match still {
            Some(parent) => groups[parent],
            None => {
                count += 1;
                count - 1
            }
        });
    }
    groups
}

#[cfg(test)]
mod tests {
    use glam::{Quat, Vec3};
    use vinecs::skeleton::Joint;

    use super::*;

    #[test]
    fn joints_that_do_not_turn_join_their_parents_group() {
        let joint = |parent| Joint { name: String::new(), parent, offset: Vec3::Z, rest_rotation: Quat::IDENTITY };
        let skeleton = Skeleton { joints: vec![joint(None), joint(Some(0)), joint(Some(1)), joint(Some(2))] };
        let canonical =
            Pose { root_translation: Vec3::ZERO, rotations: vec![Vec3::ZERO, Vec3::ZERO, Vec3::X * 0.5, Vec3::ZERO] };
        let mut bent = canonical.clone();
        // Joint 1 bends 30 degrees, joint 2 keeps its canonical bend, joint 3 turns 4 degrees.
        bent.rotations[1] = Vec3::Y * 30f32.to_radians();
        bent.rotations[3] = Vec3::Z * 4f32.to_radians();
        let poses = [canonical.clone(), bent];
        assert_eq!(joint_groups(&skeleton, &canonical, &poses, 10.0), [0, 1, 1, 1]);
        assert_eq!(joint_groups(&skeleton, &canonical, &poses, 3.0), [0, 1, 1, 2]);
        assert_eq!(joint_groups(&skeleton, &canonical, &poses, 0.0), [0, 1, 2, 3]);
    }
}
