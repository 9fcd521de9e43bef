//! rasterize + interpolate + backward at training size (8 views at 256 px, a 5k-vertex
//! CesiumMan) and at 512 px, on ndarray with autodiff and on wgpu (lavapipe on machines
//! without a GPU; reported, not a goal): milliseconds per call (median of repeats) and the
//! peak of heap memory allocated during one call, counted by a wrapping global allocator.
//!
//! cargo bench --workspace --bench render_ops

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use burn::tensor::{Device, Distribution, Tensor, TensorData};
use vinecs_datasets::generator::{self, rig};
use vinecs_models::ComputeDevice;
use vinecs_models::ops::{Topology, interpolate, rasterize};

struct Counting;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

const REPEATS: usize = 7;
const CHANNELS: usize = 9;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let character = vinecs_datasets::default_capture::cesium_man().unwrap();
    let welded = vinecs::decimate::weld(&character.mesh).mesh;
    let template = vinecs::decimate::decimate(&welded.subdivided(), 5000).mesh;
    let n = template.vertex_count();
    let topology = Topology::new(template.faces.clone());
    let (lo, hi) = template.bounds();
    for (device_name, device) in ComputeDevice::compiled().into_iter().map(|d| (d, d.burn_device().unwrap().autodiff()))
    {
        for size in [256u32, 512] {
            let cameras = rig::two_rings(8, size, (lo + hi) / 2.0, (hi - lo).length() / 2.0, generator::UP);
            let clip: Vec<f32> =
                cameras.iter().flat_map(|c| template.positions.iter().flat_map(|&p| c.clip(p, 0.05, 100.0))).collect();
            let run = |device: &Device| {
                let c = Tensor::<3>::from_data(TensorData::new(clip.clone(), [8, n, 4]), device).require_grad();
                let a = Tensor::<3>::random([8, n, CHANNELS], Distribution::Uniform(0.0, 1.0), device).require_grad();
                let raster = rasterize(c.clone(), &topology, size as usize, size as usize);
                let image = interpolate(a.clone(), c.clone(), raster, &topology);
                let grads = image.sum().backward();
                let g = c.grad(&grads).unwrap().sum().into_scalar::<f32>()
                    + a.grad(&grads).unwrap().sum().into_scalar::<f32>();
                std::hint::black_box(g);
            };
            run(&device);
            let mut times = Vec::new();
            let mut peak = 0;
            for _ in 0..REPEATS {
                let base = CURRENT.load(Ordering::Relaxed);
                PEAK.store(base, Ordering::Relaxed);
                let start = Instant::now();
                run(&device);
                times.push(start.elapsed().as_secs_f64());
                peak = peak.max(PEAK.load(Ordering::Relaxed) - base);
            }
            println!(
                "{device_name}: 8 views x {size} px, {n} vertices, {CHANNELS} channels: rasterize + interpolate + backward {:.1} ms (median of {REPEATS}), peak heap {:.1} MiB",
                median(times) * 1e3,
                peak as f64 / (1 << 20) as f64
            );
        }
    }
}
