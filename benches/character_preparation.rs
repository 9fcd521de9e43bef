//! Bone heat on a 20k-vertex mesh with 24 joints, and visibility of 20k vertices from 12
//! views in rays per second (against the 5-10 M rays/s per core that Embree's batched
//! occlusion reaches on these machines). The mesh is CesiumMan, welded, subdivided twice and
//! decimated to 20k vertices; the skeleton is CesiumMan's with five bones split in two.
//!
//! cargo bench --workspace --bench character_preparation

use std::time::Instant;

use glam::Vec3;
use vinecs::bone_heat::{BoneHeatOptions, bone_heat_weights};
use vinecs::decimate::{decimate, weld};
use vinecs::raycast::RayScene;
use vinecs::skeleton::Joint;
use vinecs::visibility::visibility_masks;
use vinecs::{Pose, Skeleton};
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{UP, rig};

const REPEATS: usize = 5;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// The skeleton with the `extra` longest bones split at their midpoints, as world positions.
fn split_bones(skeleton: &Skeleton, positions: &[Vec3], extra: usize) -> (Skeleton, Vec<Vec3>) {
    let mut bones: Vec<(f32, usize)> = (1..skeleton.len())
        .map(|c| ((positions[c] - positions[skeleton.joints[c].parent.unwrap()]).length(), c))
        .collect();
    bones.sort_by(|a, b| b.0.total_cmp(&a.0));
    let split: Vec<usize> = bones.iter().take(extra).map(|b| b.1).collect();
    let mut joints: Vec<Joint> = Vec::new();
    let mut world: Vec<Vec3> = Vec::new();
    let mut index = vec![0usize; skeleton.len()];
    for (j, joint) in skeleton.joints.iter().enumerate() {
        let mut parent = joint.parent.map(|p| index[p]);
        if split.contains(&j) {
            let p = parent.unwrap();
            let m = (positions[j] + world[p]) / 2.0;
            joints.push(Joint {
                name: format!("{}_mid", joint.name),
                parent: Some(p),
                offset: m - world[p],
                rest_rotation: glam::Quat::IDENTITY,
            });
            world.push(m);
            parent = Some(joints.len() - 1);
        }
        let offset = match parent {
            Some(p) => positions[j] - world[p],
            None => positions[j],
        };
        joints.push(Joint { name: joint.name.clone(), parent, offset, rest_rotation: glam::Quat::IDENTITY });
        world.push(positions[j]);
        index[j] = joints.len() - 1;
    }
    (Skeleton { joints }, world)
}

fn main() {
    let character = cesium_man().unwrap();
    let mesh = decimate(&weld(&character.mesh).mesh.subdivided().subdivided(), 20_000).mesh;
    let positions = character.skeleton.joint_positions(&Pose::rest(character.skeleton.len()));
    let (skeleton, joints) = split_bones(&character.skeleton, &positions, 5);
    let scene = RayScene::new(&mesh).unwrap();
    println!(
        "{} vertices, {} triangles, {} joints, {} threads",
        mesh.vertex_count(),
        mesh.faces.len(),
        skeleton.len(),
        rayon::current_num_threads()
    );

    let mut times = Vec::new();
    for _ in 0..REPEATS {
        let t = Instant::now();
        let (weights, report) =
            bone_heat_weights(&mesh, &scene, &skeleton, &joints, &BoneHeatOptions::default()).unwrap();
        times.push(t.elapsed().as_secs_f64());
        std::hint::black_box((weights, report));
    }
    println!("bone heat: median {:.0} ms", median(times) * 1e3);

    let normals = mesh.vertex_normals_of(&mesh.positions);
    let (lo, hi) = mesh.bounds();
    let cameras = rig::two_rings(12, 512, (lo + hi) / 2.0, (hi - lo).length() / 2.0, UP);
    let mut times = Vec::new();
    let mut rays = 0usize;
    for _ in 0..REPEATS {
        let t = Instant::now();
        let masks = visibility_masks(&mesh.positions, &normals, &scene, &cameras);
        times.push(t.elapsed().as_secs_f64());
        rays = masks.len() * mesh.vertex_count();
        std::hint::black_box(masks);
    }
    // Front-facing, in-image vertices are ray-tested; the rest are culled before Embree.
    let cast: usize = cameras
        .iter()
        .map(|c| {
            mesh.positions
                .iter()
                .zip(&normals)
                .filter(|(p, n)| n.dot(c.centre() - **p) > 0.0 && c.project(**p).is_some())
                .count()
        })
        .sum();
    let t = median(times);
    println!(
        "visibility, 12 views x {} vertices: median {:.1} ms, {:.1} M vertex-views/s, {:.1} M occlusion rays/s ({:.1} M per thread)",
        mesh.vertex_count(),
        t * 1e3,
        rays as f64 / t / 1e6,
        cast as f64 / t / 1e6,
        cast as f64 / t / 1e6 / rayon::current_num_threads() as f64
    );
}
