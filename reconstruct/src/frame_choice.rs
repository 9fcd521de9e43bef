//! Which frame the template is reconstructed from when a capture has none.
//!
//! Silhouettes and colour cannot separate limbs that touch: a frame with the lower legs
//! crossed gives a template whose legs are one surface, and no skinning weights pull that
//! apart again. So the canonical frame is used unless its limbs come close, and then the
//! training frame whose limbs are farthest apart is (it becomes the run's canonical frame).
//!
//! "Close" is measured on the skeleton alone, per pair of bones that are not neighbours in
//! the kinematic tree (no shared joint, no single bone between them): the distance between
//! the two bone segments in a frame, relative to the largest distance that pair reaches in
//! any candidate frame. A frame's clearance is its smallest such ratio: 1 when every pair is
//! as far apart as it gets anywhere in the capture, near 0 when two limbs touch. Relative
//! distances need no body measurements and no units.

use glam::Vec3;
use vinecs::{Pose, Skeleton};
use vinecs_datasets::Capture;

/// The canonical frame is kept while its clearance is at least this; below it some pair of
/// limbs is less than half as far apart as elsewhere in the capture. (On the 12-view DQS
/// capture, whose canonical frame has the lower legs crossed, frame 0 scores 0.22; the
/// default walk's frame 0 scores 0.67.)
pub const MIN_CANONICAL_CLEARANCE: f32 = 0.5;

/// The frame chosen and why.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameChoice {
    pub frame: u32,
    pub clearance: f32,
    /// The capture's canonical frame and its clearance.
    pub canonical: u32,
    pub canonical_clearance: f32,
    /// The joints ending the two bones that come closest in the canonical frame.
    pub canonical_closest: (String, String),
}

impl FrameChoice {
    pub fn moved(&self) -> bool {
        self.frame != self.canonical
    }

    /// One line for the log.
    pub fn describe(&self) -> String {
        let (a, b) = &self.canonical_closest;
        if self.moved() {
            format!(
                "canonical frame {}: the bones ending at {a} and {b} are only {:.0}% as far apart as they get in the training frames, so the template is reconstructed from training frame {} instead (its closest limbs at {:.0}%), the run's canonical frame",
                self.canonical,
                100.0 * self.canonical_clearance,
                self.frame,
                100.0 * self.clearance
            )
        } else {
            format!(
                "the template is reconstructed from the canonical frame {} (its closest limbs, the bones ending at {a} and {b}, at {:.0}% of their widest apart)",
                self.canonical,
                100.0 * self.canonical_clearance
            )
        }
    }
}

/// The frame to reconstruct the template of `capture` from: its canonical frame unless
/// that frame's clearance is under [`MIN_CANONICAL_CLEARANCE`], else the training frame
/// with the largest clearance (the lowest frame number among equals). Test frames are never
/// chosen: their images must not shape the template they are evaluated with.
pub fn choose_frame(capture: &Capture) -> FrameChoice {
    let canonical = capture.subject.canonical_frame;
    let mut candidates: Vec<u32> = capture.subject.train.clone();
    candidates.push(canonical);
    candidates.sort_unstable();
    candidates.dedup();
    let poses: Vec<&Pose> = candidates.iter().map(|f| &capture.motion[f]).collect();
    let pairs = separated_bone_pairs(&capture.skeleton);
    let clearances = clearances(&capture.skeleton, &pairs, &poses);
    let at = |frame: u32| candidates.iter().position(|&f| f == frame).expect("candidate");
    let (canonical_clearance, closest) = clearances[at(canonical)];
    let joint_name = |j: usize| capture.skeleton.joints[j].name.clone();
    let canonical_closest = match pairs.get(closest) {
        Some(&(a, b)) => (joint_name(a), joint_name(b)),
        None => (String::new(), String::new()),
    };
    let mut choice = FrameChoice {
        frame: canonical,
        clearance: canonical_clearance,
        canonical,
        canonical_clearance,
        canonical_closest,
    };
    if canonical_clearance < MIN_CANONICAL_CLEARANCE {
        let best = (0..candidates.len())
            .max_by(|&i, &j| clearances[i].0.total_cmp(&clearances[j].0).then(j.cmp(&i)))
            .expect("the canonical frame is a candidate");
        choice.frame = candidates[best];
        choice.clearance = clearances[best].0;
    }
    choice
}

/// Bones (named by their child joint) that share no joint and have no single bone between
/// them; neighbours are close in every pose by construction.
pub fn separated_bone_pairs(skeleton: &Skeleton) -> Vec<(usize, usize)> {
    let n = skeleton.joints.len();
    let hops = joint_hops(skeleton);
    let bones: Vec<(usize, usize)> = (0..n).filter_map(|j| skeleton.joints[j].parent.map(|p| (p, j))).collect();
    let mut pairs = Vec::new();
    for (i, &(pa, a)) in bones.iter().enumerate() {
        for &(pb, b) in &bones[i + 1..] {
            let nearest = [hops[pa][pb], hops[pa][b], hops[a][pb], hops[a][b]].into_iter().min().unwrap();
            if nearest >= 2 {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// Per pose, its clearance and the index in `pairs` of the pair that sets it (clearance 1
/// and index `pairs.len()` when no pair varies).
pub fn clearances(skeleton: &Skeleton, pairs: &[(usize, usize)], poses: &[&Pose]) -> Vec<(f32, usize)> {
    let parent = |j: usize| skeleton.joints[j].parent.expect("bones have parents");
    let distances: Vec<Vec<f32>> = poses
        .iter()
        .map(|pose| {
            let p = skeleton.joint_positions(pose);
            pairs.iter().map(|&(a, b)| segment_distance(p[parent(a)], p[a], p[parent(b)], p[b])).collect()
        })
        .collect();
    let widest: Vec<f32> = (0..pairs.len()).map(|k| distances.iter().map(|d| d[k]).fold(0.0, f32::max)).collect();
    distances
        .iter()
        .map(|d| {
            let mut best = (1.0f32, pairs.len());
            for (k, (&dk, &wk)) in d.iter().zip(&widest).enumerate() {
                // A pair that never parts by more than a millimetre carries no information.
                if wk > 1e-3 && dk / wk < best.0 {
                    best = (dk / wk, k);
                }
            }
            best
        })
        .collect()
}

/// Joint-to-joint hop counts in the kinematic tree.
fn joint_hops(skeleton: &Skeleton) -> Vec<Vec<usize>> {
    let n = skeleton.joints.len();
    let mut neighbours = vec![Vec::new(); n];
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            neighbours[j].push(p);
            neighbours[p].push(j);
        }
    }
    (0..n)
        .map(|start| {
            let mut hops = vec![usize::MAX; n];
            hops[start] = 0;
            let mut queue = std::collections::VecDeque::from([start]);
            while let Some(j) = queue.pop_front() {
                for &k in &neighbours[j] {
                    if hops[k] == usize::MAX {
                        hops[k] = hops[j] + 1;
                        queue.push_back(k);
                    }
                }
            }
            hops
        })
        .collect()
}

/// Shortest distance between segments [p1, q1] and [p2, q2] (either may be a point).
pub fn segment_distance(p1: Vec3, q1: Vec3, p2: Vec3, q2: Vec3) -> f32 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    const EPS: f32 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p1 + d1 * s).distance(p2 + d2 * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vinecs::skeleton::Joint;

    #[test]
    fn segment_distance_matches_dense_sampling() {
        let cases = [
            (Vec3::ZERO, Vec3::X, Vec3::new(0.5, 1.0, 0.0), Vec3::new(0.5, 1.0, 1.0)),
            (Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0), Vec3::new(3.0, 1.0, 0.0)),
            (Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 0.0)),
            (Vec3::ZERO, Vec3::ZERO, Vec3::new(-1.0, 2.0, 0.0), Vec3::new(1.0, 2.0, 0.0)),
            (Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.5)),
        ];
        for (p1, q1, p2, q2) in cases {
            let mut dense = f32::MAX;
            for i in 0..=400 {
                for j in 0..=400 {
                    let a = p1.lerp(q1, i as f32 / 400.0);
                    dense = dense.min(a.distance(p2.lerp(q2, j as f32 / 400.0)));
                }
            }
            let exact = segment_distance(p1, q1, p2, q2);
            assert!((exact - dense).abs() < 5e-3 && exact <= dense + 1e-6, "{exact} vs {dense}");
        }
    }

    /// Root with two legs of two bones each, along -z, hips 0.2 apart.
    fn legs() -> Skeleton {
        let joint = |name: &str, parent: Option<usize>, offset: Vec3| Joint {
            name: name.into(),
            parent,
            offset,
            rest_rotation: glam::Quat::IDENTITY,
        };
        Skeleton {
            joints: vec![
                joint("root", None, Vec3::ZERO),
                joint("hip_l", Some(0), Vec3::new(0.1, 0.0, 0.0)),
                joint("knee_l", Some(1), Vec3::new(0.0, 0.0, -0.4)),
                joint("ankle_l", Some(2), Vec3::new(0.0, 0.0, -0.4)),
                joint("hip_r", Some(0), Vec3::new(-0.1, 0.0, 0.0)),
                joint("knee_r", Some(4), Vec3::new(0.0, 0.0, -0.4)),
                joint("ankle_r", Some(5), Vec3::new(0.0, 0.0, -0.4)),
            ],
        }
    }

    fn pose(right_knee_swing: f32) -> Pose {
        let mut rotations = vec![Vec3::ZERO; 7];
        // Swing the right lower leg across the left one about the forward (y) axis.
        rotations[5] = Vec3::new(0.0, right_knee_swing, 0.0);
        Pose { root_translation: Vec3::ZERO, rotations }
    }

    #[test]
    fn neighbouring_bones_are_not_paired() {
        let pairs = separated_bone_pairs(&legs());
        // The thighs (bones ending at 2 and 5) have the two hip bones between them: kept. A
        // thigh and its own shin share a joint, a hip bone and the other thigh are one hop
        // apart: left out.
        assert!(pairs.contains(&(2, 5)) && pairs.contains(&(3, 6)));
        assert!(!pairs.contains(&(2, 3)) && !pairs.contains(&(1, 4)) && !pairs.contains(&(1, 5)));
    }

    #[test]
    fn crossed_lower_legs_have_low_clearance() {
        let skeleton = legs();
        let pairs = separated_bone_pairs(&skeleton);
        let apart = pose(0.3);
        let straight = pose(0.0);
        // -0.5 rad carries the right ankle (from x = -0.1) across to x = 0.09, by the left shin.
        let crossed = pose(-0.5);
        let c = clearances(&skeleton, &pairs, &[&apart, &straight, &crossed]);
        assert_eq!(c[0].0, 1.0);
        assert!(c[1].0 > 0.9, "{:?}", c[1]);
        assert!(c[2].0 < 0.1, "{:?}", c[2]);
        let (a, b) = pairs[c[2].1];
        let names = [skeleton.joints[a].name.as_str(), skeleton.joints[b].name.as_str()];
        assert!(names.contains(&"ankle_r"), "{names:?}");
    }
}
