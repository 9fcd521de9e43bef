//! Skinned characters from glTF 2.0: every skinned primitive of the default scene, the
//! skeleton of its skin in the bind pose, per-vertex weights, materials with base-colour
//! textures, and animation clips sampled into per-frame poses of the capture format.
//!
//! glTF is Y-up; the character is rotated so that glTF's +Y becomes the capture's up axis.
//! The skeleton's rest pose is the bind pose (inverse bind matrices), so that the mesh's
//! POSITION attribute is the surface at rest and our LBS reproduces glTF skinning exactly.

use std::path::Path;

use glam::{Affine3A, Mat4, Quat, Vec2, Vec3};
use vinecs::skeleton::{Joint, quat_to_axis_angle};
use vinecs::{Pose, Skeleton, TriMesh};

use crate::animation::{Clip, Interpolation, NodeTracks, Track};

#[derive(Debug, thiserror::Error)]
pub enum CharacterError {
    #[error("{file}: cannot read glTF: {message}")]
    Read { file: String, message: String },
    #[error("{file}: {message}")]
    Content { file: String, message: String },
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Linear RGBA factor multiplied with the texture.
    pub base_color: [f32; 4],
    /// Base-colour texture, sRGB.
    pub texture: Option<image::RgbaImage>,
}

#[derive(Clone, Debug)]
pub struct Character {
    pub name: String,
    pub skeleton: Skeleton,
    /// Surface in `bind_pose` in the capture frame.
    pub mesh: TriMesh,
    /// The pose in which `mesh` is the surface: the rest pose (all zero) for glTF characters,
    /// whose skeleton rests in the bind pose; a Skeletool character's rest motion otherwise.
    pub bind_pose: Pose,
    pub uvs: Option<Vec<Vec2>>,
    /// Dense skinning weights `[N, J]`, rows summing to one.
    pub weights: Vec<f32>,
    pub materials: Vec<Material>,
    /// Material index of every face.
    pub face_materials: Vec<u32>,
    pub clips: Vec<Clip>,
    /// Vertices whose weights did not sum to one in the file and were renormalised.
    pub renormalized_vertices: usize,
    /// glTF node of each skeleton joint (for sampling clips).
    joint_nodes: Vec<usize>,
    /// Default local transform and parent of every glTF node.
    node_defaults: Vec<(Vec3, Quat, Vec3)>,
    node_parents: Vec<Option<usize>>,
    /// Maps glTF's world to the capture world (glTF +Y to `up`).
    up_axis: Affine3A,
}

/// The rotation taking glTF's +Y up axis to `up`.
pub fn gltf_to_capture(up: Vec3) -> Quat {
    Quat::from_rotation_arc(Vec3::Y, up.normalize())
}

impl Character {
    pub fn from_path(path: &Path, up: Vec3) -> Result<Character, CharacterError> {
        let file = path.display().to_string();
        let bytes =
            std::fs::read(path).map_err(|e| CharacterError::Read { file: file.clone(), message: e.to_string() })?;
        Self::from_slice(&bytes, &file, up)
    }

    /// Loads a `.gltf` (with embedded buffers) or `.glb` from memory; `file` names it in errors.
    pub fn from_slice(bytes: &[u8], file: &str, up: Vec3) -> Result<Character, CharacterError> {
        // The gltf crate (1.4) accepts values it cannot represent (an animation channel path
        // that is none of glTF's, a fuzz finding) and panics when they are read: such a panic
        // is the file's error.
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| Self::parse_slice(bytes, file, up))).unwrap_or_else(
            |_| {
                Err(CharacterError::Content {
                    file: file.to_string(),
                    message: "the glTF reader stopped on a value it cannot represent (an unknown enum such as an animation path, or an invalid reference)".to_string(),
                })
            },
        )
    }

    fn parse_slice(bytes: &[u8], file: &str, up: Vec3) -> Result<Character, CharacterError> {
        let (document, buffers, images) = gltf::import_slice(bytes)
            .map_err(|e| CharacterError::Read { file: file.to_string(), message: e.to_string() })?;
        let err = |message: String| CharacterError::Content { file: file.to_string(), message };
        let up_axis = Affine3A::from_quat(gltf_to_capture(up));

        let node_count = document.nodes().count();
        let node_parents = node_parents(&document).map_err(err)?;
        let node_defaults: Vec<(Vec3, Quat, Vec3)> = document
            .nodes()
            .map(|n| {
                let (t, r, s) = n.transform().decomposed();
                (Vec3::from(t), Quat::from_array(r).normalize(), Vec3::from(s))
            })
            .collect();

        let skinned: Vec<gltf::Node> = document.nodes().filter(|n| n.mesh().is_some() && n.skin().is_some()).collect();
        let skin = skinned
            .first()
            .and_then(|n| n.skin())
            .ok_or_else(|| err("no skinned mesh (a node with both a mesh and a skin)".into()))?;
        if skinned.iter().any(|n| n.skin().map(|s| s.index()) != Some(skin.index())) {
            return Err(err("skinned meshes use different skins; one skeleton per character is supported".into()));
        }

        // Skinned vertices land at `sum_j w_j J_j IBM_j v` in glTF's world; at the bind pose
        // `J_j IBM_j` is the skinned node's own world transform, which therefore places the
        // rest surface (and, times the inverse bind matrices, the rest skeleton).
        let mesh_world = node_world_default(skinned[0].index(), &node_defaults, &node_parents);
        let to_capture = up_axis * mesh_world;
        if skinned
            .iter()
            .any(|n| !node_world_default(n.index(), &node_defaults, &node_parents).abs_diff_eq(mesh_world, 1e-5))
        {
            tracing::warn!(
                "{file}: skinned nodes sit at different transforms; the first one's places the rest surface"
            );
        }

        // Joints in parents-first order: pre-order over the node tree.
        let skin_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let mut joint_nodes = Vec::new();
        let roots: Vec<usize> = (0..node_count).filter(|&n| node_parents[n].is_none()).collect();
        let mut stack: Vec<usize> = roots.into_iter().rev().collect();
        while let Some(n) = stack.pop() {
            if skin_nodes.contains(&n) {
                joint_nodes.push(n);
            }
            let children: Vec<usize> = document.nodes().nth(n).unwrap().children().map(|c| c.index()).collect();
            stack.extend(children.into_iter().rev());
        }
        let joint_of_node = |n: usize| joint_nodes.iter().position(|&j| j == n);
        let skin_to_joint: Vec<usize> = skin_nodes.iter().map(|&n| joint_of_node(n).unwrap()).collect();

        let reader = skin.reader(|b| Some(&buffers[b.index()]));
        let ibms: Vec<Mat4> = match reader.read_inverse_bind_matrices() {
            Some(m) => m.map(|m| Mat4::from_cols_array_2d(&m)).collect(),
            None => vec![Mat4::IDENTITY; skin_nodes.len()],
        };
        if ibms.len() != skin_nodes.len() {
            return Err(err(format!("skin has {} joints but {} inverse bind matrices", skin_nodes.len(), ibms.len())));
        }
        // Bind-pose world transform of every joint, in the capture frame.
        let mut bind = vec![Affine3A::IDENTITY; joint_nodes.len()];
        let mut worst_scale = 0.0f32;
        for (s, ibm) in ibms.iter().enumerate() {
            let (scale, rotation, translation) = ibm.inverse().to_scale_rotation_translation();
            worst_scale = worst_scale.max((scale - Vec3::ONE).abs().max_element());
            bind[skin_to_joint[s]] = to_capture * Affine3A::from_rotation_translation(rotation, translation);
        }
        if worst_scale > 1e-3 {
            tracing::warn!("{file}: bind matrices carry scale (up to {worst_scale:.3} from 1); it is ignored");
        }
        let mut joints = Vec::with_capacity(joint_nodes.len());
        for (j, &node) in joint_nodes.iter().enumerate() {
            let mut ancestor = node_parents[node];
            let parent = loop {
                match ancestor {
                    None => break None,
                    Some(a) => match joint_of_node(a) {
                        Some(p) => break Some(p),
                        None => ancestor = node_parents[a],
                    },
                }
            };
            let local = match parent {
                None => bind[j],
                Some(p) => bind[p].inverse() * bind[j],
            };
            let (_, rotation, translation) = local.to_scale_rotation_translation();
            let name =
                document.nodes().nth(node).unwrap().name().map(str::to_string).unwrap_or_else(|| format!("joint{j}"));
            joints.push(Joint { name, parent, offset: translation, rest_rotation: rotation.normalize() });
        }
        if joints.iter().filter(|j| j.parent.is_none()).count() != 1 {
            return Err(err("the skin's joints form more than one tree; a single root joint is required".into()));
        }
        let skeleton = Skeleton { joints };
        let joint_count = skeleton.len();

        // Geometry of every skinned primitive, concatenated.
        let mut mesh = TriMesh::default();
        let mut uvs: Vec<Vec2> = Vec::new();
        let mut has_uvs = true;
        let mut colors: Vec<Vec3> = Vec::new();
        let mut has_colors = true;
        let mut weights: Vec<f32> = Vec::new();
        let mut face_materials = Vec::new();
        let mut renormalized_vertices = 0usize;
        let mut zero_weight_vertices = 0usize;
        let default_material = document.materials().count() as u32;
        for node in &skinned {
            for primitive in node.mesh().unwrap().primitives() {
                if primitive.mode() != gltf::mesh::Mode::Triangles {
                    tracing::warn!(
                        "{file}: skipping a primitive of mode {:?}; only triangles are read",
                        primitive.mode()
                    );
                    continue;
                }
                let reader = primitive.reader(|b| Some(&buffers[b.index()]));
                let positions: Vec<Vec3> = reader
                    .read_positions()
                    .ok_or_else(|| err("primitive without POSITION".into()))?
                    .map(Vec3::from)
                    .collect();
                let base = mesh.positions.len() as u32;
                let count = positions.len();
                mesh.positions.extend(positions.iter().map(|&p| to_capture.transform_point3(p)));
                match reader.read_tex_coords(0) {
                    Some(t) if has_uvs => uvs.extend(t.into_f32().map(Vec2::from)),
                    _ => has_uvs = false,
                }
                match reader.read_colors(0) {
                    Some(c) if has_colors => colors.extend(c.into_rgb_f32().map(Vec3::from)),
                    _ => has_colors = false,
                }
                let mut rows = vec![0f32; count * joint_count];
                let mut set = 0;
                while let (Some(js), Some(ws)) = (reader.read_joints(set), reader.read_weights(set)) {
                    for (v, (j4, w4)) in js.into_u16().zip(ws.into_f32()).enumerate() {
                        for (&j, &w) in j4.iter().zip(&w4) {
                            let joint = *skin_to_joint.get(j as usize).ok_or_else(|| {
                                err(format!(
                                    "JOINTS_{set} refers to joint {j}, but the skin has {}",
                                    skin_to_joint.len()
                                ))
                            })?;
                            rows[v * joint_count + joint] += w;
                        }
                    }
                    set += 1;
                }
                if set == 0 {
                    return Err(err("skinned primitive without JOINTS_0 / WEIGHTS_0".into()));
                }
                for row in rows.chunks_mut(joint_count) {
                    let sum: f32 = row.iter().sum();
                    if sum <= 1e-8 {
                        zero_weight_vertices += 1;
                        row.fill(0.0);
                        row[0] = 1.0;
                    } else if (sum - 1.0).abs() > 1e-3 {
                        renormalized_vertices += 1;
                        row.iter_mut().for_each(|w| *w /= sum);
                    } else {
                        row.iter_mut().for_each(|w| *w /= sum);
                    }
                }
                weights.extend(rows);
                let indices: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..count as u32).collect(),
                };
                if !indices.len().is_multiple_of(3) || indices.iter().any(|&i| i as usize >= count) {
                    return Err(err("primitive indices are not whole triangles within its vertices".into()));
                }
                mesh.faces.extend(indices.chunks(3).map(|t| [base + t[0], base + t[1], base + t[2]]));
                let material = primitive.material().index().map_or(default_material, |m| m as u32);
                face_materials.extend(std::iter::repeat_n(material, indices.len() / 3));
            }
        }
        if mesh.faces.is_empty() {
            return Err(err("skinned meshes have no triangles".into()));
        }
        if renormalized_vertices > 0 {
            tracing::warn!(
                "{file}: {renormalized_vertices} vertices have skinning weights that do not sum to 1; they were divided by their sum"
            );
        }
        if zero_weight_vertices > 0 {
            tracing::warn!(
                "{file}: {zero_weight_vertices} vertices have no skinning weight; they follow the root joint"
            );
        }
        mesh.colors = (has_colors && !colors.is_empty()).then_some(colors);
        mesh.compute_normals();

        let mut materials: Vec<Material> = document
            .materials()
            .map(|m| {
                let pbr = m.pbr_metallic_roughness();
                let texture = pbr.base_color_texture().map(|info| to_rgba(&images[info.texture().source().index()]));
                Material {
                    name: m.name().unwrap_or("material").to_string(),
                    base_color: pbr.base_color_factor(),
                    texture,
                }
            })
            .collect();
        materials.push(Material { name: "default".into(), base_color: [1.0; 4], texture: None });

        let clips = document.animations().map(|a| read_clip(&a, &buffers)).collect();
        let name = Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().to_lowercase())
            .unwrap_or_else(|| "character".into());
        let bind_pose = Pose::rest(skeleton.len());
        Ok(Character {
            name,
            skeleton,
            mesh,
            bind_pose,
            uvs: (has_uvs && !uvs.is_empty()).then_some(uvs),
            weights,
            materials,
            face_materials,
            clips,
            renormalized_vertices,
            joint_nodes,
            node_defaults,
            node_parents,
            up_axis,
        })
    }

    /// A character without glTF animation clips, from its parts: `mesh` is the surface in
    /// `bind_pose`, `weights` are `[N, J]` rows summing to one.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        name: String,
        skeleton: Skeleton,
        mesh: TriMesh,
        bind_pose: Pose,
        uvs: Option<Vec<Vec2>>,
        weights: Vec<f32>,
        materials: Vec<Material>,
        face_materials: Vec<u32>,
    ) -> Character {
        Character {
            name,
            skeleton,
            mesh,
            bind_pose,
            uvs,
            weights,
            materials,
            face_materials,
            clips: Vec::new(),
            renormalized_vertices: 0,
            joint_nodes: Vec::new(),
            node_defaults: Vec::new(),
            node_parents: Vec::new(),
            up_axis: Affine3A::IDENTITY,
        }
    }

    /// World transforms of all glTF nodes at time `t` of a clip (`None`: default pose), in
    /// glTF's frame.
    fn node_globals(&self, clip: Option<&Clip>, t: f32) -> Vec<Affine3A> {
        let mut local: Vec<(Vec3, Quat, Vec3)> = self.node_defaults.clone();
        if let Some(clip) = clip {
            for (node, tracks) in &clip.nodes {
                let (tr, rot, sc) = &mut local[*node];
                if let Some(track) = &tracks.translation {
                    *tr = track.sample(t);
                }
                if let Some(track) = &tracks.rotation {
                    *rot = track.sample(t).normalize();
                }
                if let Some(track) = &tracks.scale {
                    *sc = track.sample(t);
                }
            }
        }
        let mut global: Vec<Option<Affine3A>> = vec![None; local.len()];
        fn resolve(
            n: usize,
            local: &[(Vec3, Quat, Vec3)],
            parents: &[Option<usize>],
            global: &mut [Option<Affine3A>],
        ) -> Affine3A {
            if let Some(g) = global[n] {
                return g;
            }
            let (t, r, s) = local[n];
            let own = Affine3A::from_scale_rotation_translation(s, r, t);
            let g = match parents[n] {
                None => own,
                Some(p) => resolve(p, local, parents, global) * own,
            };
            global[n] = Some(g);
            g
        }
        (0..local.len()).map(|n| resolve(n, &local, &self.node_parents, &mut global)).collect()
    }

    /// The pose of the skeleton at time `t` of clip `clip`. Joint translations other than
    /// the root's cannot vary in the capture format; the largest deviation from the rest
    /// offsets is returned with the pose so callers can warn.
    pub fn pose_at(&self, clip: usize, t: f32) -> (Pose, f32) {
        let globals = self.node_globals(Some(&self.clips[clip]), t);
        let world: Vec<Affine3A> = self.joint_nodes.iter().map(|&n| self.up_axis * globals[n]).collect();
        let mut pose = Pose::rest(self.skeleton.len());
        let mut deviation = 0.0f32;
        for (j, joint) in self.skeleton.joints.iter().enumerate() {
            let local = match joint.parent {
                None => world[j],
                Some(p) => world[p].inverse() * world[j],
            };
            let (_, rotation, translation) = local.to_scale_rotation_translation();
            pose.rotations[j] = quat_to_axis_angle(joint.rest_rotation.inverse() * rotation.normalize());
            match joint.parent {
                None => pose.root_translation = translation - joint.offset,
                Some(_) => deviation = deviation.max((translation - joint.offset).length()),
            }
        }
        (pose, deviation)
    }

    /// `count` poses of a clip sampled at `fps` from `offset` seconds, looping past its end.
    pub fn sample_clip(&self, clip: usize, fps: f32, count: usize, offset: f32) -> Vec<Pose> {
        let c = &self.clips[clip];
        let duration = c.duration().max(1e-6);
        let mut worst = 0.0f32;
        let poses = (0..count)
            .map(|k| {
                let t = c.start + (offset + k as f32 / fps).rem_euclid(duration);
                let (pose, deviation) = self.pose_at(clip, t);
                worst = worst.max(deviation);
                pose
            })
            .collect();
        if worst > 1e-4 {
            tracing::warn!(
                "clip '{}' moves non-root joints by up to {worst:.4} m from their rest offsets; the capture format keeps bone lengths fixed",
                c.name
            );
        }
        poses
    }
}

/// Each node's parent. glTF's node hierarchy is a forest (glTF 2.0, section 3.5.3: no node is
/// the child of two nodes, and no node is its own ancestor); a file that breaks that is an
/// error, since every walk up the hierarchy would otherwise never end.
fn node_parents(document: &gltf::Document) -> Result<Vec<Option<usize>>, String> {
    let count = document.nodes().count();
    let mut parents = vec![None; count];
    for node in document.nodes() {
        for child in node.children() {
            if let Some(other) = parents[child.index()].replace(node.index()) {
                return Err(format!(
                    "node {} is a child of both node {other} and node {}; the node hierarchy must be a forest",
                    child.index(),
                    node.index()
                ));
            }
        }
    }
    for start in 0..count {
        let (mut at, mut steps) = (parents[start], 0);
        while let Some(n) = at {
            steps += 1;
            if steps > count {
                return Err(format!("node {start} is its own ancestor; the node hierarchy must be a forest"));
            }
            at = parents[n];
        }
    }
    Ok(parents)
}

/// Default world transform of a glTF node (product of its ancestors' local transforms).
fn node_world_default(node: usize, defaults: &[(Vec3, Quat, Vec3)], parents: &[Option<usize>]) -> Affine3A {
    let mut world = Affine3A::IDENTITY;
    let mut at = Some(node);
    while let Some(n) = at {
        let (t, r, s) = defaults[n];
        world = Affine3A::from_scale_rotation_translation(s, r, t) * world;
        at = parents[n];
    }
    world
}

fn to_rgba(data: &gltf::image::Data) -> image::RgbaImage {
    use gltf::image::Format;
    let (w, h) = (data.width, data.height);
    let px = &data.pixels;
    let rgba: Vec<u8> = match data.format {
        Format::R8 => px.iter().flat_map(|&r| [r, r, r, 255]).collect(),
        Format::R8G8 => px.chunks(2).flat_map(|c| [c[0], c[1], 0, 255]).collect(),
        Format::R8G8B8 => px.chunks(3).flat_map(|c| [c[0], c[1], c[2], 255]).collect(),
        Format::R8G8B8A8 => px.clone(),
        // 16-bit and float formats: take the high byte of each 16-bit channel.
        Format::R16G16B16 => px.chunks(6).flat_map(|c| [c[1], c[3], c[5], 255]).collect(),
        Format::R16G16B16A16 => px.chunks(8).flat_map(|c| [c[1], c[3], c[5], c[7]]).collect(),
        _ => vec![255; (w * h * 4) as usize],
    };
    image::RgbaImage::from_raw(w, h, rgba)
        .unwrap_or_else(|| image::RgbaImage::from_pixel(w.max(1), h.max(1), image::Rgba([255; 4])))
}

fn read_clip(animation: &gltf::Animation, buffers: &[gltf::buffer::Data]) -> Clip {
    use gltf::animation::util::ReadOutputs;
    let mut nodes: Vec<(usize, NodeTracks)> = Vec::new();
    let (mut start, mut end) = (f32::INFINITY, f32::NEG_INFINITY);
    for channel in animation.channels() {
        let reader = channel.reader(|b| Some(&buffers[b.index()]));
        let (Some(inputs), Some(outputs)) = (reader.read_inputs(), reader.read_outputs()) else {
            continue;
        };
        let times: Vec<f32> = inputs.collect();
        if times.is_empty() {
            continue;
        }
        start = start.min(times[0]);
        end = end.max(*times.last().unwrap());
        let interpolation = match channel.sampler().interpolation() {
            gltf::animation::Interpolation::Step => Interpolation::Step,
            gltf::animation::Interpolation::Linear => Interpolation::Linear,
            gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
        };
        let node = channel.target().node().index();
        let slot = match nodes.iter().position(|(n, _)| *n == node) {
            Some(i) => i,
            None => {
                nodes.push((node, NodeTracks::default()));
                nodes.len() - 1
            }
        };
        let tracks = &mut nodes[slot].1;
        match outputs {
            ReadOutputs::Translations(v) => {
                tracks.translation = Some(Track { times, values: v.map(Vec3::from).collect(), interpolation })
            }
            ReadOutputs::Rotations(v) => {
                tracks.rotation =
                    Some(Track { times, values: v.into_f32().map(Quat::from_array).collect(), interpolation })
            }
            ReadOutputs::Scales(v) => {
                tracks.scale = Some(Track { times, values: v.map(Vec3::from).collect(), interpolation })
            }
            ReadOutputs::MorphTargetWeights(_) => {}
        }
    }
    if !start.is_finite() {
        (start, end) = (0.0, 0.0);
    }
    Clip { name: animation.name().unwrap_or("clip").to_string(), start, end, nodes }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fuzz finding: an animation channel whose path is not one of glTF's made gltf-json
    /// panic while validating. It is the file's error now.
    #[test]
    fn an_invalid_animation_path_is_an_error_not_a_panic() {
        // The embedded CesiumMan with one channel path spoilt, as the fuzzer found it.
        let text = std::str::from_utf8(crate::default_capture::CESIUM_MAN_GLTF).unwrap();
        let spoilt = text.replacen("\"path\":\"translation\"", "\"path\":\"transla\u{7f}ion\"", 1);
        assert_ne!(spoilt, text);
        let error = Character::from_slice(spoilt.as_bytes(), "bad.gltf", Vec3::Z).expect_err("read a bad glTF");
        assert!(error.to_string().contains("bad.gltf"), "{error}");
    }

    /// A fuzz finding: a node made its own ancestor sent the walk up the hierarchy round for
    /// ever. A hierarchy that is not a forest is the file's error now.
    #[test]
    fn a_node_hierarchy_with_a_cycle_or_two_parents_is_an_error() {
        let text = std::str::from_utf8(crate::default_capture::CESIUM_MAN_GLTF).unwrap();
        let original: serde_json::Value = serde_json::from_str(text).unwrap();
        let nodes = original["nodes"].as_array().unwrap();
        let (parent, child) = nodes
            .iter()
            .enumerate()
            .find_map(|(i, n)| Some((i, n["children"].as_array()?.first()?.as_u64()? as usize)))
            .unwrap();
        let other = (0..nodes.len()).find(|&n| n != parent && n != child).unwrap();
        for (edit, expected) in [((child, parent), "its own ancestor"), ((other, child), "a child of both")] {
            let mut spoilt = original.clone();
            let children =
                spoilt["nodes"][edit.0].as_object_mut().unwrap().entry("children").or_insert(serde_json::json!([]));
            children.as_array_mut().unwrap().push(serde_json::json!(edit.1));
            let bytes = serde_json::to_vec(&spoilt).unwrap();
            let error = Character::from_slice(&bytes, "bad.gltf", Vec3::Z).expect_err("read a bad glTF");
            assert!(error.to_string().contains("bad.gltf") && error.to_string().contains(expected), "{error}");
        }
    }
}
