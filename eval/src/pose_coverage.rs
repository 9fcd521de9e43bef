//! How far the test poses go beyond the training poses, joint by joint.
//!
//! Weights are learned from the training frames alone. Where a test frame turns a joint
//! against its parent far from every rotation the training frames gave it, no training image
//! showed the blend that motion exercises, and the test error there measures the initial
//! weights and the model's extrapolation rather than learning: a capture whose training frames
//! keep the fingers straight and whose test frames curl them by 90 degrees is scored mostly on
//! bone heat's fingers. Only joints with skin blended across them count: a vertex whose initial
//! weight lies wholly inside or wholly outside a joint's subtree moves rigidly with one side
//! whatever that joint does.

use glam::Quat;
use serde::Serialize;
use vinecs::skeleton::axis_angle_to_quat;
use vinecs::{Pose, Skeleton};
use vinecs_datasets::Capture;

/// Degrees from every training rotation beyond which a test rotation counts as unseen: the
/// training's `still_joint_degrees` default, below which a joint keeps its parent's weights.
pub const UNSEEN_DEGREES: f64 = 10.0;

/// A vertex is blended across a joint when its initial weight inside the joint's subtree is
/// between this and one minus it.
const BLEND_WEIGHT: f32 = 0.01;

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct JointCoverage {
    pub joint: String,
    /// Over the test frames, the largest angle (degrees) from the joint's local rotation to
    /// the nearest of its training rotations.
    pub largest_degrees: f64,
    /// The same angle's mean over the test frames.
    pub mean_degrees: f64,
    /// Template vertices whose initial weight is blended across the joint ([`BLEND_WEIGHT`]).
    pub blended_vertices: usize,
}

/// Every joint but the root (whose rotation moves the whole body rigidly), in joint order.
pub fn joint_coverage(skeleton: &Skeleton, train: &[&Pose], test: &[&Pose], weights: &[f32]) -> Vec<JointCoverage> {
    let j = skeleton.len();
    let blended = blended_vertices(skeleton, weights);
    (0..j)
        .filter(|&joint| skeleton.joints[joint].parent.is_some())
        .map(|joint| {
            let seen: Vec<Quat> = train.iter().map(|p| axis_angle_to_quat(p.rotations[joint])).collect();
            let distances: Vec<f64> = test
                .iter()
                .map(|p| {
                    let q = axis_angle_to_quat(p.rotations[joint]);
                    seen.iter().map(|s| angle_between(*s, q)).fold(f32::INFINITY, f32::min).to_degrees() as f64
                })
                .collect();
            JointCoverage {
                joint: skeleton.joints[joint].name.clone(),
                largest_degrees: distances.iter().copied().fold(0.0, f64::max),
                mean_degrees: distances.iter().sum::<f64>() / distances.len().max(1) as f64,
                blended_vertices: blended[joint],
            }
        })
        .collect()
}

/// The angle (radians) of the rotation from `a` to `b`, by `atan2` of the relative
/// quaternion's parts: `acos` of their dot product loses a small angle to float rounding
/// (0.04 degrees at an f32 dot of 1 - 6e-8).
fn angle_between(a: Quat, b: Quat) -> f32 {
    let relative = a.conjugate() * b;
    2.0 * relative.xyz().length().atan2(relative.w.abs())
}

/// Per joint, the vertices whose weight inside its subtree is neither (nearly) 0 nor 1.
/// Parents precede their children (the capture reader checks it), so one backward pass over
/// the joints sums each subtree.
fn blended_vertices(skeleton: &Skeleton, weights: &[f32]) -> Vec<usize> {
    let j = skeleton.len();
    let mut counts = vec![0; j];
    for row in weights.chunks(j) {
        let mut subtree = row.to_vec();
        for joint in (0..j).rev() {
            if let Some(parent) = skeleton.joints[joint].parent {
                subtree[parent] += subtree[joint];
            }
        }
        for (count, &w) in counts.iter_mut().zip(&subtree) {
            if w > BLEND_WEIGHT && w < 1.0 - BLEND_WEIGHT {
                *count += 1;
            }
        }
    }
    counts
}

/// The coverage of `capture`'s test frames by its training frames (the canonical frame
/// among them), with the blends of `initial_weights` (`[V, J]` on the run's template).
pub fn pose_coverage(capture: &Capture, initial_weights: &[f32]) -> Vec<JointCoverage> {
    let pose = |f: &u32| capture.pose(*f).expect("the capture reader checks every split frame has a pose");
    let canonical = capture.subject.canonical_frame;
    let train: Vec<&Pose> = capture.subject.train.iter().chain(std::iter::once(&canonical)).map(pose).collect();
    let test: Vec<&Pose> = capture.subject.test.iter().map(pose).collect();
    joint_coverage(&capture.skeleton, &train, &test, initial_weights)
}

/// The joints with blended skin, the farthest from the training poses first.
pub fn blended_farthest_first(coverage: &[JointCoverage]) -> Vec<&JointCoverage> {
    let mut blended: Vec<&JointCoverage> = coverage.iter().filter(|c| c.blended_vertices > 0).collect();
    blended.sort_by(|a, b| b.largest_degrees.total_cmp(&a.largest_degrees));
    blended
}

/// The joints with blended skin that some test frame turns more than [`UNSEEN_DEGREES`] from
/// every training rotation, largest first.
pub fn unseen(coverage: &[JointCoverage]) -> Vec<&JointCoverage> {
    blended_farthest_first(coverage).into_iter().filter(|c| c.largest_degrees > UNSEEN_DEGREES).collect()
}

/// One line for the terminal.
pub fn summary_line(coverage: &[JointCoverage]) -> String {
    let blended = blended_farthest_first(coverage);
    let unseen = unseen(coverage);
    let list = |joints: &[&JointCoverage]| {
        joints.iter().take(5).map(|c| format!("{} {:.0}", c.joint, c.largest_degrees)).collect::<Vec<_>>().join(", ")
    };
    if unseen.is_empty() {
        return format!(
            "test poses within the training poses: each of the {} joints with blended skin stays within {UNSEEN_DEGREES:.0} degrees of a training rotation (largest: {})\n",
            blended.len(),
            list(&blended)
        );
    }
    let (count, verb) = (unseen.len(), if unseen.len() == 1 { "turns" } else { "turn" });
    format!(
        "test poses beyond the training poses: {count} of the {} joints with blended skin {verb} more than {UNSEEN_DEGREES:.0} degrees from every training rotation of theirs (largest, degrees: {}); no training image showed those blends, so the errors there are the initial weights' and the model's extrapolation (pose_coverage.csv)\n",
        blended.len(),
        list(&unseen)
    )
}

/// `joint,largest_degrees,mean_degrees,blended_vertices` rows in joint order.
pub fn csv(coverage: &[JointCoverage]) -> String {
    let mut text = String::from("joint,largest_degrees,mean_degrees,blended_vertices\n");
    for c in coverage {
        text.push_str(&format!(
            "{},{:.3},{:.3},{}\n",
            crate::report::csv_field(&c.joint),
            c.largest_degrees,
            c.mean_degrees,
            c.blended_vertices
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use glam::Vec3;
    use vinecs::skeleton::Joint;

    use super::*;

    /// root -> a -> b, and a leaf c under the root.
    fn skeleton() -> Skeleton {
        let joint =
            |name: &str, parent| Joint { name: name.into(), parent, offset: Vec3::Y, rest_rotation: Quat::IDENTITY };
        Skeleton { joints: vec![joint("root", None), joint("a", Some(0)), joint("b", Some(1)), joint("c", Some(0))] }
    }

    fn bent(a: f32, b: f32, c: f32) -> Pose {
        Pose {
            root_translation: Vec3::ZERO,
            rotations: vec![
                Vec3::Y * 2.0,
                Vec3::X * a.to_radians(),
                Vec3::Z * b.to_radians(),
                Vec3::X * c.to_radians(),
            ],
        }
    }

    fn refs(poses: &[Pose]) -> Vec<&Pose> {
        poses.iter().collect()
    }

    #[test]
    fn a_test_rotation_is_as_far_as_its_nearest_training_rotation_and_only_blended_joints_count() {
        let train: Vec<Pose> = [0.0, 10.0, 20.0, 30.0].map(|a| bent(a, 0.0, 0.0)).into();
        // a: 15 degrees lies between training rotations (5 from the nearest), 90 beyond them;
        // b: 40 degrees about an axis the training never turned it; c: 25, but rigid.
        let test = [bent(15.0, 0.0, 25.0), bent(90.0, 40.0, 25.0)];
        // Vertex 0 blends the root and a (a's subtree holds 0.5), vertex 1 blends a and b,
        // vertex 2 sits on c alone, vertex 3 on the root alone.
        let weights = [
            0.5, 0.5, 0.0, 0.0, //
            0.0, 0.7, 0.3, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            1.0, 0.0, 0.0, 0.0,
        ];
        let coverage = joint_coverage(&skeleton(), &refs(&train), &refs(&test), &weights);
        let names: Vec<&str> = coverage.iter().map(|c| c.joint.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"], "the root is left out");
        let close = |x: f64, y: f64| (x - y).abs() < 1e-3;
        assert!(close(coverage[0].largest_degrees, 60.0) && close(coverage[0].mean_degrees, 32.5), "{:?}", coverage[0]);
        assert!(close(coverage[1].largest_degrees, 40.0) && close(coverage[1].mean_degrees, 20.0), "{:?}", coverage[1]);
        assert!(close(coverage[2].largest_degrees, 25.0), "{:?}", coverage[2]);
        // a: vertex 0 (subtree 0.5) and vertex 1 (subtree 1.0: rigid) -> 1; b: vertex 1 (0.3);
        // c: vertex 2's subtree weight is 1: rigid with c, nothing blended.
        assert_eq!(coverage.iter().map(|c| c.blended_vertices).collect::<Vec<_>>(), [1, 1, 0]);
        let unseen: Vec<&str> = unseen(&coverage).iter().map(|c| c.joint.as_str()).collect();
        assert_eq!(unseen, ["a", "b"], "largest first, the rigid c left out");
        let line = summary_line(&coverage);
        assert!(line.contains("2 of the 2 joints") && line.contains("a 60, b 40"), "{line}");
        // Test poses that repeat training poses are covered.
        let covered = joint_coverage(&skeleton(), &refs(&train), &refs(&train[1..3]), &weights);
        assert!(covered.iter().all(|c| c.largest_degrees < 1e-2), "{covered:?}");
        assert!(
            summary_line(&covered).starts_with("test poses within the training poses"),
            "{}",
            summary_line(&covered)
        );
        let csv = csv(&coverage);
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.lines().nth(1).unwrap().starts_with("a,60.000,32.500,1"), "{csv}");
    }
}
