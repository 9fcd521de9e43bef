//! The `reconstruct` command refuses bad options before any work, naming the field or flag,
//! and writes nothing.

use std::path::Path;
use std::process::Command;

use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, generate};

/// Runs `binary` with `args`, which must fail with exit status 1 and no panic; its stderr.
fn refused(binary: &str, args: &[&std::ffi::OsStr]) -> String {
    let output = Command::new(binary).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(1), "{binary} {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn option_files_and_flags_out_of_range_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("capture");
    let options =
        GeneratorOptions { views: 4, resolution: 128, train_frames: 6, test_frames: 2, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, &data, false).unwrap();
    let data: &Path = &data;
    // Unknown keys and values out of range.
    let reconstruct = env!("CARGO_BIN_EXE_reconstruct");
    let defaults = serde_json::to_value(vinecs_reconstruct::ReconstructOptions::default()).unwrap();
    let reconstruction = dir.path().join("reconstruction");
    let with = |name: &str, change: &dyn Fn(&mut serde_json::Value)| -> String {
        let mut options = defaults.clone();
        change(&mut options);
        let path = dir.path().join(name);
        std::fs::write(&path, options.to_string()).unwrap();
        let args = [
            std::ffi::OsStr::new("--data"),
            data.as_os_str(),
            "--out".as_ref(),
            reconstruction.as_os_str(),
            "--options".as_ref(),
            path.as_os_str(),
        ];
        let message = refused(reconstruct, &args);
        assert!(!reconstruction.exists(), "{name}: {} was written", reconstruction.display());
        message
    };
    let message = with("typo.json", &|o| o["refine"]["rays_per_iteraton"] = 10.into());
    assert!(message.contains("rays_per_iteraton"), "{message}");
    let message = with("rebuild.json", &|o| o["refine"]["rebuild_every"] = 0.into());
    assert!(message.contains("refine.rebuild_every"), "{message}");
    let message = with("step.json", &|o| o["refine"]["sdf_step"] = (-1e30).into());
    assert!(message.contains("refine.sdf_step"), "{message}");
    let message = with("samples.json", &|o| o["refine"]["samples_per_ray"] = 1_000_000_000.into());
    assert!(message.contains("refine.samples_per_ray"), "{message}");
    let args = [
        std::ffi::OsStr::new("--data"),
        data.as_os_str(),
        "--out".as_ref(),
        reconstruction.as_os_str(),
        "--hull-tolerance".as_ref(),
        "100".as_ref(),
        "--resolution".as_ref(),
        "16".as_ref(),
        "--iterations".as_ref(),
        "1".as_ref(),
    ];
    let message = refused(reconstruct, &args);
    assert!(message.contains("--hull-tolerance 100") && message.contains("4 views"), "{message}");
    assert!(!reconstruction.exists());
}
