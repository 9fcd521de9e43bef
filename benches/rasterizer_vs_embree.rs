//! CPU rasteriser against Embree primary-ray casting: 8 views of CesiumMan at 512 x 512, both
//! on all cores, timed alternately in one process. Prints Mpixel/s of each and the ratio of
//! medians.
//!
//! cargo bench --bench rasterizer_vs_embree

use std::time::Instant;

use glam::Vec2;
use vinecs::raycast::RayScene;
use vinecs::rasterizer::rasterize_views;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{pose_character, rig, UP};

const VIEWS: usize = 8;
const RESOLUTION: usize = 512;
const REPEATS: usize = 15;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let character = cesium_man().unwrap();
    let (pose, _) = character.pose_at(0, 0.6);
    let mesh = character.mesh.with_positions(pose_character(&character, &pose));
    let (lo, hi) = mesh.bounds();
    let cameras = rig::two_rings(VIEWS, RESOLUTION as u32, (lo + hi) / 2.0, (hi - lo).length() / 2.0, UP);
    let scene = RayScene::new(&mesh).unwrap();
    let pixels = (VIEWS * RESOLUTION * RESOLUTION) as f64;

    let rasterise = || {
        let clip: Vec<[f32; 4]> = cameras.iter().flat_map(|c| mesh.positions.iter().map(move |&p| c.clip(p, 0.1, 20.0))).collect();
        let raster = rasterize_views(&clip, mesh.vertex_count(), &mesh.faces, RESOLUTION, RESOLUTION);
        raster.iter().filter(|p| p[3] > 0.0).count()
    };
    let cast = || {
        cameras
            .iter()
            .map(|cam| {
                let rays: Vec<_> = (0..RESOLUTION * RESOLUTION)
                    .map(|k| cam.pixel_ray(Vec2::new((k % RESOLUTION) as f32 + 0.5, (k / RESOLUTION) as f32 + 0.5)))
                    .collect();
                scene.closest_hits(&rays, 0.0, f32::INFINITY).iter().filter(|h| h.is_some()).count()
            })
            .sum::<usize>()
    };
    // Warm up both (thread pool, caches), then alternate.
    let (a, b) = (rasterise(), cast());
    let (mut raster_s, mut embree_s) = (Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        let t = Instant::now();
        std::hint::black_box(rasterise());
        raster_s.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        std::hint::black_box(cast());
        embree_s.push(t.elapsed().as_secs_f64());
    }
    let (r, e) = (median(raster_s), median(embree_s));
    println!("{VIEWS} views at {RESOLUTION}x{RESOLUTION}, {} triangles, {} threads; covered pixels: rasteriser {a}, Embree {b}", mesh.faces.len(), rayon::current_num_threads());
    println!("rasteriser: median {:.2} ms, {:.1} Mpixel/s", r * 1e3, pixels / r / 1e6);
    println!("Embree primary rays: median {:.2} ms, {:.1} Mpixel/s", e * 1e3, pixels / e / 1e6);
    println!("ratio (rasteriser speed / Embree speed): {:.1}x", e / r);
}
