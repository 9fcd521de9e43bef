//! Bone-heat initial skinning on CesiumMan's rest mesh and skeleton against the artist's
//! weights: argmax agreement and the walk posed with each.

use vinecs::Pose;
use vinecs::bone_heat::{BoneHeatOptions, argmax_joints, bone_heat_weights};
use vinecs::decimate::weld;
use vinecs::lbs::linear_blend_skinning;
use vinecs::raycast::RayScene;
use vinecs_datasets::default_capture::cesium_man;

#[test]
fn bone_heat_agrees_with_the_artist_on_cesium_man() {
    let character = cesium_man().unwrap();
    let welded = weld(&character.mesh);
    let mesh = &welded.mesh;
    let j = character.skeleton.len();
    let rest = Pose::rest(j);
    let joints = character.skeleton.joint_positions(&rest);
    let scene = RayScene::new(mesh).unwrap();
    let (weights, report) =
        bone_heat_weights(mesh, &scene, &character.skeleton, &joints, &BoneHeatOptions::default()).unwrap();
    println!("{} vertices (welded from {}): {report:?}", mesh.vertex_count(), character.mesh.vertex_count());
    assert_eq!(report.heated + report.diffused + report.transferred, mesh.vertex_count());
    assert!(weights.iter().all(|w| w.is_finite() && *w >= 0.0));
    for row in weights.chunks(j) {
        assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    }

    let artist: Vec<f32> =
        welded.source.iter().flat_map(|&s| character.weights[s as usize * j..][..j].to_vec()).collect();
    let ours = argmax_joints(&weights, j);
    let theirs = argmax_joints(&artist, j);
    let agree = ours.iter().zip(&theirs).filter(|(a, b)| a == b).count() as f64 / ours.len() as f64;
    println!("argmax agreement with the artist: {:.1}%", 100.0 * agree);
    assert!(agree >= 0.80, "{agree}");

    // Pinocchio's rule (no bone for leaf joints) hands CesiumMan's head, hands and feet to
    // their parents, which is where the artist's rig disagrees.
    let (pinocchio, _) =
        bone_heat_weights(mesh, &scene, &character.skeleton, &joints, &BoneHeatOptions { leaf_bones: false }).unwrap();
    let strict =
        argmax_joints(&pinocchio, j).iter().zip(&theirs).filter(|(a, b)| a == b).count() as f64 / ours.len() as f64;
    println!("argmax agreement without leaf bones: {:.1}%", 100.0 * strict);

    let (mut sum, mut count, mut worst) = (0.0f64, 0usize, 0.0f32);
    for pose in character.sample_clip(0, 24.0, 48, 0.0) {
        let g = character.skeleton.skinning_transforms(&rest, &pose);
        let a = linear_blend_skinning(&mesh.positions, &weights, &g);
        let b = linear_blend_skinning(&mesh.positions, &artist, &g);
        for (p, q) in a.iter().zip(&b) {
            let e = (*p - *q).length();
            sum += e as f64;
            count += 1;
            worst = worst.max(e);
        }
    }
    let mean = sum / count as f64;
    println!("walk with bone-heat vs artist weights: mean {:.2} cm, max {:.2} cm", mean * 100.0, worst * 100.0);
    assert!(mean < 0.03, "{mean}");
    assert!(worst < 0.10, "{worst}");
}

/// A closed shell around the whole body sees no bone (every segment crosses the body's
/// surface): its vertices copy the weights of the nearest body vertex, never NaN.
#[test]
fn parts_that_see_no_bone_take_the_nearest_body_weights() {
    let character = cesium_man().unwrap();
    let mut mesh = weld(&character.mesh).mesh;
    let body = mesh.vertex_count();
    let (lo, hi) = mesh.bounds();
    let (lo, hi) = (lo - glam::Vec3::splat(0.05), hi + glam::Vec3::splat(0.05));
    for k in 0..8u32 {
        mesh.positions.push(glam::Vec3::new(
            [lo.x, hi.x][(k & 1) as usize],
            [lo.y, hi.y][((k >> 1) & 1) as usize],
            [lo.z, hi.z][((k >> 2) & 1) as usize],
        ));
    }
    let b = body as u32;
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        mesh.faces.push([b + q[0], b + q[1], b + q[2]]);
        mesh.faces.push([b + q[0], b + q[2], b + q[3]]);
    }
    let j = character.skeleton.len();
    let joints = character.skeleton.joint_positions(&Pose::rest(j));
    let scene = RayScene::new(&mesh).unwrap();
    let (weights, report) =
        bone_heat_weights(&mesh, &scene, &character.skeleton, &joints, &BoneHeatOptions::default()).unwrap();
    println!("{report:?}");
    assert_eq!(report.transferred, 8);
    for v in body..body + 8 {
        let row = &weights[v * j..][..j];
        assert!(row.iter().all(|w| w.is_finite()) && (row.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        let nearest = (0..body)
            .min_by(|&a, &c| {
                (mesh.positions[a] - mesh.positions[v])
                    .length()
                    .total_cmp(&(mesh.positions[c] - mesh.positions[v]).length())
            })
            .unwrap();
        assert_eq!(row, &weights[nearest * j..][..j]);
    }
}

/// On a production rig (one-axis chains, scale, twist and end-effector joints at CesiumMan's
/// joints) bone heat weights only skinning joints, and gives the body the plain rig's parts:
/// no point-sized bone splits a chain, no helper leaf runs down a limb.
#[test]
fn bone_heat_on_a_production_rig_keeps_the_plain_rigs_parts() {
    use vinecs::skinning_joints::skinning_joints;
    use vinecs_datasets::generator::ProductionRig;

    let character = cesium_man().unwrap();
    let mesh = weld(&character.mesh).mesh;
    let scene = RayScene::new(&mesh).unwrap();
    let plain = &character.skeleton;
    assert!(skinning_joints(plain).iter().all(|&s| s), "every joint of a plain rig is a skinning joint");
    let rig = ProductionRig::new(plain);
    let heat = |skeleton: &vinecs::Skeleton| {
        let joints = skeleton.joint_positions(&Pose::rest(skeleton.len()));
        bone_heat_weights(&mesh, &scene, skeleton, &joints, &BoneHeatOptions::default()).unwrap().0
    };
    let (expected, weights) = (heat(plain), heat(&rig.skeleton));
    let (jp, j) = (plain.len(), rig.skeleton.len());
    let skinning = skinning_joints(&rig.skeleton);
    // Each production joint's plain joint: the one whose name it extends.
    let owner: Vec<usize> = rig
        .skeleton
        .joints
        .iter()
        .map(|joint| {
            let stem = ["Scale", "EE", "Twist", "_t", "_rz", "_rx", "_ry"]
                .iter()
                .find_map(|suffix| joint.name.strip_suffix(suffix))
                .unwrap_or(&joint.name);
            plain.find(stem).unwrap_or(0)
        })
        .collect();
    let mut mapped = vec![0f32; mesh.vertex_count() * jp];
    for (v, row) in weights.chunks(j).enumerate() {
        for (k, &w) in row.iter().enumerate() {
            assert!(w == 0.0 || skinning[k], "vertex {v} has weight {w} on {}", rig.skeleton.joints[k].name);
            mapped[v * jp + owner[k]] += w;
        }
    }
    let worst = mapped.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    let agree = argmax_joints(&mapped, jp).iter().zip(argmax_joints(&expected, jp)).filter(|(a, b)| **a == *b).count();
    println!(
        "production vs plain bone heat: argmax agreement {agree} of {}, worst difference {worst:.3}",
        mesh.vertex_count()
    );
    // What differs is next to the leaves: an end effector's bone starts half a bone past the
    // leaf and so reaches a little farther.
    assert!(agree as f64 >= 0.99 * mesh.vertex_count() as f64, "{agree}");
    assert!(worst < 0.2, "{worst}");
}
