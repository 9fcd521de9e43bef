//! CPU rasteriser against Embree primary-ray casting: 8 views of CesiumMan at 512 x 512, both
//! on all cores, timed alternately in one process. Prints Mpixel/s of each and the ratio of
//! medians, twice: with fresh output buffers per call, and writing into reused buffers as a
//! training loop does (a fresh 32 MB buffer costs more in page faults than rasterising it).
//!
//! cargo bench --workspace --bench rasterizer_vs_embree

use std::time::Instant;

use glam::{Vec2, Vec3};
use vinecs::rasterizer::{rasterize_views, rasterize_views_into};
use vinecs::raycast::{RayHit, RayScene};
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{UP, pose_character, rig};

const VIEWS: usize = 8;
const RESOLUTION: usize = 512;
const REPEATS: usize = 15;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Alternates `a` and `b`, returning their median seconds.
fn race(mut a: impl FnMut(), mut b: impl FnMut()) -> (f64, f64) {
    a();
    b();
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        let t = Instant::now();
        a();
        ta.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        b();
        tb.push(t.elapsed().as_secs_f64());
    }
    (median(ta), median(tb))
}

fn main() {
    let character = cesium_man().unwrap();
    let (pose, _) = character.pose_at(0, 0.6);
    let mesh = character.mesh.with_positions(pose_character(&character, &pose));
    let (lo, hi) = mesh.bounds();
    let cameras = rig::two_rings(VIEWS, RESOLUTION as u32, (lo + hi) / 2.0, (hi - lo).length() / 2.0, UP);
    let scene = RayScene::new(&mesh).unwrap();
    let pixels = (VIEWS * RESOLUTION * RESOLUTION) as f64;
    let clip = || -> Vec<[f32; 4]> {
        cameras.iter().flat_map(|c| mesh.positions.iter().map(move |&p| c.clip(p, 0.1, 20.0))).collect()
    };
    let pixel_rays =
        |rays: &mut Vec<(Vec3, Vec3)>, view: usize| {
            rays.clear();
            rays.extend((0..RESOLUTION * RESOLUTION).map(|k| {
                cameras[view].pixel_ray(Vec2::new((k % RESOLUTION) as f32 + 0.5, (k / RESOLUTION) as f32 + 0.5))
            }));
        };
    println!(
        "{VIEWS} views at {RESOLUTION}x{RESOLUTION}, {} triangles, {} threads",
        mesh.faces.len(),
        rayon::current_num_threads()
    );

    let fresh = race(
        || {
            std::hint::black_box(rasterize_views(&clip(), mesh.vertex_count(), &mesh.faces, RESOLUTION, RESOLUTION));
        },
        || {
            for view in 0..VIEWS {
                let mut rays = Vec::new();
                pixel_rays(&mut rays, view);
                std::hint::black_box(scene.closest_hits(&rays, 0.0, f32::INFINITY));
            }
        },
    );
    let mut raster = vec![[0.0f32; 4]; VIEWS * RESOLUTION * RESOLUTION];
    let mut rays = Vec::with_capacity(RESOLUTION * RESOLUTION);
    let mut hits: Vec<Option<RayHit>> = vec![None; RESOLUTION * RESOLUTION];
    let reused = race(
        || rasterize_views_into(&clip(), mesh.vertex_count(), &mesh.faces, RESOLUTION, RESOLUTION, &mut raster),
        || {
            for view in 0..VIEWS {
                pixel_rays(&mut rays, view);
                scene.closest_hits_into(&rays, 0.0, f32::INFINITY, &mut hits);
            }
        },
    );
    for (name, (r, e)) in [("fresh buffers", fresh), ("reused buffers", reused)] {
        println!(
            "{name}: rasteriser median {:.2} ms ({:.0} Mpixel/s), Embree median {:.2} ms ({:.0} Mpixel/s), ratio {:.1}x",
            r * 1e3,
            pixels / r / 1e6,
            e * 1e3,
            pixels / e / 1e6,
            e / r
        );
    }
}
