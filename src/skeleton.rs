//! Joint hierarchy, pose vector and forward kinematics, in the capture format's convention:
//! a joint's local transform is `T(offset [+ root translation]) * R(rest) * R(pose)` and its
//! world transform is its parent's world transform times the local one (parents first).

use glam::{Affine3A, Quat, Vec3};
pub use vinecs_kinematics::{axis_angle_to_quat, quat_to_axis_angle};

#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    /// Index of the parent joint; `None` for the root. Parents come before children.
    pub parent: Option<usize>,
    /// Rest translation relative to the parent (world frame for the root).
    pub offset: Vec3,
    /// Rest orientation relative to the parent.
    pub rest_rotation: Quat,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    pub joints: Vec<Joint>,
}

/// One skeletal pose: the root translation t and one local axis-angle rotation per joint
/// (entry 0 is the root rotation alpha, the others are rho).
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub root_translation: Vec3,
    pub rotations: Vec<Vec3>,
}

impl Pose {
    pub fn rest(joint_count: usize) -> Pose {
        Pose { root_translation: Vec3::ZERO, rotations: vec![Vec3::ZERO; joint_count] }
    }

    /// theta = [alpha (3), t (3), rho (3 (J - 1))].
    pub fn to_theta(&self) -> Vec<f32> {
        let mut theta = Vec::with_capacity(3 * self.rotations.len() + 3);
        theta.extend_from_slice(&self.rotations[0].to_array());
        theta.extend_from_slice(&self.root_translation.to_array());
        for r in &self.rotations[1..] {
            theta.extend_from_slice(&r.to_array());
        }
        theta
    }

    /// Inverse of [`Pose::to_theta`]; `None` unless `theta.len() == 3 J + 3` for some J >= 1.
    pub fn from_theta(theta: &[f32]) -> Option<Pose> {
        if theta.len() < 6 || !theta.len().is_multiple_of(3) {
            return None;
        }
        let v = |i: usize| Vec3::new(theta[i], theta[i + 1], theta[i + 2]);
        let mut rotations = vec![v(0)];
        rotations.extend((6..theta.len()).step_by(3).map(v));
        Some(Pose { root_translation: v(3), rotations })
    }
}

impl Skeleton {
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints.iter().enumerate().filter(move |(_, j)| j.parent == Some(joint)).map(|(i, _)| i)
    }

    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// World transform of every joint in `pose`. Panics if the pose's joint count differs;
    /// the capture reader guarantees it for user data.
    pub fn forward_kinematics(&self, pose: &Pose) -> Vec<Affine3A> {
        assert_eq!(pose.rotations.len(), self.joints.len(), "pose and skeleton joint counts differ");
        let joints = self.joints.iter().map(|j| (j.parent, j.offset, j.rest_rotation));
        vinecs_kinematics::forward_kinematics(joints, pose.root_translation, &pose.rotations)
    }

    /// World joint positions in `pose`.
    pub fn joint_positions(&self, pose: &Pose) -> Vec<Vec3> {
        self.forward_kinematics(pose).iter().map(|t| Vec3::from(t.translation)).collect()
    }

    /// Skinning transforms `G_j(theta) G_j(theta_c)^-1` that carry the surface from the
    /// canonical pose `canonical` to `pose` (input of linear blend skinning).
    pub fn skinning_transforms(&self, canonical: &Pose, pose: &Pose) -> Vec<Affine3A> {
        vinecs_kinematics::skinning_transforms(&self.forward_kinematics(canonical), &self.forward_kinematics(pose))
    }

    /// The pose fed to SkinNet: no global translation and no yaw about `up`. The root's
    /// rotation relative to its rest orientation loses its twist about `up` (swing-twist
    /// decomposition); the result is `[alpha' (3), rho (3 (J - 1))]`, zero at rest.
    pub fn normalized_pose(&self, pose: &Pose, up: Vec3) -> Vec<f32> {
        vinecs_kinematics::normalized_pose(self.joints[0].rest_rotation, &pose.rotations, up)
    }

    /// The motion at a frame from the poses of frames `[t, t - 1, t - 2]`
    /// (`vinecs_kinematics::motion_features`: velocity and acceleration of the normalised pose,
    /// and of the root in the heading frame of `t`).
    pub fn motion_features(&self, window: [&Pose; 3], up: Vec3) -> Vec<f32> {
        let frames = window
            .map(|p| vinecs_kinematics::MotionFrame { rotations: &p.rotations, root_translation: p.root_translation });
        vinecs_kinematics::motion_features(self.joints[0].rest_rotation, up, frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Skeleton {
        let joint =
            |name: &str, parent, offset| Joint { name: name.into(), parent, offset, rest_rotation: Quat::IDENTITY };
        Skeleton {
            joints: vec![
                joint("root", None, Vec3::new(0.0, 0.0, 1.0)),
                joint("a", Some(0), Vec3::new(0.0, 0.0, 0.5)),
                joint("b", Some(1), Vec3::new(0.0, 0.0, 0.5)),
            ],
        }
    }

    #[test]
    fn forward_kinematics_rotates_children() {
        let skeleton = chain();
        let mut pose = Pose::rest(3);
        pose.rotations[1] = Vec3::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0);
        pose.root_translation = Vec3::new(1.0, 0.0, 0.0);
        let p = skeleton.joint_positions(&pose);
        assert!((p[1] - Vec3::new(1.0, 0.0, 1.5)).length() < 1e-6);
        // Rotating 90 degrees about x sends the child's +z offset to -y.
        assert!((p[2] - Vec3::new(1.0, -0.5, 1.5)).length() < 1e-6, "{}", p[2]);
    }

    #[test]
    fn theta_round_trip() {
        let pose = Pose { root_translation: Vec3::new(1.0, 2.0, 3.0), rotations: vec![Vec3::X, Vec3::Y, Vec3::Z] };
        let theta = pose.to_theta();
        assert_eq!(theta.len(), 12);
        assert_eq!(&theta[3..6], &[1.0, 2.0, 3.0]);
        assert_eq!(Pose::from_theta(&theta).unwrap(), pose);
        assert!(Pose::from_theta(&theta[..11]).is_none());
    }

    #[test]
    fn normalized_pose_drops_yaw_and_translation_but_keeps_tilt() {
        let skeleton = chain();
        let mut pose = Pose::rest(3);
        pose.rotations[2] = Vec3::new(0.3, 0.0, 0.0);
        let reference = skeleton.normalized_pose(&pose, Vec3::Z);
        let mut yawed = pose.clone();
        yawed.rotations[0] = Vec3::new(0.0, 0.0, 1.1);
        yawed.root_translation = Vec3::new(3.0, -2.0, 0.5);
        let n = skeleton.normalized_pose(&yawed, Vec3::Z);
        for (a, b) in n.iter().zip(&reference) {
            assert!((a - b).abs() < 1e-5, "{n:?} vs {reference:?}");
        }
        let mut tilted = pose.clone();
        // A yaw of 0.9 after a tilt of 0.4 about x keeps exactly the tilt.
        tilted.rotations[0] = quat_to_axis_angle(Quat::from_rotation_z(0.9) * Quat::from_rotation_x(0.4));
        let t = skeleton.normalized_pose(&tilted, Vec3::Z);
        assert!((Vec3::new(t[0], t[1], t[2]) - Vec3::new(0.4, 0.0, 0.0)).length() < 1e-5, "{t:?}");
    }

    #[test]
    fn skinning_transforms_are_identity_for_the_canonical_pose() {
        let skeleton = chain();
        let mut canonical = Pose::rest(3);
        canonical.rotations[1] = Vec3::new(0.2, 0.1, -0.3);
        for g in skeleton.skinning_transforms(&canonical, &canonical) {
            assert!(g.abs_diff_eq(Affine3A::IDENTITY, 1e-6));
        }
    }
}
