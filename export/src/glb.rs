//! A binary glTF 2.0 file (GLB) of a skinned, morph-targeted, animated character: one mesh
//! with a skin over the skeleton's node hierarchy, K morph targets and one animation of joint
//! rotations, root translation and morph weights. Written with serde_json against the glTF
//! 2.0 specification (the `gltf` crate only reads); the tests validate it with the Khronos
//! validator and read it back with the `gltf` crate.

use glam::{Affine3A, Mat4, Quat, Vec3};
use serde_json::{Value, json};

use crate::skin_bake::INFLUENCES;

/// Everything the GLB holds, in the capture's units (metres) and frame.
pub struct GlbCharacter<'a> {
    pub name: &'a str,
    pub positions: &'a [Vec3],
    pub normals: &'a [Vec3],
    /// Linear RGB in [0, 1].
    pub colors: &'a [Vec3],
    pub faces: &'a [[u32; 3]],
    pub influences: &'a [[(u16, f32); INFLUENCES]],
    pub joint_names: Vec<String>,
    pub parents: Vec<Option<usize>>,
    /// Rest local transform of every joint: translation and rotation.
    pub rest: Vec<(Vec3, Quat)>,
    /// `G_j(canonical)^-1`, so that the template (in the canonical pose) is the bind pose.
    pub inverse_bind: Vec<Affine3A>,
    pub targets: &'a [Vec<Vec3>],
    pub target_names: Vec<String>,
    /// Keyframe times in seconds, increasing.
    pub times: Vec<f32>,
    /// Per keyframe: local rotation of every joint, root translation, morph weights `[K]`.
    pub rotations: Vec<Vec<Quat>>,
    pub root_translations: Vec<Vec3>,
    pub morph_weights: Vec<Vec<f32>>,
}

impl GlbCharacter<'_> {
    /// The first array holding a value that is not finite, if any: a GLB of NaN loads in
    /// no viewer, so none is written.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let vec3s = |v: &[Vec3]| v.iter().all(|p| p.is_finite());
        let checks: [(&'static str, bool); 11] = [
            ("a template position", vec3s(self.positions)),
            ("a normal", vec3s(self.normals)),
            ("a colour", vec3s(self.colors)),
            ("a skinning weight", self.influences.iter().flatten().all(|(_, w)| w.is_finite())),
            ("a rest transform", self.rest.iter().all(|(t, q)| t.is_finite() && q.is_finite())),
            ("an inverse bind matrix", self.inverse_bind.iter().all(|g| g.is_finite())),
            ("a morph target", self.targets.iter().all(|t| vec3s(t))),
            ("a keyframe time", self.times.iter().all(|t| t.is_finite())),
            ("a joint rotation", self.rotations.iter().flatten().all(|q| q.is_finite())),
            ("a root translation", vec3s(&self.root_translations)),
            ("a morph weight", self.morph_weights.iter().flatten().all(|w| w.is_finite())),
        ];
        checks.into_iter().find(|(_, ok)| !ok).map(|(what, _)| what)
    }
}

struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

impl Builder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut view = json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    fn floats(&mut self, values: &[f32], kind: &str, width: usize, target: Option<u32>, bounds: bool) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, target);
        let mut accessor =
            json!({ "bufferView": view, "componentType": FLOAT, "count": values.len() / width, "type": kind });
        if bounds {
            let column = |a: usize| values.iter().skip(a).step_by(width).copied();
            accessor["min"] = json!((0..width).map(|a| column(a).fold(f32::INFINITY, f32::min)).collect::<Vec<_>>());
            accessor["max"] =
                json!((0..width).map(|a| column(a).fold(f32::NEG_INFINITY, f32::max)).collect::<Vec<_>>());
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    fn vec3s(&mut self, values: &[Vec3], bounds: bool) -> usize {
        let flat: Vec<f32> = values.iter().flat_map(|v| v.to_array()).collect();
        self.floats(&flat, "VEC3", 3, Some(ARRAY_BUFFER), bounds)
    }
}

fn trs(translation: Vec3, rotation: Quat) -> Value {
    json!({ "translation": translation.to_array(), "rotation": rotation.normalize().to_array() })
}

/// The GLB bytes.
pub fn write_glb(c: &GlbCharacter) -> Vec<u8> {
    let mut b = Builder { bin: Vec::new(), views: Vec::new(), accessors: Vec::new() };
    let j = c.joint_names.len();
    let position = b.vec3s(c.positions, true);
    let normal = b.vec3s(c.normals, false);
    let color = b.vec3s(c.colors, false);
    // glTF wants joint 0 wherever a weight is zero (ACCESSOR_JOINTS_USED_ZERO_WEIGHT).
    let joint_bytes: Vec<u8> = c
        .influences
        .iter()
        .flat_map(|inf| inf.iter().flat_map(|&(j, w)| if w == 0.0 { 0u16 } else { j }.to_le_bytes()))
        .collect();
    let joints_view = b.view(&joint_bytes, Some(ARRAY_BUFFER));
    b.accessors.push(json!({ "bufferView": joints_view, "componentType": UNSIGNED_SHORT, "count": c.influences.len(), "type": "VEC4" }));
    let joints = b.accessors.len() - 1;
    let weight_values: Vec<f32> = c.influences.iter().flat_map(|inf| inf.iter().map(|(_, w)| *w)).collect();
    let weights = b.floats(&weight_values, "VEC4", 4, Some(ARRAY_BUFFER), false);
    let index_bytes: Vec<u8> = c.faces.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
    let index_view = b.view(&index_bytes, Some(ELEMENT_ARRAY_BUFFER));
    b.accessors.push(json!({ "bufferView": index_view, "componentType": UNSIGNED_INT, "count": 3 * c.faces.len(), "type": "SCALAR" }));
    let indices = b.accessors.len() - 1;
    let targets: Vec<Value> = c.targets.iter().map(|t| json!({ "POSITION": b.vec3s(t, true) })).collect();
    let ibm: Vec<f32> = c.inverse_bind.iter().flat_map(|m| Mat4::from(*m).to_cols_array()).collect();
    let inverse_bind = b.floats(&ibm, "MAT4", 16, None, false);

    // Node 0 is the mesh; nodes 1.. are the joints in skeleton order.
    let mut nodes = vec![json!({ "name": c.name, "mesh": 0, "skin": 0 })];
    for (i, name) in c.joint_names.iter().enumerate() {
        let mut node = trs(c.rest[i].0, c.rest[i].1);
        node["name"] = json!(name);
        let children: Vec<usize> = (0..j).filter(|&k| c.parents[k] == Some(i)).map(|k| k + 1).collect();
        if !children.is_empty() {
            node["children"] = json!(children);
        }
        nodes.push(node);
    }
    let roots: Vec<usize> = (0..j).filter(|&k| c.parents[k].is_none()).map(|k| k + 1).collect();

    let mut primitive = json!({
        "attributes": { "POSITION": position, "NORMAL": normal, "COLOR_0": color, "JOINTS_0": joints, "WEIGHTS_0": weights },
        "indices": indices, "material": 0, "mode": 4
    });
    let mut mesh = json!({ "name": c.name, "primitives": [] });
    if !targets.is_empty() {
        primitive["targets"] = json!(targets);
        mesh["weights"] = json!(vec![0.0f32; targets.len()]);
        mesh["extras"] = json!({ "targetNames": c.target_names });
    }
    mesh["primitives"] = json!([primitive]);

    let mut animations = Vec::new();
    if !c.times.is_empty() {
        let input = b.floats(&c.times, "SCALAR", 1, None, true);
        let (mut samplers, mut channels) = (Vec::new(), Vec::new());
        let mut channel = |output: usize, node: usize, path: &str, samplers: &mut Vec<Value>| {
            samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
            channels.push(json!({ "sampler": samplers.len() - 1, "target": { "node": node, "path": path } }));
        };
        for joint in 0..j {
            let values: Vec<f32> = c.rotations.iter().flat_map(|r| r[joint].normalize().to_array()).collect();
            let output = b.floats(&values, "VEC4", 4, None, false);
            channel(output, joint + 1, "rotation", &mut samplers);
        }
        for &root in &roots {
            let values: Vec<f32> =
                c.root_translations.iter().flat_map(|t| (c.rest[root - 1].0 + *t).to_array()).collect();
            let output = b.floats(&values, "VEC3", 3, None, false);
            channel(output, root, "translation", &mut samplers);
        }
        if !c.targets.is_empty() {
            let values: Vec<f32> = c.morph_weights.iter().flatten().copied().collect();
            let output = b.floats(&values, "SCALAR", 1, None, false);
            channel(output, 0, "weights", &mut samplers);
        }
        animations.push(json!({ "name": "motion", "samplers": samplers, "channels": channels }));
    }

    let mut gltf = json!({
        "asset": { "version": "2.0", "generator": concat!("vinecs export ", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "name": c.name, "nodes": std::iter::once(0).chain(roots.iter().copied()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "meshes": [mesh],
        "skins": [{ "name": c.name, "inverseBindMatrices": inverse_bind, "joints": (1..=j).collect::<Vec<_>>(), "skeleton": roots[0] }],
        "materials": [{ "name": "albedo", "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 } }],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{ "byteLength": 0 }],
    });
    if !animations.is_empty() {
        gltf["animations"] = json!(animations);
    }
    b.bin.resize(b.bin.len().next_multiple_of(4), 0);
    gltf["buffers"][0]["byteLength"] = json!(b.bin.len());
    let text = serde_json::to_vec(&gltf).expect("glTF JSON serialises");
    vinecs_datasets::glb_container::glb_container(&text, Some(&b.bin))
}
