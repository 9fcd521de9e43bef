//! A Skeletool skeleton and its motions in the capture format's terms.
//!
//! Every Skeletool joint becomes a joint of ours with identity rest rotation, its offset
//! (times its scale) in metres, and per frame the axis-angle rotation `axis * value` for a
//! revolute joint. Chains of one-axis joints are kept as they are rather than merged into one
//! joint per anatomical joint: three one-axis rotations about arbitrary axes compose into a
//! rotation that our single axis-angle vector holds exactly only when the three joints share
//! a position and their values come from the same frame, and keeping the chain makes the
//! conversion exact for every skeleton, every skin bone keeps its own joint, and a pose of
//! ours maps back to DOF values joint by joint.
//!
//! Translations: the capture format has one translation per frame, the root's, added in the
//! world frame. The leading chain of prismatic joints (`root_tx -> root_ty -> root_tz`, whose
//! parents rotate nothing, so their translations add up in the world frame) therefore becomes
//! the root joint, named after the last joint of the chain, and their values become the root
//! translation. Every other prismatic joint must hold one value in every frame of the motions
//! (real skeletons use them for constant offsets at shoulders, hips and knuckles): that value
//! is folded into its rest offset, and a prismatic joint that moves is an error.

use std::collections::BTreeMap;
use std::path::Path;

use glam::DVec3;
use vinecs::skeleton::Joint;
use vinecs::{Pose, Skeleton};

use super::error::SkeletoolError;
use super::motion::SkeletoolMotion;
use super::skeleton::{JointType, SkeletoolSkeleton};

/// Millimetres per metre.
pub const MM_PER_M: f64 = 1000.0;

/// How far (mm) a prismatic joint's value may vary across frames and still count as constant.
const CONSTANT_TOLERANCE_MM: f64 = 1e-6;

#[derive(Clone, Debug)]
pub struct Conversion {
    pub skeleton: Skeleton,
    /// The joint of ours that every Skeletool joint became (the root for the translation chain).
    pub joint_of: Vec<usize>,
    /// The Skeletool joints merged into our root, root first.
    pub root_chain: Vec<usize>,
    /// Skeletool joint behind each joint of ours (the last of the chain for our root).
    source: Vec<usize>,
    kinds: Vec<JointType>,
    /// Unit axis of every Skeletool joint.
    axes: Vec<DVec3>,
    dof_count: usize,
    skeletool: SkeletoolSkeleton,
}

impl Conversion {
    /// Converts `skeleton` (read from `file`), checking against `motions` that every
    /// prismatic joint outside the root's translation chain keeps one value.
    pub fn new(
        skeleton: &SkeletoolSkeleton,
        file: &Path,
        motions: &[(&Path, &SkeletoolMotion)],
    ) -> Result<Conversion, SkeletoolError> {
        let joints = &skeleton.joints;
        let root =
            joints.iter().position(|j| j.parent.is_none()).ok_or_else(|| SkeletoolError::file(file, "no joints"))?;
        let children = |j: usize| (0..joints.len()).filter(move |&c| joints[c].parent == Some(j));
        let mut root_chain = Vec::new();
        let mut at = root;
        while joints[at].kind == JointType::Prismatic {
            root_chain.push(at);
            let next: Vec<usize> = children(at).collect();
            match next.as_slice() {
                [only] if joints[*only].kind == JointType::Prismatic => at = *only,
                _ => break,
            }
        }
        let axes: Vec<DVec3> = joints.iter().map(|j| DVec3::from_array(j.axis).normalize()).collect();

        // The value of every prismatic joint outside the chain, checked to be constant.
        let mut constant: Vec<Option<(f64, u32, &Path)>> = vec![None; joints.len()];
        for &(motion_file, motion) in motions {
            for (frame, dofs) in &motion.frames {
                let values = skeleton.joint_values(dofs);
                for (j, joint) in joints.iter().enumerate() {
                    if joint.kind != JointType::Prismatic || root_chain.contains(&j) {
                        continue;
                    }
                    match constant[j] {
                        None => constant[j] = Some((values[j], *frame, motion_file)),
                        Some((first, first_frame, first_file)) => {
                            if (values[j] - first).abs() > CONSTANT_TOLERANCE_MM * first.abs().max(1.0) {
                                return Err(SkeletoolError::file(
                                    motion_file,
                                    format!(
                                        "frame {frame}: prismatic joint `{}` moves ({} mm here, {first} mm in frame {first_frame} of {}); only the root's translation may change in the capture format",
                                        joint.name,
                                        values[j],
                                        first_file.display()
                                    ),
                                ));
                            }
                        }
                    }
                }
            }
        }

        let offset_mm = |j: usize| DVec3::from_array(joints[j].offset) * joints[j].scale;
        let mut ours = Vec::with_capacity(joints.len());
        let mut joint_of = vec![usize::MAX; joints.len()];
        let mut source = Vec::with_capacity(joints.len());
        if root_chain.is_empty() {
            joint_of[root] = 0;
        } else {
            let offset: DVec3 = root_chain.iter().map(|&j| offset_mm(j)).sum();
            let last = *root_chain.last().unwrap();
            for &j in &root_chain {
                joint_of[j] = 0;
            }
            ours.push(Joint {
                name: joints[last].name.clone(),
                parent: None,
                offset: (offset / MM_PER_M).as_vec3(),
                rest_rotation: glam::Quat::IDENTITY,
            });
            source.push(last);
        }
        for (j, joint) in joints.iter().enumerate() {
            if root_chain.contains(&j) {
                continue;
            }
            let mut offset = offset_mm(j);
            if joint.kind == JointType::Prismatic {
                offset += axes[j] * constant[j].map_or(0.0, |(v, _, _)| v);
            }
            joint_of[j] = ours.len();
            ours.push(Joint {
                name: joint.name.clone(),
                parent: joint.parent.map(|p| joint_of[p]),
                offset: (offset / MM_PER_M).as_vec3(),
                rest_rotation: glam::Quat::IDENTITY,
            });
            source.push(j);
        }
        Ok(Conversion {
            skeleton: Skeleton { joints: ours },
            joint_of,
            root_chain,
            source,
            kinds: joints.iter().map(|j| j.kind).collect(),
            axes,
            dof_count: skeleton.dofs.len(),
            skeletool: skeleton.clone(),
        })
    }

    pub fn dof_count(&self) -> usize {
        self.dof_count
    }

    /// Our pose for one frame of DOF values.
    pub fn pose(&self, dofs: &[f64]) -> Pose {
        let values = self.skeletool.joint_values(dofs);
        let mut pose = Pose::rest(self.skeleton.len());
        let translation: DVec3 = self.root_chain.iter().map(|&j| self.axes[j] * values[j]).sum();
        pose.root_translation = (translation / MM_PER_M).as_vec3();
        for (ours, &j) in self.source.iter().enumerate() {
            if self.kinds[j] == JointType::Revolute {
                pose.rotations[ours] = (self.axes[j] * values[j]).as_vec3();
            }
        }
        pose
    }

    /// Our pose for every frame of a motion, by frame index.
    pub fn motion(&self, motion: &SkeletoolMotion) -> BTreeMap<u32, Pose> {
        motion.frames.iter().map(|(frame, dofs)| (*frame, self.pose(dofs))).collect()
    }
}
