//! Our M2S / S2M (Embree point queries) against trimesh's closest points (PyPI, installed by
//! CI from scripts/requirements-cross-check.txt) on a fixed pair of real meshes: CesiumMan at
//! rest and in a pose of its walk. The Python interpreter is `$VINECS_PYTHON` or `python3`.

use std::io::Write;

use vinecs::closest_point::SurfaceQuery;
use vinecs::mesh_io::write_mesh;
use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::pose_character;
use vinecs_eval::metrics::{compare, sample_surface};

#[test]
fn surface_distances_match_trimesh() {
    let character = cesium_man().unwrap();
    let rest = character.mesh.clone();
    let pose = character.sample_clip(0, 30.0, 1, 0.7)[0].clone();
    let posed = rest.with_positions(pose_character(&character, &pose));
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.obj"), dir.path().join("b.obj"));
    write_mesh(&a, &posed).unwrap();
    write_mesh(&b, &rest).unwrap();
    // Read the meshes back so that both sides measure exactly the same (written) triangles.
    let posed = vinecs::mesh_io::read_mesh(&a).unwrap();
    let rest = vinecs::mesh_io::read_mesh(&b).unwrap();
    let samples_a = sample_surface(&posed, 20_000.0, 1);
    let samples_b = sample_surface(&rest, 20_000.0, 2);
    for (name, samples) in [("sa.txt", &samples_a), ("sb.txt", &samples_b)] {
        let mut file = std::fs::File::create(dir.path().join(name)).unwrap();
        for p in samples.iter() {
            writeln!(file, "{:.9} {:.9} {:.9}", p.x, p.y, p.z).unwrap();
        }
    }
    let ours = compare(&posed, &samples_a, &SurfaceQuery::new(&rest).unwrap(), &samples_b).unwrap();

    let python = std::env::var("VINECS_PYTHON").unwrap_or_else(|_| "python3".to_string());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/cross_check_distances.py");
    let output = std::process::Command::new(&python)
        .arg(script)
        .args([&a, &b, &dir.path().join("sa.txt"), &dir.path().join("sb.txt")])
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}; install scripts/requirements-cross-check.txt"));
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let reference: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    println!("ours {ours:?}\ntrimesh {reference}");
    for (field, value) in [
        ("m2s", ours.m2s),
        ("s2m", ours.s2m),
        ("hausdorff_m2s", ours.hausdorff_m2s),
        ("hausdorff_s2m", ours.hausdorff_s2m),
    ] {
        let expected = reference[field].as_f64().unwrap();
        assert!(expected > 0.05, "{field}: the meshes must differ measurably ({expected} cm)");
        assert!((value - expected).abs() <= 1e-4 * expected, "{field}: ours {value} vs trimesh {expected}");
    }
}
