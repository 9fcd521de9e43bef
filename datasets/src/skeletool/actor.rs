//! A whole Skeletool character (`.character` with its skeleton, OBJ mesh, skin and rest
//! motion) in the capture format's terms: the converted skeleton, the OBJ in metres with its
//! skin weights mapped to the joints that drive the bones, and the rest pose the OBJ is in.

use std::path::{Path, PathBuf};

use glam::Vec3;
use vinecs::{Pose, TriMesh};

use super::character::CharacterFile;
use super::convert::{Conversion, MM_PER_M};
use super::error::SkeletoolError;
use super::motion::SkeletoolMotion;
use super::skeleton::SkeletoolSkeleton;
use super::skin::{BoneRule, RuleDifference, SkeletoolSkin, SkinRepairs, rule_differences};
use super::textured_obj::TexturedObj;
use crate::gltf_character::Character;

#[derive(Clone, Debug)]
pub struct SkeletoolCharacter {
    pub file: PathBuf,
    /// The character's files, resolved against its folder.
    pub paths: CharacterFile,
    pub skeletool: SkeletoolSkeleton,
    pub conversion: Conversion,
    pub obj: TexturedObj,
    /// The pose of the OBJ: the first frame of the character's rest motion.
    pub bind_pose: Pose,
    /// Skinning weights `[V, J]` of every OBJ position, in the converted joint order.
    pub obj_weights: Vec<f32>,
    pub repairs: SkinRepairs,
    /// Bones that the stem and prefix rules map to different joints.
    pub rule_differences: Vec<RuleDifference>,
}

impl SkeletoolCharacter {
    /// Loads `file`; `motions` (besides the rest motion) are the motions the character will
    /// be posed in, which must keep every prismatic joint but the root's constant.
    pub fn load(
        file: &Path,
        rule: BoneRule,
        motions: &[(&Path, &SkeletoolMotion)],
    ) -> Result<SkeletoolCharacter, SkeletoolError> {
        let paths = CharacterFile::read(file)?.resolved(file);
        let skeletool = SkeletoolSkeleton::read(&paths.skeleton)?;
        let rest = SkeletoolMotion::read(&paths.pose, skeletool.dofs.len())?;
        let mut all: Vec<(&Path, &SkeletoolMotion)> = vec![(&paths.pose, &rest)];
        all.extend_from_slice(motions);
        let conversion = Conversion::new(&skeletool, &paths.skeleton, &all)?;
        let bind_pose = conversion.pose(&rest.frames[0].1);
        let obj = TexturedObj::read(&paths.mesh)?;
        let (skin, repairs) = SkeletoolSkin::read(&paths.skin)?;
        let differences = rule_differences(&skin.bones, &skeletool);
        for d in &differences {
            let name = |j: &Option<String>| j.clone().unwrap_or_else(|| "no joint".into());
            tracing::info!(
                "{}: bone `{}` is `{}` by its name stem ({}) and `{}` by prefix",
                paths.skin.display(),
                d.bone,
                name(&d.stem),
                if rule == BoneRule::Stem { "used" } else { "not used" },
                name(&d.prefix)
            );
        }
        let bone_joints: Vec<usize> =
            skin.bone_joints(&paths.skin, &skeletool, rule)?.into_iter().map(|j| conversion.joint_of[j]).collect();
        let joints = conversion.skeleton.len();
        let vertices = obj.obj_positions.len();
        let mut obj_weights = vec![0f32; vertices * joints];
        let mut covered = vec![false; vertices];
        for row in &skin.rows {
            if row.vertex >= vertices {
                return Err(SkeletoolError::file(
                    &paths.skin,
                    format!("vertex {} is beyond the {vertices} vertices of {}", row.vertex, paths.mesh.display()),
                ));
            }
            covered[row.vertex] = true;
            for &(bone, weight) in &row.influences {
                obj_weights[row.vertex * joints + bone_joints[bone]] += weight as f32;
            }
        }
        if let Some(v) = covered.iter().position(|c| !c) {
            return Err(SkeletoolError::file(
                &paths.skin,
                format!("vertex {v} of {} has no row of weights", paths.mesh.display()),
            ));
        }
        Ok(SkeletoolCharacter {
            file: file.to_path_buf(),
            paths,
            skeletool,
            conversion,
            obj,
            bind_pose,
            obj_weights,
            repairs,
            rule_differences: differences,
        })
    }

    /// The OBJ as written (one vertex per `v`), in metres, in the bind pose.
    pub fn obj_mesh(&self) -> TriMesh {
        let positions = self.obj.obj_positions.iter().map(|p| *p / MM_PER_M as f32).collect();
        let faces = self.obj.faces.iter().map(|f| f.map(|v| self.obj.vertex_source[v as usize] as u32)).collect();
        TriMesh::new(positions, faces)
    }

    /// The character for the generator: vertices split where texture coordinates differ,
    /// weights carried along, the bind pose the OBJ's.
    pub fn to_character(&self) -> Character {
        let joints = self.conversion.skeleton.len();
        let source = &self.obj.vertex_source;
        let positions: Vec<Vec3> = source.iter().map(|&v| self.obj.obj_positions[v] / MM_PER_M as f32).collect();
        let weights =
            source.iter().flat_map(|&v| self.obj_weights[v * joints..(v + 1) * joints].iter().copied()).collect();
        let mut mesh = TriMesh::new(positions, self.obj.faces.clone());
        mesh.compute_normals();
        let name = self.file.file_stem().map(|s| s.to_string_lossy().to_lowercase()).unwrap_or_else(|| "actor".into());
        Character::from_parts(
            name,
            self.conversion.skeleton.clone(),
            mesh,
            self.bind_pose.clone(),
            self.obj.uvs.clone(),
            weights,
            self.obj.materials.clone(),
            self.obj.face_materials.clone(),
        )
    }
}
