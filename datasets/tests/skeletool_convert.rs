//! Skeletool skeleton + motion -> capture skeleton + poses: forward kinematics of the
//! converted skeleton equals Skeletool forward kinematics written here from the format.

use std::path::{Path, PathBuf};

use glam::{DAffine3, DQuat, DVec3, Vec3};
use vinecs_datasets::skeletool::{Conversion, JointType, SkeletoolMotion, SkeletoolSkeleton};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/skeletool").join(name)
}

fn load(name: &str) -> (SkeletoolSkeleton, SkeletoolMotion) {
    let skeleton = SkeletoolSkeleton::read(&fixture(&format!("{name}.skeleton"))).unwrap();
    let motion = SkeletoolMotion::read(&fixture(&format!("{name}.motion")), skeleton.dofs.len()).unwrap();
    (skeleton, motion)
}

/// Skeletool forward kinematics in millimetres, straight from the format: a joint's value is
/// the weighted sum of its DOFs; it sits at `scale * offset` in its parent's frame and then
/// rotates about (revolute) or translates along (prismatic) its unit axis by its value.
fn skeletool_fk(skeleton: &SkeletoolSkeleton, dofs: &[f64]) -> Vec<DAffine3> {
    let mut values = vec![0.0; skeleton.joints.len()];
    for (d, dof) in skeleton.dofs.iter().enumerate() {
        for &(joint, weight) in &dof.drives {
            values[joint] += weight * dofs[d];
        }
    }
    let mut world: Vec<DAffine3> = Vec::new();
    for (j, joint) in skeleton.joints.iter().enumerate() {
        let axis = DVec3::from_array(joint.axis).normalize();
        let at = DAffine3::from_translation(DVec3::from_array(joint.offset) * joint.scale);
        let motion = match joint.kind {
            JointType::Revolute => DAffine3::from_quat(DQuat::from_axis_angle(axis, values[j])),
            JointType::Prismatic => DAffine3::from_translation(axis * values[j]),
        };
        let local = at * motion;
        world.push(match joint.parent {
            None => local,
            Some(p) => world[p] * local,
        });
    }
    world
}

fn check_fk(name: &str) {
    let (skeleton, motion) = load(name);
    let file = fixture(&format!("{name}.motion"));
    let conversion = Conversion::new(&skeleton, &fixture(&format!("{name}.skeleton")), &[(&file, &motion)]).unwrap();
    let ours = &conversion.skeleton;
    for joint in &ours.joints {
        assert_eq!(joint.rest_rotation, glam::Quat::IDENTITY);
    }
    let chain_last = conversion.root_chain.last().copied();
    for (frame, dofs) in &motion.frames {
        let expected = skeletool_fk(&skeleton, dofs);
        let got = ours.forward_kinematics(&conversion.pose(dofs));
        for (j, joint) in skeleton.joints.iter().enumerate() {
            // Joints of the translation chain above its last one have become the root.
            if conversion.root_chain.contains(&j) && Some(j) != chain_last {
                continue;
            }
            let g = got[conversion.joint_of[j]];
            assert_eq!(ours.joints[conversion.joint_of[j]].name, joint.name);
            let position = Vec3::from(g.translation).as_dvec3();
            let want = expected[j].translation / 1000.0;
            assert!(
                (position - want).length() < 2e-6,
                "{name} frame {frame} joint {}: {position} vs {want}",
                joint.name
            );
            let rotation = glam::Mat3::from(g.matrix3).as_dmat3();
            let difference =
                (rotation - expected[j].matrix3).to_cols_array().iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(difference < 2e-6, "{name} frame {frame} joint {}: rotation off by {difference}", joint.name);
        }
    }
}

#[test]
fn three_joint_forward_kinematics_matches_skeletool() {
    check_fk("three");
}

#[test]
fn twenty_joint_forward_kinematics_matches_skeletool() {
    check_fk("twenty");
}

#[test]
fn millimetres_become_metres_and_the_translation_chain_becomes_the_root() {
    let (skeleton, motion) = load("twenty");
    let file = fixture("twenty.motion");
    let conversion = Conversion::new(&skeleton, &fixture("twenty.skeleton"), &[(&file, &motion)]).unwrap();
    let ours = &conversion.skeleton;
    assert_eq!(ours.len(), 18, "root_tx and root_ty merge into the root");
    assert_eq!(ours.joints[0].name, "root_tz");
    assert_eq!(conversion.root_chain, vec![0, 1, 2]);
    // Spine_ry: offset (0, 120, -10) mm times scale 1.1.
    let spine = ours.find("Spine_ry").unwrap();
    assert!((ours.joints[spine].offset - Vec3::new(0.0, 0.132, -0.011)).length() < 1e-7);
    // The constant shoulder value (15 mm along x) is folded into the rest offset.
    let shoulder = ours.find("LeftShoulder_tx").unwrap();
    assert!((ours.joints[shoulder].offset - Vec3::new(0.055, 0.25, 0.0)).length() < 1e-7);
    // Root translation DOFs are in metres (weight 1000 to the mm joints).
    let pose = conversion.pose(motion.frame(11).unwrap());
    assert!((pose.root_translation - Vec3::new(0.12, -0.03, 0.4)).length() < 1e-7);
    // Limits are not applied: the knee reaches 2.4 rad with limits [0, 2].
    let knee = ours.find("RightLeg_rx").unwrap();
    assert!((pose.rotations[knee] - Vec3::new(2.4, 0.0, 0.0)).length() < 1e-6);
    // A joint driven by two DOFs takes their weighted sum: 0.4 * -0.5 + 1 * 0.2.
    let spine_rx = ours.find("Spine_rx").unwrap();
    assert!(pose.rotations[spine_rx].length() < 1e-7);
    let arm_rz = ours.find("LeftArm_rz").unwrap();
    assert!((pose.rotations[arm_rz] - Vec3::new(0.0, 0.0, 0.5 * 1.1 - 0.6)).length() < 1e-6);
}

#[test]
fn a_moving_prismatic_joint_is_an_error() {
    let (skeleton, mut motion) = load("twenty");
    motion.frames[2].1[10] = 16.0;
    let file = fixture("twenty.motion");
    let error = Conversion::new(&skeleton, &fixture("twenty.skeleton"), &[(&file, &motion)]).unwrap_err().to_string();
    assert!(
        error.contains("twenty.motion") && error.contains("frame 12") && error.contains("LeftShoulder_tx"),
        "{error}"
    );
}

#[test]
fn a_revolute_root_has_no_translation_chain() {
    let text = "Skeletool Skeleton Definition V1.0\njoints: 2\nroot_ry revolute none 0 10 0 0 1 0 1\nA_rx revolute root_ry 0 5 0 1 0 0 2\nmarkers: 0\nscaling joints: 0\ndofs: 1\nry 1 nolimits\n\troot_ry 1\ntextureEntries: 0\n";
    let skeleton = SkeletoolSkeleton::parse(Path::new("r.skeleton"), text).unwrap();
    let conversion = Conversion::new(&skeleton, Path::new("r.skeleton"), &[]).unwrap();
    assert!(conversion.root_chain.is_empty());
    assert_eq!(conversion.skeleton.len(), 2);
    assert!((conversion.skeleton.joints[1].offset - Vec3::new(0.0, 0.01, 0.0)).length() < 1e-9);
    let pose = conversion.pose(&[0.5]);
    assert_eq!(pose.root_translation, Vec3::ZERO);
    assert!((pose.rotations[0] - Vec3::new(0.0, 0.5, 0.0)).length() < 1e-7);
}
