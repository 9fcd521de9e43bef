//! The CPU rasteriser against Embree primary rays on CesiumMan: the same triangle must be
//! visible at (nearly) every covered pixel centre.

use glam::Vec2;
use vinecs::rasterizer::{rasterize_views, triangle_at};
use vinecs::raycast::RayScene;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{UP, pose_character, rig};

#[test]
fn rasteriser_ids_equal_embree_hits_on_covered_pixels() {
    let character = cesium_man().unwrap();
    let (pose, _) = character.pose_at(0, 0.6);
    let mesh = character.mesh.with_positions(pose_character(&character, &pose));
    let (lo, hi) = mesh.bounds();
    let centre = (lo + hi) / 2.0;
    let cameras = rig::two_rings(8, 512, centre, (hi - lo).length() / 2.0, UP);
    let scene = RayScene::new(&mesh).unwrap();
    let n = mesh.vertex_count();
    let clip: Vec<[f32; 4]> =
        cameras.iter().flat_map(|c| mesh.positions.iter().map(move |&p| c.clip(p, 0.1, 20.0))).collect();
    let raster = rasterize_views(&clip, n, &mesh.faces, 512, 512);
    let (mut covered, mut agree) = (0usize, 0usize);
    for (v, cam) in cameras.iter().enumerate() {
        let rays: Vec<_> =
            (0..512 * 512).map(|k| cam.pixel_ray(Vec2::new((k % 512) as f32 + 0.5, (k / 512) as f32 + 0.5))).collect();
        let hits = scene.closest_hits(&rays, 0.0, f32::INFINITY);
        for (k, hit) in hits.iter().enumerate() {
            let ours = triangle_at(&raster[v * 512 * 512 + k]);
            let theirs = hit.map(|h| h.triangle);
            if ours.is_some() || theirs.is_some() {
                covered += 1;
                agree += (ours == theirs) as usize;
            }
        }
    }
    let fraction = agree as f64 / covered as f64;
    println!("{agree} of {covered} covered pixels agree ({:.4}%)", 100.0 * fraction);
    assert!(covered > 100_000, "the views should see the character: {covered}");
    assert!(fraction >= 0.999, "{fraction}");
}
