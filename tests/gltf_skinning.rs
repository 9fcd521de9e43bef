//! CesiumMan's walk posed by our kinematics and LBS against glTF 2.0 skinning written out
//! here from the specification: node hierarchy, linear keyframes, joint matrices
//! `J_j IBM_j`, and `v' = sum_j w_j J_j IBM_j v`.

use glam::{Mat4, Quat, Vec3};
use vinecs::Pose;
use vinecs::lbs::linear_blend_skinning;
use vinecs_datasets::default_capture::{CESIUM_MAN_GLTF, cesium_man};

/// (node, property, key times, values as `[f32; 4]`).
type Channel = (usize, gltf::animation::Property, Vec<f32>, Vec<[f32; 4]>);

struct Reference {
    parents: Vec<Option<usize>>,
    defaults: Vec<(Vec3, Quat, Vec3)>,
    channels: Vec<Channel>,
    joints: Vec<usize>,
    ibms: Vec<Mat4>,
    positions: Vec<Vec3>,
    influences: Vec<Vec<(usize, f32)>>,
}

fn reference() -> Reference {
    let (doc, buffers, _) = gltf::import_slice(CESIUM_MAN_GLTF).unwrap();
    let mut parents = vec![None; doc.nodes().count()];
    for n in doc.nodes() {
        for c in n.children() {
            parents[c.index()] = Some(n.index());
        }
    }
    let defaults = doc
        .nodes()
        .map(|n| {
            let (t, r, s) = n.transform().decomposed();
            (Vec3::from(t), Quat::from_array(r), Vec3::from(s))
        })
        .collect();
    let animation = doc.animations().next().unwrap();
    let channels = animation
        .channels()
        .map(|c| {
            let reader = c.reader(|b| Some(&buffers[b.index()]));
            let times: Vec<f32> = reader.read_inputs().unwrap().collect();
            use gltf::animation::util::ReadOutputs::*;
            let values: Vec<[f32; 4]> = match reader.read_outputs().unwrap() {
                Translations(v) | Scales(v) => v.map(|x| [x[0], x[1], x[2], 0.0]).collect(),
                Rotations(r) => r.into_f32().collect(),
                MorphTargetWeights(_) => unreachable!(),
            };
            assert_eq!(c.sampler().interpolation(), gltf::animation::Interpolation::Linear);
            (c.target().node().index(), c.target().property(), times, values)
        })
        .collect();
    let node = doc.nodes().find(|n| n.skin().is_some()).unwrap();
    let skin = node.skin().unwrap();
    let joints = skin.joints().map(|j| j.index()).collect();
    let ibms = skin
        .reader(|b| Some(&buffers[b.index()]))
        .read_inverse_bind_matrices()
        .unwrap()
        .map(|m| Mat4::from_cols_array_2d(&m))
        .collect();
    let primitive = node.mesh().unwrap().primitives().next().unwrap();
    let reader = primitive.reader(|b| Some(&buffers[b.index()]));
    let positions = reader.read_positions().unwrap().map(Vec3::from).collect();
    let influences = reader
        .read_joints(0)
        .unwrap()
        .into_u16()
        .zip(reader.read_weights(0).unwrap().into_f32())
        .map(|(j, w)| {
            let sum: f32 = w.iter().sum();
            (0..4).map(|k| (j[k] as usize, w[k] / sum)).collect()
        })
        .collect();
    Reference { parents, defaults, channels, joints, ibms, positions, influences }
}

impl Reference {
    /// Skinned vertices at time `t`, in glTF's frame. With `bind_offsets`, non-root joints
    /// keep the translation relative to their parent that the inverse bind matrices imply.
    fn skin(&self, t: f32, bind_offsets: bool) -> Vec<Vec3> {
        let mut local = self.defaults.clone();
        for (node, property, times, values) in &self.channels {
            let k = times.partition_point(|&x| x <= t).clamp(1, times.len() - 1) - 1;
            let s = ((t - times[k]) / (times[k + 1] - times[k])).clamp(0.0, 1.0);
            let (a, b) = (values[k], values[k + 1]);
            use gltf::animation::Property::*;
            match property {
                Translation => local[*node].0 = Vec3::from_slice(&a[..3]).lerp(Vec3::from_slice(&b[..3]), s),
                Rotation => local[*node].1 = Quat::from_array(a).slerp(Quat::from_array(b), s),
                Scale => local[*node].2 = Vec3::from_slice(&a[..3]).lerp(Vec3::from_slice(&b[..3]), s),
                MorphTargetWeights => {}
            }
        }
        if bind_offsets {
            for (j, &node) in self.joints.iter().enumerate() {
                let parent = self.parents[node].unwrap();
                if let Some(p) = self.joints.iter().position(|&n| n == parent) {
                    local[node].0 = (self.ibms[p] * self.ibms[j].inverse()).w_axis.truncate();
                }
            }
        }
        let world = |mut n: usize| {
            let mut m = Mat4::IDENTITY;
            loop {
                let (t, r, s) = local[n];
                m = Mat4::from_scale_rotation_translation(s, r, t) * m;
                match self.parents[n] {
                    Some(p) => n = p,
                    None => return m,
                }
            }
        };
        let joint_matrices: Vec<Mat4> = self.joints.iter().zip(&self.ibms).map(|(&n, ibm)| world(n) * *ibm).collect();
        self.positions
            .iter()
            .zip(&self.influences)
            .map(|(&v, inf)| inf.iter().map(|&(j, w)| joint_matrices[j].transform_point3(v) * w).sum())
            .collect()
    }
}

/// glTF is Y-up, captures are Z-up: (x, y, z) -> (x, -z, y).
fn to_capture(v: Vec3) -> Vec3 {
    Vec3::new(v.x, -v.z, v.y)
}

fn ours(poses: &[Pose]) -> Vec<Vec<Vec3>> {
    let character = cesium_man().unwrap();
    let rest = Pose::rest(character.skeleton.len());
    poses
        .iter()
        .map(|pose| {
            linear_blend_skinning(
                &character.mesh.positions,
                &character.weights,
                &character.skeleton.skinning_transforms(&rest, pose),
            )
        })
        .collect()
}

fn max_error(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (*x - to_capture(*y)).length()).fold(0.0, f32::max)
}

#[test]
fn weights_that_do_not_sum_to_one_are_counted() {
    let character = cesium_man().unwrap();
    assert_eq!(character.renormalized_vertices, 210);
    for row in character.weights.chunks(character.skeleton.len()) {
        assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
}

#[test]
fn walk_matches_gltf_skinning_on_every_frame() {
    let reference = reference();
    let character = cesium_man().unwrap();
    // Every key of the clip (24 fps), then times between keys.
    for offset in [0.0, 0.37 / 24.0] {
        let poses = character.sample_clip(0, 24.0, 48, offset);
        for (k, posed) in ours(&poses).iter().enumerate() {
            let t = offset + k as f32 / 24.0;
            let error = max_error(posed, &reference.skin(t, true));
            assert!(error < 1e-5, "frame {k} (t = {t:.4} s): max vertex error {error:.2e} m");
        }
    }
}

/// The clip itself holds five joints 0.4-3.0 mm away from the bind skeleton (constant
/// animated translations). The capture format fixes bone offsets, so that much of the file's
/// own animation cannot be represented; the surface stays within it.
#[test]
fn walk_stays_within_the_clips_bone_offset_change_of_the_raw_file() {
    let reference = reference();
    let character = cesium_man().unwrap();
    let poses = character.sample_clip(0, 24.0, 48, 0.0);
    let worst = ours(&poses)
        .iter()
        .enumerate()
        .map(|(k, posed)| max_error(posed, &reference.skin(k as f32 / 24.0, false)))
        .fold(0.0, f32::max);
    println!("max vertex distance to the unmodified file's skinning: {:.2} mm", worst * 1e3);
    assert!(worst < 4e-3, "{worst}");
}
