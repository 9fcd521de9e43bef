//! Time of the template reconstruction of the default capture, split by stage: three runs,
//! each printed, and the median.
//!
//! cargo bench --workspace --bench reconstruction

fn main() {
    let data = vinecs_datasets::default_capture::ensure_default_capture(false).expect("default capture");
    let capture = vinecs_datasets::Capture::open(&data).expect("capture");
    let options = vinecs_reconstruct::ReconstructOptions::default();
    let progress = indicatif::ProgressBar::hidden();
    let mut totals = Vec::new();
    for run in 1..=3 {
        let started = std::time::Instant::now();
        let r = vinecs_reconstruct::reconstruct(&capture, &options, &progress).expect("reconstruction");
        let total = started.elapsed().as_secs_f64();
        let levels: Vec<String> = r
            .report
            .levels
            .iter()
            .map(|l| format!("{}^3 {} it {:.1} s", l.resolution, l.iterations, l.seconds))
            .collect();
        println!(
            "run {run}: {total:.1} s (hull {:.1} s, refinement {:.1} s [{}], mesh {:.1} s), {} threads",
            r.report.hull_seconds,
            r.report.refine_seconds,
            levels.join(", "),
            r.report.mesh_seconds,
            rayon::current_num_threads()
        );
        totals.push(total);
    }
    totals.sort_by(f64::total_cmp);
    println!("reconstruction of the default capture: median {:.1} s over 3 runs", totals[1]);
}
