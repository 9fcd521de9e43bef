//! The motion a garment's swing depends on, as DDC (Habermann et al., Real-time Deep Dynamic
//! Characters, 2021) feeds it to its deformation networks: a window of three frames of
//! skeletal motion with the root made heading-invariant, so that the window carries velocity
//! and acceleration but not where the character stands or faces.

use glam::{Quat, Vec3};

use crate::kinematics::{heading, normalized_pose};

/// One frame of a skeletal motion: every joint's local rotation (axis-angle) and the root's
/// translation.
#[derive(Clone, Copy, Debug)]
pub struct MotionFrame<'a> {
    pub rotations: &'a [Vec3],
    pub root_translation: Vec3,
}

/// The groups of [`motion_features`]'s values, in order, with their lengths for `joints`
/// joints: each is scaled as one (its values share a unit).
pub fn motion_groups(joints: usize) -> [usize; 5] {
    [3 * joints, 3 * joints, 3, 3, 2]
}

/// Length of [`motion_features`] for `joints` joints.
pub fn motion_feature_count(joints: usize) -> usize {
    motion_groups(joints).iter().sum()
}

/// The frame `index` of `clip` and the two before it, the window [`motion_features`] takes: a
/// clip's first frames repeat its first (`[c0, c0, c0]`, `[c1, c0, c0]`, `[c2, c1, c0]`, ...).
pub fn clip_window<T>(clip: &[T], index: usize) -> [&T; 3] {
    [&clip[index], &clip[index.saturating_sub(1)], &clip[index.saturating_sub(2)]]
}

/// The motion at frame `t` from the frames `[t, t - 1, t - 2]` (a clip's first frames repeat
/// its frame 0): per frame, `6 J + 8` values in the groups of [`motion_groups`]:
/// 1. the normalised pose's velocity `n_t - n_{t-1}` (per frame, `3 J`),
/// 2. its acceleration `n_t - 2 n_{t-1} + n_{t-2}` (`3 J`),
/// 3. the root's velocity `H_t^-1 (p_t - p_{t-1})` in the heading frame `H_t` of frame `t`
///    (metres per frame),
/// 4. its acceleration `H_t^-1 (p_t - 2 p_{t-1} + p_{t-2})`,
/// 5. the heading's rate of turn about `up` and its change (radians per frame).
///
/// Turning the whole motion about `up`, or moving it, changes none of them; a still motion
/// gives zeros.
pub fn motion_features(root_rest: Quat, up: Vec3, window: [MotionFrame; 3]) -> Vec<f32> {
    let up = up.normalize();
    let normalized = window.map(|f| normalized_pose(root_rest, f.rotations, up));
    let headings = window.map(|f| heading(root_rest, f.rotations[0], up));
    let [p0, p1, p2] = window.map(|f| f.root_translation);
    let to_heading = headings[0].inverse();
    let turn = |from: Quat, to: Quat| {
        let (axis, angle) = (from.inverse() * to).to_axis_angle();
        let angle = if angle > std::f32::consts::PI { angle - std::f32::consts::TAU } else { angle };
        angle * axis.dot(up).signum()
    };
    let (rate, earlier_rate) = (turn(headings[1], headings[0]), turn(headings[2], headings[1]));
    let j = window[0].rotations.len();
    let mut out = Vec::with_capacity(motion_feature_count(j));
    out.extend((0..3 * j).map(|i| normalized[0][i] - normalized[1][i]));
    out.extend((0..3 * j).map(|i| normalized[0][i] - 2.0 * normalized[1][i] + normalized[2][i]));
    out.extend_from_slice(&(to_heading * (p0 - p1)).to_array());
    out.extend_from_slice(&(to_heading * (p0 - 2.0 * p1 + p2)).to_array());
    out.extend_from_slice(&[rate, rate - earlier_rate]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{axis_angle_to_quat, quat_to_axis_angle};

    /// Three frames of a walk-like motion of three joints: the root turning and moving.
    fn window(turn: Quat, shift: Vec3) -> Vec<(Vec<Vec3>, Vec3)> {
        (0..3)
            .map(|k| {
                let t = k as f32;
                let root = turn * axis_angle_to_quat(Vec3::new(0.1 * t, 0.0, 0.2 - 0.15 * t));
                let rotations = vec![quat_to_axis_angle(root), Vec3::new(0.3 - 0.1 * t * t, 0.0, 0.0), Vec3::Z * t];
                (rotations, turn * Vec3::new(0.05 * t * t, -0.1 * t, 0.01 * t) + shift)
            })
            .collect()
    }

    fn features(frames: &[(Vec<Vec3>, Vec3)]) -> Vec<f32> {
        let frame = |k: usize| MotionFrame { rotations: &frames[k].0, root_translation: frames[k].1 };
        motion_features(Quat::IDENTITY, Vec3::Z, [frame(0), frame(1), frame(2)])
    }

    #[test]
    fn turning_or_moving_the_whole_motion_changes_nothing() {
        let reference = features(&window(Quat::IDENTITY, Vec3::ZERO));
        assert_eq!(reference.len(), motion_feature_count(3));
        let moved = features(&window(Quat::from_rotation_z(1.3), Vec3::new(2.0, -1.0, 0.0)));
        for (a, b) in moved.iter().zip(&reference) {
            assert!((a - b).abs() < 1e-4, "{moved:?}\n{reference:?}");
        }
        assert!(reference.iter().any(|v| v.abs() > 0.01), "the motion moves: {reference:?}");
    }

    #[test]
    fn a_still_motion_gives_zeros_and_a_steady_turn_its_rate() {
        let still = vec![(vec![Vec3::new(0.0, 0.0, 0.7), Vec3::X, Vec3::Y], Vec3::ONE); 3];
        assert!(features(&still).iter().all(|v| v.abs() < 1e-6));
        // Frame t faces 0.3 rad further about +z than t - 1, which faces 0.3 further than t - 2.
        let turning: Vec<(Vec<Vec3>, Vec3)> =
            (0..3).map(|k| (vec![Vec3::Z * (0.6 - 0.3 * k as f32), Vec3::ZERO, Vec3::ZERO], Vec3::ZERO)).collect();
        let f = features(&turning);
        let n = f.len();
        assert!((f[n - 2] - 0.3).abs() < 1e-5 && f[n - 1].abs() < 1e-5, "{:?}", &f[n - 2..]);
    }
}
