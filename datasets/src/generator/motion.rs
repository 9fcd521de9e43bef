//! Motions for synthetic captures: a character's own clip, or smooth random poses.

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vinecs::{Pose, Skeleton};

/// Amplitude (radians) of bending at an inner joint and at a leaf joint for training poses;
/// novel test poses use [`TEST_RANGE_SCALE`] times more.
const INNER_JOINT_RANGE: f32 = 0.45;
const LEAF_JOINT_RANGE: f32 = 0.25;
/// Twist about the bone's own axis is limited to this fraction of the bending range, as
/// human joints twist far less than they bend.
const TWIST_FRACTION: f32 = 0.3;
pub const TEST_RANGE_SCALE: f32 = 1.4;

/// Smooth random poses: each joint's rotation is a sum of three sinusoids per axis with
/// random frequencies (0.15-0.8 Hz) and phases, bounded by a range that depends on whether the
/// joint is a leaf and shrunk along the bone axis. The root turns slowly and sways slightly.
pub fn random_motion(skeleton: &Skeleton, up: Vec3, frames: usize, fps: f32, seed: u64, range_scale: f32) -> Vec<Pose> {
    let up = up.normalize();
    let side = up.any_orthonormal_vector();
    let front = up.cross(side);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    struct Wave {
        amplitude: Vec3,
        frequency: [[f32; 3]; 3],
        phase: [[f32; 3]; 3],
    }
    let waves: Vec<Wave> = (0..skeleton.len())
        .map(|j| {
            let children: Vec<usize> = skeleton.children(j).collect();
            let range = if children.is_empty() { LEAF_JOINT_RANGE } else { INNER_JOINT_RANGE } * range_scale;
            // Bone axis in the joint's pose frame (after its rest rotation): towards its first child.
            let axis = children.first().map(|&c| skeleton.joints[c].offset.normalize_or_zero()).unwrap_or(Vec3::ZERO);
            let amplitude = Vec3::splat(range) - axis.abs() * range * (1.0 - TWIST_FRACTION);
            let mut draw = || std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(0.15f32..0.8)));
            let frequency = draw();
            let phase =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(0.0f32..std::f32::consts::TAU)));
            Wave { amplitude, frequency, phase }
        })
        .collect();
    let yaw_rate = rng.random_range(-0.6f32..0.6);
    (0..frames)
        .map(|k| {
            let t = k as f32 / fps;
            let mut pose = Pose::rest(skeleton.len());
            for (j, wave) in waves.iter().enumerate() {
                let r = Vec3::from_array(std::array::from_fn(|axis| {
                    let s: f32 = (0..3)
                        .map(|h| (std::f32::consts::TAU * wave.frequency[axis][h] * t + wave.phase[axis][h]).sin())
                        .sum::<f32>()
                        / 3.0;
                    s * wave.amplitude[axis]
                }));
                pose.rotations[j] = if j == 0 { r * 0.3 } else { r };
            }
            // Slow turn about the vertical (world) axis composed onto the root.
            let rest = skeleton.joints[0].rest_rotation;
            let turn = Quat::from_axis_angle(up, yaw_rate * t);
            let root = rest.inverse() * turn * rest * vinecs::skeleton::axis_angle_to_quat(pose.rotations[0]);
            pose.rotations[0] = vinecs::skeleton::quat_to_axis_angle(root);
            pose.root_translation = 0.03 * ((0.7 * t).sin() * side + (0.5 * t).cos() * front);
            pose
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinecs::skeleton::Joint;

    fn skeleton() -> Skeleton {
        let joint = |parent, offset| Joint { name: String::new(), parent, offset, rest_rotation: Quat::IDENTITY };
        Skeleton { joints: vec![joint(None, Vec3::Z), joint(Some(0), Vec3::Z * 0.3), joint(Some(1), Vec3::Z * 0.3)] }
    }

    #[test]
    fn random_motion_is_repeatable_smooth_and_bounded() {
        let s = skeleton();
        let a = random_motion(&s, Vec3::Z, 48, 24.0, 7, 1.0);
        assert_eq!(a, random_motion(&s, Vec3::Z, 48, 24.0, 7, 1.0));
        assert_ne!(a, random_motion(&s, Vec3::Z, 48, 24.0, 8, 1.0));
        for pair in a.windows(2) {
            for (r0, r1) in pair[0].rotations.iter().zip(&pair[1].rotations).skip(1) {
                assert!((*r1 - *r0).length() < 0.2, "jump between frames");
            }
        }
        for pose in &a {
            assert!(pose.rotations[2].abs().max_element() <= LEAF_JOINT_RANGE + 1e-5);
            // Joint 1's bone runs along z: its twist (z) is limited.
            assert!(pose.rotations[1].z.abs() <= INNER_JOINT_RANGE * TWIST_FRACTION + 1e-5);
        }
    }
}
