//! Milliseconds per pose through vinecs-runtime (tract: SkinNet's per-pose graph + LBS, on one
//! thread and on all, the vertices split in even shares of blocks; its point features are
//! computed once at open) against burn's ndarray forward of the same networks
//! on the same points (SkinNet + the fused `lbs` op), in one process, on the CesiumMan
//! template of a short run and on that template subdivided and decimated to 10 000 vertices.
//! Prints the GFLOP/s of SkinNet's matmuls in both and the machine's single-thread and
//! all-thread f32 matmul throughput (matrixmultiply's sgemm, the kernel burn's ndarray backend
//! uses, at 1024^3 and at the shape of SkinNet's hidden layers), the limit to compare with.
//!
//! Then the same poses from the baked GLB data (4-joint LBS + 32 morph-target correctives, the
//! formulas a glTF viewer evaluates, in Rust on all cores) against the exact network.
//!
//! Then motion offsets: milliseconds per frame of a motion through the runtime with a run's
//! offsets' graphs and without them (the same export otherwise), posing alone and with
//! `animate`'s PLY writing, for the shipped offsets' network and other forms and sizes.
//!
//! cargo bench --workspace --bench runtime_pose

use std::path::Path;
use std::time::Instant;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::ensure_default_capture;
use vinecs_export::skin_bake::{BakedPoser, correctives, joint_matrices};
use vinecs_runtime::Character;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::data::frame_poses;
use vinecs_train::loaded_run::{LoadedRun, template_at};
use vinecs_train::model::QueryPoints;
use vinecs_train::run::{TrainOptions, run_training};

const REPEATS: usize = 7;
const BAKED_TARGETS: usize = 32;

fn median_ms(mut run: impl FnMut()) -> f64 {
    run();
    let mut times: Vec<f64> = (0..REPEATS)
        .map(|_| {
            let start = Instant::now();
            run();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[REPEATS / 2]
}

/// GFLOP/s of f32 matmuls `[m, k] x [k, n]` on `threads` threads, each computing its own
/// rows of C.
fn sgemm_gflops(m: usize, k: usize, n: usize, threads: usize) -> f64 {
    let a = vec![1.0f32; m * k];
    let b = vec![0.5f32; k * n];
    let mut c = vec![0.0f32; m * n];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let rows = m.div_ceil(threads);
    // Small shapes run many times per measurement, so that each lasts milliseconds.
    let repeats = (1usize << 30).div_ceil(m * k * n).max(1);
    let ms = median_ms(|| {
        pool.install(|| {
            rayon::scope(|s| {
                for (t, chunk) in c.chunks_mut(rows * n).enumerate() {
                    let (a, b) = (&a[t * rows * k..], &b);
                    let chunk_rows = chunk.len() / n;
                    s.spawn(move |_| {
                        for _ in 0..repeats {
                            unsafe {
                                // SAFETY: the slices hold chunk_rows x k, k x n and chunk_rows x n
                                // values, row-major.
                                matrixmultiply::sgemm(
                                    chunk_rows,
                                    k,
                                    n,
                                    1.0,
                                    a.as_ptr(),
                                    k as isize,
                                    1,
                                    b.as_ptr(),
                                    n as isize,
                                    1,
                                    0.0,
                                    chunk.as_mut_ptr(),
                                    n as isize,
                                    1,
                                )
                            }
                        }
                    });
                }
            });
        })
    });
    2.0 * (repeats * m * k * n) as f64 / (ms * 1e-3) / 1e9
}

/// 2 x the multiply-adds of SkinNet's matmuls per pose on `n` points: the local pose
/// features (`[N, J] x [J, H]`), the hidden and output layers, and, where the point half of
/// the first layer is computed per pose (burn's forward) rather than once at open (the
/// runtime), that `[N, E] x [E, H]` too.
fn skin_net_flops(run: &LoadedRun, n: usize, with_point_half: bool) -> f64 {
    let c = &run.model.spec.skin_net;
    let point_half = if with_point_half { c.encoding.dims() * c.hidden } else { 0 };
    let per_point = point_half + c.joints * c.hidden + (c.depth - 1) * c.hidden * c.hidden + c.hidden * c.joints;
    2.0 * (n * per_point) as f64
}

/// `run` with its template replaced by `mesh` (the initial weights interpolated to it).
fn at_vertices(mut run: LoadedRun, mesh: &vinecs::TriMesh) -> LoadedRun {
    let weights = run.initial_weights_at(&mesh.positions).unwrap();
    run.points = QueryPoints::new(
        &mesh.positions,
        &weights,
        run.character.joints,
        &run.model.spec.skin_net.encoding,
        &run.device,
    );
    run.character.template = mesh.clone();
    run.character.weights = weights;
    run
}

/// A copy of the export in `from` without its motion offsets, at `to`: the same character
/// posed by its skinning alone.
fn without_motion_offsets(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("motion_offset_net") {
            std::fs::copy(&path, to.join(&name)).unwrap();
        }
    }
    let manifest = to.join("character.json");
    let mut value: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    value.as_object_mut().unwrap().remove("motion_offsets").expect("an export with motion offsets");
    std::fs::write(&manifest, serde_json::to_string_pretty(&value).unwrap()).unwrap();
}

/// Per frame of `poses` posed as a motion (each frame after the two before it), without and
/// with motion offsets, in alternating rounds so that the machine's drift reaches both alike:
/// the median milliseconds of each and the median of the rounds' ratios, for posing alone and
/// for `animate`'s loop (posing and writing the frame's PLY into `out`).
fn paired_motion_ms(alone: &Character, with: &Character, poses: &[vinecs_runtime::Pose], out: &Path) -> [Paired; 2] {
    let window = |k: usize| vinecs_kinematics::clip_window(poses, k);
    std::fs::create_dir_all(out).unwrap();
    let frames_ms = |character: &Character, write: bool| {
        let start = Instant::now();
        for k in 0..poses.len() {
            let vertices = character.pose_in_motion(window(k)).unwrap();
            if write {
                let path = out.join(format!("{k:06}.ply"));
                vinecs_runtime::ply::write_ply(&path, &vertices, &character.template.faces).unwrap();
            }
            std::hint::black_box(vertices);
        }
        start.elapsed().as_secs_f64() * 1e3 / poses.len() as f64
    };
    [false, true].map(|write| {
        frames_ms(alone, write);
        frames_ms(with, write);
        let rounds: Vec<(f64, f64)> =
            (0..2 * REPEATS).map(|_| (frames_ms(alone, write), frames_ms(with, write))).collect();
        Paired::of(&rounds)
    })
}

/// Medians of paired timings `(baseline, other)`.
struct Paired {
    baseline_ms: f64,
    other_ms: f64,
    ratio: f64,
}

impl Paired {
    fn of(rounds: &[(f64, f64)]) -> Paired {
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        Paired {
            baseline_ms: median(rounds.iter().map(|r| r.0).collect()),
            other_ms: median(rounds.iter().map(|r| r.1).collect()),
            ratio: median(rounds.iter().map(|r| r.1 / r.0).collect()),
        }
    }
}

fn main() {
    let data = ensure_default_capture(true).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let few = StageConfig::new(2, 1e-3);
    let config = TrainConfig {
        skinning: few.clone(),
        albedo: few.clone(),
        shadow: few.clone(),
        refinement: few,
        ..TrainConfig::default()
    };
    let run_dir = dir.path().join("run");
    run_training(&TrainOptions::new(&data, &run_dir, config.clone())).unwrap();
    let capture = Capture::open(&data).unwrap();
    let base = LoadedRun::open(&run_dir, &capture).unwrap();
    let poses = frame_poses(&capture, &capture.subject.test[..8]);

    let mesh = template_at(&capture, 10_000).unwrap();
    let large = at_vertices(LoadedRun::open(&run_dir, &capture).unwrap(), &mesh);

    let threads = rayon::current_num_threads();
    let single = sgemm_gflops(1024, 1024, 1024, 1);
    let all = sgemm_gflops(1024, 1024, 1024, threads);
    println!("f32 matmul (sgemm 1024^3): {single:.1} GFLOP/s on one thread, {all:.1} GFLOP/s on {threads} threads");
    // SkinNet's hidden layers on one block of vertices: the shape its matmuls really have.
    let h = base.model.spec.skin_net.hidden;
    println!(
        "f32 matmul at SkinNet's hidden-layer shape (sgemm [1024, {h}] x [{h}, {h}]): {:.1} GFLOP/s on one thread, {:.1} GFLOP/s on {threads} threads",
        sgemm_gflops(1024, h, h, 1),
        sgemm_gflops(1024, h, h, threads)
    );
    println!("median of {REPEATS} runs of 8 test poses each");
    println!(
        "| template | vertices | burn ndarray, {threads} threads (ms/pose) | tract, 1 thread (ms/pose) | tract, {threads} threads (ms/pose) | tract speed-up ({threads} threads) | burn GFLOP/s (of {threads}-thread sgemm) | tract GFLOP/s, 1 thread (of 1-thread sgemm) | tract GFLOP/s, {threads} threads (of {threads}-thread sgemm) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut baked_rows = Vec::new();
    for (name, run) in [("CesiumMan", &base), ("subdivided", &large)] {
        let export = dir.path().join(format!("export-{name}"));
        vinecs_export::export_run(run, &capture, &export).unwrap();
        let character = Character::open_with_threads(&export, 1).unwrap();
        let threaded = Character::open_with_threads(&export, threads).unwrap();
        let runtime_poses: Vec<vinecs_runtime::Pose> = poses
            .iter()
            .map(|p| {
                let source = capture.pose(p.frame).unwrap();
                let rotations: Vec<[f32; 3]> = source.rotations.iter().map(|r| r.to_array()).collect();
                character.checked_pose(&rotations, source.root_translation.to_array()).unwrap()
            })
            .collect();
        // On a thread of rayon's pool, as the binaries run burn.
        let burn_ms = rayon::scope(|_| {
            median_ms(|| {
                for pose in &poses {
                    std::hint::black_box(run.pose(pose));
                }
            })
        }) / poses.len() as f64;
        let n = character.vertex_count();
        let burn_gflops = |ms: f64| skin_net_flops(run, n, true) / (ms * 1e-3) / 1e9;
        let gflops = |ms: f64| skin_net_flops(run, n, false) / (ms * 1e-3) / 1e9;
        let tract_ms = |character: &Character| {
            median_ms(|| {
                for pose in &runtime_poses {
                    std::hint::black_box(character.pose(pose).unwrap());
                }
            }) / poses.len() as f64
        };
        let (tract_one, tract_all) = (tract_ms(&character), tract_ms(&threaded));
        println!(
            "| {name} | {n} | {burn_ms:.2} | {tract_one:.2} | {tract_all:.2} ({} threads) | {:.2}x | {:.1} ({:.0}%) | {:.1} ({:.0}%) | {:.1} ({:.0}%) |",
            threaded.threads(),
            burn_ms / tract_all,
            burn_gflops(burn_ms),
            100.0 * burn_gflops(burn_ms) / all,
            gflops(tract_one),
            100.0 * gflops(tract_one) / single,
            gflops(tract_all),
            100.0 * gflops(tract_all) / all
        );

        let baked = vinecs_export::gltf_export::bake_skin(run, &capture, BAKED_TARGETS).unwrap();
        let rest = &run.character.template.positions;
        let canonical = capture.canonical_pose();
        let frames: Vec<(Vec<glam::Affine3A>, Vec<f32>)> = poses
            .iter()
            .map(|p| {
                let source = capture.pose(p.frame).unwrap();
                let transforms = joint_matrices(&capture.skeleton, canonical, source);
                let c = correctives(rest, &baked.influences, &transforms, &run.pose(p));
                (transforms, baked.correctives.coefficients(&c))
            })
            .collect();
        let poser = BakedPoser::new(rest, &baked.influences, &baked.correctives);
        let baked_ms = rayon::scope(|_| {
            median_ms(|| {
                for (p, (_, coefficients)) in poses.iter().zip(&frames) {
                    let transforms = joint_matrices(&capture.skeleton, canonical, capture.pose(p.frame).unwrap());
                    std::hint::black_box(poser.pose(coefficients, &transforms));
                }
            })
        }) / poses.len() as f64;
        baked_rows.push(format!("| {name} | {n} | {burn_ms:.2} | {baked_ms:.3} | {:.0}x |", burn_ms / baked_ms));
    }
    println!(
        "\nbaked GLB data ({BAKED_TARGETS} correctives, {threads} threads) against the exact network (burn ndarray, {threads} threads):"
    );
    println!("| template | vertices | exact network (ms/pose) | baked (ms/pose) | speed-up |");
    println!("|---|---:|---:|---:|---:|");
    for row in baked_rows {
        println!("{row}");
    }

    // Motion offsets: runs that learned them (a few steps: the time does not depend on the
    // values), the shipped network and other forms and sizes, posed through the runtime with and without
    // their offsets' graphs, the same character otherwise.
    let motion: Vec<u32> = (capture.subject.test[0]..).take(8).filter(|f| capture.pose(*f).is_some()).collect();
    println!(
        "\nmotion offsets through the runtime (tract, {threads} threads), {} consecutive frames as a motion, medians of {} alternating rounds (`added`: the median of the rounds' ratios); `animate` also writes each frame's PLY:",
        motion.len(),
        2 * REPEATS
    );
    println!(
        "| offsets' network | template | vertices | skinning alone (ms/frame) | with offsets (ms/frame) | added | animate, skinning alone (ms/frame) | animate, with offsets (ms/frame) | added |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let shipped = TrainConfig::default().motion_offsets;
    let shipped = (shipped.net.hidden, shipped.net.depth, shipped.basis_rank);
    // (hidden, depth, basis rank; 0 is the per-point form): the shipped network first.
    let others = [(128, 4, 0), (128, 4, 16), (64, 3, 0), (32, 3, 0)].into_iter().filter(|n| *n != shipped);
    let nets: Vec<(usize, usize, usize)> = std::iter::once(shipped).chain(others).collect();
    for (k, (hidden, depth, basis_rank)) in nets.into_iter().enumerate() {
        let offsets_dir = dir.path().join(format!("offsets-run-{k}"));
        let mut offsets_config = config.clone();
        offsets_config.motion_offsets.enabled = true;
        offsets_config.motion_offsets.fit = StageConfig::new(2, 1e-3);
        offsets_config.motion_offsets.net.hidden = hidden;
        offsets_config.motion_offsets.net.depth = depth;
        offsets_config.motion_offsets.basis_rank = basis_rank;
        run_training(&TrainOptions::new(&data, &offsets_dir, offsets_config)).unwrap();
        let offsets_base = LoadedRun::open(&offsets_dir, &capture).unwrap();
        let offsets_large = at_vertices(LoadedRun::open(&offsets_dir, &capture).unwrap(), &mesh);
        let form = match basis_rank {
            0 => "per point".to_string(),
            rank => format!("basis of rank {rank}"),
        };
        let label = format!("{hidden} x {depth}, {form}{}", if k == 0 { " (shipped)" } else { "" });
        for (name, run) in [("CesiumMan", &offsets_base), ("subdivided", &offsets_large)] {
            let with_dir = dir.path().join(format!("offsets-export-{k}-{name}"));
            vinecs_export::export_run(run, &capture, &with_dir).unwrap();
            let alone_dir = dir.path().join(format!("offsets-export-{k}-{name}-alone"));
            without_motion_offsets(&with_dir, &alone_dir);
            let with = Character::open_with_threads(&with_dir, threads).unwrap();
            let alone = Character::open_with_threads(&alone_dir, threads).unwrap();
            let poses: Vec<vinecs_runtime::Pose> = motion
                .iter()
                .map(|f| {
                    let source = capture.pose(*f).unwrap();
                    let rotations: Vec<[f32; 3]> = source.rotations.iter().map(|r| r.to_array()).collect();
                    with.checked_pose(&rotations, source.root_translation.to_array()).unwrap()
                })
                .collect();
            let [posing, animating] = paired_motion_ms(&alone, &with, &poses, &dir.path().join("posed"));
            println!(
                "| {label} | {name} | {} | {:.2} | {:.2} | {:+.0}% | {:.2} | {:.2} | {:+.0}% |",
                with.vertex_count(),
                posing.baseline_ms,
                posing.other_ms,
                100.0 * (posing.ratio - 1.0),
                animating.baseline_ms,
                animating.other_ms,
                100.0 * (animating.ratio - 1.0)
            );
        }
    }
}
