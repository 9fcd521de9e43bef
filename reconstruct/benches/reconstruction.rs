//! Time of the template reconstruction of the default capture, split by stage.
//!
//! cargo bench --workspace --bench reconstruction

fn main() {
    let data = vinecs_datasets::default_capture::ensure_default_capture(false).expect("default capture");
    let capture = vinecs_datasets::Capture::open(&data).expect("capture");
    let options = vinecs_reconstruct::ReconstructOptions::default();
    let progress = indicatif::ProgressBar::hidden();
    let started = std::time::Instant::now();
    let r = vinecs_reconstruct::reconstruct(&capture, &options, &vinecs_datasets::KeyOptions::default(), &progress)
        .expect("reconstruction");
    let total = started.elapsed().as_secs_f64();
    println!(
        "reconstruction of the default capture: {total:.1} s (hull {:.1} s, refinement {:.1} s, mesh {:.1} s), {} threads",
        r.report.hull_seconds,
        r.report.refine_seconds,
        r.report.mesh_seconds,
        rayon::current_num_threads()
    );
    for level in &r.report.levels {
        println!("  {}^3: {} iterations, {:.1} s", level.resolution, level.iterations, level.seconds);
    }
}
