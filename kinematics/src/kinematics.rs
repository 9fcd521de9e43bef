//! Forward kinematics and the normalised pose over plain slices, in the capture format's
//! convention: a joint's local transform is `T(offset [+ root translation]) * R(rest) *
//! R(pose)` and its world transform is its parent's world transform times the local one
//! (parents first).

use glam::{Affine3A, Quat, Vec3};

/// Rotation by an axis-angle vector (angle = its length).
pub fn axis_angle_to_quat(v: Vec3) -> Quat {
    let angle = v.length();
    if angle < 1e-12 { Quat::IDENTITY } else { Quat::from_axis_angle(v / angle, angle) }
}

/// Axis-angle vector of a rotation, with angle in [0, pi].
pub fn quat_to_axis_angle(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let (axis, angle) = q.to_axis_angle();
    if angle.abs() < 1e-12 { Vec3::ZERO } else { axis * angle }
}

/// World transform of every joint, for `joints` given as (parent, rest offset, rest
/// rotation), parents first, posed by one local axis-angle rotation per joint and the root
/// translation.
pub fn forward_kinematics(
    joints: impl IntoIterator<Item = (Option<usize>, Vec3, Quat)>,
    root_translation: Vec3,
    rotations: &[Vec3],
) -> Vec<Affine3A> {
    let mut world: Vec<Affine3A> = Vec::with_capacity(rotations.len());
    for (i, (parent, offset, rest_rotation)) in joints.into_iter().enumerate() {
        let translation = match parent {
            None => offset + root_translation,
            Some(_) => offset,
        };
        let rotation = rest_rotation * axis_angle_to_quat(rotations[i]);
        let local = Affine3A::from_rotation_translation(rotation, translation);
        world.push(match parent {
            None => local,
            Some(p) => world[p] * local,
        });
    }
    world
}

/// `G_j(pose) G_j(canonical)^-1` from the joints' world transforms in both poses: carries
/// the template from its canonical pose to the pose (the input of linear blend skinning).
pub fn skinning_transforms(canonical_world: &[Affine3A], posed_world: &[Affine3A]) -> Vec<Affine3A> {
    posed_world.iter().zip(canonical_world).map(|(g, g_c)| *g * g_c.inverse()).collect()
}

/// The character's heading: the twist about `up` of the root's world rotation relative to its
/// rest orientation `root_rest` (swing-twist decomposition), for the root's local rotation
/// `root_rotation` (axis-angle). What [`normalized_pose`] removes.
pub fn heading(root_rest: Quat, root_rotation: Vec3, up: Vec3) -> Quat {
    let up = up.normalize();
    let world_delta = root_rest * axis_angle_to_quat(root_rotation) * root_rest.inverse();
    let axis_part = world_delta.xyz().dot(up) * up;
    let twist = Quat::from_xyzw(axis_part.x, axis_part.y, axis_part.z, world_delta.w);
    if twist.length_squared() < 1e-12 { Quat::IDENTITY } else { twist.normalize() }
}

/// The pose SkinNet takes: no root translation and no yaw about `up`. The root's rotation
/// relative to its rest orientation `root_rest` loses its twist about `up` (swing-twist
/// decomposition of its world rotation); the result is `[alpha' (3), rho (3 (J - 1))]`,
/// zero at rest.
pub fn normalized_pose(root_rest: Quat, rotations: &[Vec3], up: Vec3) -> Vec<f32> {
    let world_delta = root_rest * axis_angle_to_quat(rotations[0]) * root_rest.inverse();
    let without_yaw = heading(root_rest, rotations[0], up).inverse() * world_delta;
    let root = quat_to_axis_angle(root_rest.inverse() * without_yaw * root_rest);
    let mut out = Vec::with_capacity(3 * rotations.len());
    out.extend_from_slice(&root.to_array());
    for r in &rotations[1..] {
        out.extend_from_slice(&r.to_array());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// root at z = 1, then two joints 0.5 above each other.
    fn chain() -> [(Option<usize>, Vec3, Quat); 3] {
        [
            (None, Vec3::Z, Quat::IDENTITY),
            (Some(0), Vec3::Z * 0.5, Quat::IDENTITY),
            (Some(1), Vec3::Z * 0.5, Quat::IDENTITY),
        ]
    }

    #[test]
    fn forward_kinematics_rotates_children() {
        let mut rotations = vec![Vec3::ZERO; 3];
        rotations[1] = Vec3::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0);
        let world = forward_kinematics(chain(), Vec3::X, &rotations);
        let p: Vec<Vec3> = world.iter().map(|t| Vec3::from(t.translation)).collect();
        assert!((p[1] - Vec3::new(1.0, 0.0, 1.5)).length() < 1e-6);
        // Rotating 90 degrees about x sends the child's +z offset to -y.
        assert!((p[2] - Vec3::new(1.0, -0.5, 1.5)).length() < 1e-6, "{}", p[2]);
    }

    #[test]
    fn normalized_pose_drops_yaw_but_keeps_tilt() {
        let mut rotations = vec![Vec3::ZERO, Vec3::ZERO, Vec3::new(0.3, 0.0, 0.0)];
        let reference = normalized_pose(Quat::IDENTITY, &rotations, Vec3::Z);
        rotations[0] = Vec3::new(0.0, 0.0, 1.1);
        let yawed = normalized_pose(Quat::IDENTITY, &rotations, Vec3::Z);
        for (a, b) in yawed.iter().zip(&reference) {
            assert!((a - b).abs() < 1e-5, "{yawed:?} vs {reference:?}");
        }
        // A yaw of 0.9 after a tilt of 0.4 about x keeps exactly the tilt.
        rotations[0] = quat_to_axis_angle(Quat::from_rotation_z(0.9) * Quat::from_rotation_x(0.4));
        let t = normalized_pose(Quat::IDENTITY, &rotations, Vec3::Z);
        assert!((Vec3::new(t[0], t[1], t[2]) - Vec3::new(0.4, 0.0, 0.0)).length() < 1e-5, "{t:?}");
    }

    #[test]
    fn skinning_transforms_are_identity_for_the_canonical_pose() {
        let rotations = [Vec3::ZERO, Vec3::new(0.2, 0.1, -0.3), Vec3::ZERO];
        let world = forward_kinematics(chain(), Vec3::ZERO, &rotations);
        for g in skinning_transforms(&world, &world) {
            assert!(g.abs_diff_eq(Affine3A::IDENTITY, 1e-6));
        }
    }
}
