//! A short trained run on the default capture for the export tests, and the onnxruntime check
//! of their graphs (each test file uses some of these).
#![allow(dead_code)]

use std::path::Path;

use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::ensure_default_capture;
use vinecs_train::config::{StageConfig, TrainConfig};
use vinecs_train::loaded_run::LoadedRun;
use vinecs_train::run::{TrainOptions, run_training};

pub fn write_npy(path: &Path, values: &[f32], shape: &[u64]) {
    use npyz::WriterBuilder;
    let mut bytes = Vec::new();
    let mut writer = npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut bytes).begin_nd().unwrap();
    writer.extend(values.iter().copied()).unwrap();
    writer.finish().unwrap();
    std::fs::write(path, bytes).unwrap();
}

pub struct Case {
    pub graph: &'static str,
    pub inputs: Vec<(&'static str, Vec<f32>, Vec<usize>)>,
    pub expected: (Vec<f32>, Vec<usize>),
}

pub fn write_case(dir: &Path, case: &Case) {
    for (name, values, shape) in &case.inputs {
        let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
        write_npy(&dir.join(format!("{}.{name}.npy", case.graph)), values, &shape);
    }
    let shape: Vec<u64> = case.expected.1.iter().map(|&s| s as u64).collect();
    write_npy(&dir.join(format!("{}.expected.npy", case.graph)), &case.expected.0, &shape);
}

pub fn python() -> String {
    std::env::var("VINECS_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Runs scripts/check_onnx.py on every graph of `export` with the cases in `cases`; `graphs`
/// of them must pass.
pub fn run_python_check(export: &Path, cases: &Path, graphs: usize) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/check_onnx.py");
    let output = std::process::Command::new(python()).arg(script).arg(export).arg(cases).arg("1e-5").output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}");
    assert!(output.status.success(), "check_onnx.py failed:\n{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(stdout.matches("checker ok").count(), graphs, "every graph is checked: {stdout}");
}

/// Trains `iterations` (skinning, albedo, shadow) with large steps, so that no network is at
/// its initialisation (SkinNet's and ShadowNet's last layers start at zero).
pub fn trained_run(out: &Path, iterations: [usize; 3]) -> (Capture, LoadedRun) {
    trained_run_with_offsets(out, iterations, 0)
}

/// [`trained_run`], then `offsets` iterations of the motion offsets' stage (none: a run
/// without motion offsets), with large steps too.
pub fn trained_run_with_offsets(out: &Path, iterations: [usize; 3], offsets: usize) -> (Capture, LoadedRun) {
    trained_run_with_offsets_of_rank(out, iterations, offsets, TrainConfig::default().motion_offsets.basis_rank)
}

/// [`trained_run_with_offsets`] with the offsets' network of `basis_rank` (0: per point).
pub fn trained_run_with_offsets_of_rank(
    out: &Path,
    iterations: [usize; 3],
    offsets: usize,
    basis_rank: usize,
) -> (Capture, LoadedRun) {
    let data = ensure_default_capture(false).unwrap();
    let mut config = TrainConfig {
        skinning: StageConfig::new(iterations[0], 3e-3),
        albedo: StageConfig::new(iterations[1], 1e-2),
        shadow: StageConfig::new(iterations[2], 1e-2),
        refinement: StageConfig::new(0, 1e-3),
        ..TrainConfig::default()
    };
    if offsets > 0 {
        config.motion_offsets.enabled = true;
        config.motion_offsets.fit = StageConfig::new(offsets, 1e-2);
        config.motion_offsets.basis_rank = basis_rank;
    }
    run_training(&TrainOptions::new(&data, out, config)).unwrap();
    let capture = Capture::open(&data).unwrap();
    let run = LoadedRun::open(out, &capture).unwrap();
    (capture, run)
}
