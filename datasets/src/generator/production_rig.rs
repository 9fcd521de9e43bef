//! A production-like rig of a character: the same surface motion on a skeleton that looks like
//! the rigs users bring (Skeletool's one-axis chains, Mixamo's and motion capture's helper
//! joints), so that a benchmark holds an awkward skeleton whose truth is known.
//!
//! Every joint `j` of the plain skeleton becomes, at the same place:
//! `j_t` (the offset and rest orientation; never rotates) -> `j_rz` -> `j_rx` -> `j_ry` (one
//! axis each: the pose rotation as Z-X-Y Euler angles) -> `jScale` (never moves), and `j`'s
//! children hang on `jScale`. The root chain starts with a `GlobalScale` joint, so the root
//! itself never rotates and its yaw lives on `Root_rz` / `Root_rx` / `Root_ry`. A joint with
//! one child gets a `jTwist` helper half way along the bone, turning with half the child's
//! twist about the bone (as twist bones do), and each leaf an end effector `jEE`; neither carries
//! weight. The character's weights move to `j_ry`, whose transform is the plain joint's, so
//! the posed surface is exactly the plain rig's.

use glam::{EulerRot, Quat, Vec3};
use vinecs::skeleton::{Joint, Pose, Skeleton, axis_angle_to_quat};

use crate::Character;

/// Which skeleton a generated capture carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RigStyle {
    /// The character's own skeleton.
    #[default]
    Plain,
    /// [`ProductionRig`]: one-axis chains, scale, twist and end-effector joints.
    Production,
}

/// Where the joints of one plain joint went.
#[derive(Clone, Copy, Debug)]
struct Chain {
    /// `j_rz`, `j_rx`, `j_ry`.
    axes: [usize; 3],
    /// `jTwist`, with the plain child whose twist it follows and the bone axis in `j`'s frame.
    twist: Option<(usize, usize, Vec3)>,
}

/// The production-like rig of a plain skeleton (see the module documentation).
#[derive(Clone, Debug)]
pub struct ProductionRig {
    pub skeleton: Skeleton,
    plain_joints: usize,
    chains: Vec<Chain>,
}

/// Angle of the twist of `rotation` about `axis` (unit): swing-twist decomposition.
fn twist_angle(rotation: Quat, axis: Vec3) -> f32 {
    let projected = rotation.xyz().dot(axis);
    2.0 * projected.atan2(rotation.w)
}

impl ProductionRig {
    pub fn new(plain: &Skeleton) -> ProductionRig {
        let mut joints: Vec<Joint> = Vec::new();
        let mut push = |name: String, parent: Option<usize>, offset: Vec3, rest_rotation: Quat| {
            joints.push(Joint { name, parent, offset, rest_rotation });
            joints.len() - 1
        };
        // The joint each plain joint's children hang on.
        let mut attach = vec![0usize; plain.len()];
        let mut chains = Vec::with_capacity(plain.len());
        for (j, joint) in plain.joints.iter().enumerate() {
            let parent = joint.parent.map(|p| attach[p]);
            let name = &joint.name;
            let mut top = push(format!("{name}_t"), parent, joint.offset, joint.rest_rotation);
            if parent.is_none() {
                top = push("GlobalScale".into(), Some(top), Vec3::ZERO, Quat::IDENTITY);
            }
            let z = push(format!("{name}_rz"), Some(top), Vec3::ZERO, Quat::IDENTITY);
            let x = push(format!("{name}_rx"), Some(z), Vec3::ZERO, Quat::IDENTITY);
            let y = push(format!("{name}_ry"), Some(x), Vec3::ZERO, Quat::IDENTITY);
            attach[j] = push(format!("{name}Scale"), Some(y), Vec3::ZERO, Quat::IDENTITY);
            chains.push(Chain { axes: [z, x, y], twist: None });
        }
        for (j, joint) in plain.joints.iter().enumerate() {
            let children: Vec<usize> = plain.children(j).collect();
            let name = &joint.name;
            match children.as_slice() {
                [] => {
                    // Past the leaf, along its bone (or up for a lone root).
                    let direction = if joint.parent.is_some() { joint.offset } else { Vec3::Z * 0.1 };
                    let offset = joint.rest_rotation.inverse() * direction * 0.5;
                    push(format!("{name}EE"), Some(attach[j]), offset, Quat::IDENTITY);
                }
                [child] => {
                    let bone = plain.joints[*child].offset;
                    if bone.length() > 1e-6 {
                        let t = push(format!("{name}Twist"), Some(attach[j]), bone * 0.5, Quat::IDENTITY);
                        chains[j].twist = Some((t, *child, bone.normalize()));
                    }
                }
                _ => {}
            }
        }
        ProductionRig { skeleton: Skeleton { joints }, plain_joints: plain.len(), chains }
    }

    /// The plain pose on this rig: the same world transform of every plain joint.
    pub fn pose(&self, plain: &Skeleton, pose: &Pose) -> Pose {
        assert_eq!(pose.rotations.len(), self.plain_joints, "pose of another skeleton");
        let mut rotations = vec![Vec3::ZERO; self.skeleton.len()];
        for (j, chain) in self.chains.iter().enumerate() {
            let (z, x, y) = axis_angle_to_quat(pose.rotations[j]).to_euler(EulerRot::ZXY);
            let [jz, jx, jy] = chain.axes;
            (rotations[jz], rotations[jx], rotations[jy]) = (Vec3::Z * z, Vec3::X * x, Vec3::Y * y);
            if let Some((twist, child, axis)) = chain.twist {
                // The child's pose rotation acts in its rest frame; its bone axis is `axis` in ours.
                let rest = plain.joints[child].rest_rotation;
                let angle = twist_angle(axis_angle_to_quat(pose.rotations[child]), rest.inverse() * axis);
                rotations[twist] = axis * 0.5 * angle;
            }
        }
        Pose { root_translation: pose.root_translation, rotations }
    }

    /// `[N, J_plain]` weights as `[N, J]` on this rig: each plain joint's on its `j_ry`.
    pub fn weights(&self, plain: &[f32]) -> Vec<f32> {
        let (jp, j) = (self.plain_joints, self.skeleton.len());
        let mut out = vec![0f32; plain.len() / jp * j];
        for (row, weights) in out.chunks_mut(j).zip(plain.chunks(jp)) {
            for (chain, &w) in self.chains.iter().zip(weights) {
                row[chain.axes[2]] = w;
            }
        }
        out
    }

    /// `character` on this rig: its skeleton, weights and bind pose (its clips stay the plain
    /// rig's: sample them on `character` and map the poses with [`ProductionRig::pose`]).
    pub fn character(&self, character: &Character) -> Character {
        let mut rigged = character.clone();
        rigged.bind_pose = self.pose(&character.skeleton, &character.bind_pose);
        rigged.skeleton = self.skeleton.clone();
        rigged.weights = self.weights(&character.weights);
        rigged
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::motion::random_motion;

    #[test]
    fn the_production_rig_moves_the_plain_joints_exactly() {
        let character = crate::default_capture::cesium_man().unwrap();
        let plain = &character.skeleton;
        let rig = ProductionRig::new(plain);
        let j = rig.skeleton.len();
        assert!(j > 5 * plain.len(), "{j} joints");
        let names: Vec<&str> = rig.skeleton.joints.iter().map(|j| j.name.as_str()).collect();
        assert!(names.contains(&"GlobalScale") && names.iter().any(|n| n.ends_with("Twist")));
        assert!(names.iter().any(|n| n.ends_with("EE")));
        for pose in random_motion(plain, Vec3::Z, 12, 24.0, 3, 1.3) {
            let expected = plain.skinning_transforms(&character.bind_pose, &pose);
            let rigged_pose = rig.pose(plain, &pose);
            let rigged = rig.skeleton.skinning_transforms(&rig.pose(plain, &character.bind_pose), &rigged_pose);
            for (p, chain) in rig.chains.iter().enumerate() {
                let got = rigged[chain.axes[2]];
                assert!(
                    got.abs_diff_eq(expected[p], 1e-4),
                    "joint {}: {got:?} vs {:?}",
                    plain.joints[p].name,
                    expected[p]
                );
            }
            // The root's rotation moved onto one-axis joints, so the root itself never turns.
            assert_eq!(rigged_pose.rotations[0], Vec3::ZERO);
            let moving = rigged_pose.rotations.iter().filter(|r| r.length() > 1e-6).count();
            assert!(moving > 2 * plain.len(), "{moving} moving joints");
        }
        let weights = rig.weights(&character.weights);
        assert_eq!(weights.len(), character.mesh.vertex_count() * j);
        let rows_sum_to_one = weights.chunks(j).all(|row| (row.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        assert!(rows_sum_to_one);
    }
}
