//! The fuzz targets: every reader of a file a user gives us, each with its seed files. A
//! case overwrites one of the target's files with a mutation of its seed and runs the
//! reader on the folder; an error is the expected outcome of most cases, a panic, a hang or
//! an oversized allocation is a finding.

use std::path::{Path, PathBuf};

use glam::Vec3;
use vinecs::TriMesh;
use vinecs::distance_transform::SilhouetteDistances;
use vinecs::mesh_io::{read_mesh, write_mesh};
use vinecs_datasets::Capture;
use vinecs_datasets::default_capture::{CESIUM_MAN_GLTF, cesium_man};
use vinecs_datasets::distance_cache::{read_distances, write_distances};
use vinecs_datasets::error::read_json;
use vinecs_datasets::generator::{GeneratorOptions, UP, generate};
use vinecs_datasets::glb_container::glb_container;
use vinecs_datasets::gltf_character::Character;
use vinecs_datasets::skeletool::{Calibration, CharacterFile, SkeletoolMotion, SkeletoolSkeleton, SkeletoolSkin};
use vinecs_datasets::weights_file::{read_weights, write_weights};
use vinecs_export::onnx_export::{export_albedo_net, export_motion_offset_net, export_skin_net, motion_features_spec};
use vinecs_models::ComputeDevice;
use vinecs_reconstruct::ReconstructOptions;
use vinecs_train::character::TrainingCharacter;
use vinecs_train::character_dir::CharacterDir;
use vinecs_train::config::{NetworkConfig, TrainConfig};
use vinecs_train::model::{CharacterModel, ModelSpec, QueryPoints, Skinning, Variant};
use vinecs_train::prepare::{PrepareOptions, prepare};
use vinecs_train::run_dir::{RunInfo, capture_fingerprint};

type Reader = Box<dyn Fn(&Path) -> Result<(), String> + Sync>;

pub struct Target {
    pub name: &'static str,
    /// Seed files: the path inside the target's folder and the bytes. The rest of the
    /// folder (if any) comes from `base`.
    pub files: Vec<(PathBuf, Vec<u8>)>,
    /// A folder copied under the target's files before the first case (a whole capture).
    pub base: Option<PathBuf>,
    pub read: Reader,
}

fn string_error<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A small closed mesh with colours and normals.
fn seed_mesh() -> TriMesh {
    let positions =
        vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];
    let mut mesh = TriMesh::new(positions, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
    mesh.colors = Some(vec![Vec3::new(1.0, 0.0, 0.0), Vec3::ONE, Vec3::ZERO, Vec3::splat(0.5)]);
    mesh.compute_normals();
    mesh
}

fn bytes_of(write: impl FnOnce(&Path), name: &str) -> Vec<u8> {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join(name);
    write(&path);
    std::fs::read(&path).expect("seed written")
}

fn fixture(name: &str) -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../datasets/tests/fixtures/skeletool").join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A capture small enough to open many times a second: 2 views of 24 pixels, 2 frames.
fn seed_capture(dir: &Path) -> PathBuf {
    let out = dir.join("capture");
    let options =
        GeneratorOptions { views: 2, resolution: 24, train_frames: 1, test_frames: 1, ..GeneratorOptions::default() };
    generate(&cesium_man().expect("embedded character"), &options, &out, false).expect("seed capture");
    out
}

/// A run's three networks, small (16 wide, 2 layers) so that a case loads in milliseconds:
/// the spec they are loaded with and the bytes of `skinning.bpk`, `albedo_net.bpk` and
/// `shadow_net.bpk`.
fn seed_networks(mesh: &TriMesh) -> (ModelSpec, QueryPoints, Vec<(PathBuf, Vec<u8>)>) {
    let small = NetworkConfig { hidden: 16, depth: 2, frequencies: 2 };
    let config =
        TrainConfig { skin_net: small.clone(), albedo_net: small.clone(), shadow_net: small, ..TrainConfig::default() };
    let joints = 2;
    let spec = ModelSpec::new(&config, Variant::Full, mesh, joints);
    let device = ComputeDevice::default_compiled().burn_device().expect("a compiled-in device");
    let weights: Vec<f32> = mesh.positions.iter().flat_map(|_| [0.5, 0.5]).collect();
    let points = QueryPoints::new(&mesh.positions, &weights, joints, &spec.skin_net.encoding, &device);
    let dir = tempfile::tempdir().expect("temporary folder");
    CharacterModel::new(spec.clone(), &points, &device).save(dir.path()).expect("seed networks written");
    let files = ["skinning.bpk", "albedo_net.bpk", "shadow_net.bpk"]
        .map(|f| (PathBuf::from(f), std::fs::read(dir.path().join(f)).expect("seed network")))
        .to_vec();
    (spec, points, files)
}

/// The files `eval`, `export` and `--resume` read from a run directory besides the networks:
/// `run.json`, `model.json` and the prepared character (200 vertices) of `capture`.
fn seed_run_files(capture: &Capture) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = tempfile::tempdir().expect("temporary folder");
    let options = PrepareOptions { vertices: 200, ..PrepareOptions::default() };
    let prepared = prepare(capture, &options).expect("seed character prepared");
    prepared.write(&dir.path().join("character"), capture, &options).expect("seed character written");
    let info = RunInfo {
        capture: capture.root.clone(),
        capture_from_run: None,
        subject: capture.subject.name.clone(),
        device: "ndarray".into(),
        variant: Variant::Full,
        cameras: (0..capture.cameras.len()).collect(),
        capture_fingerprint: capture_fingerprint(capture),
    };
    let spec = ModelSpec::new(&TrainConfig::default(), Variant::Full, &prepared.template, capture.skeleton.len());
    let mut files = vec![
        (PathBuf::from("run.json"), serde_json::to_vec_pretty(&info).expect("serialisable")),
        (PathBuf::from("model.json"), serde_json::to_vec_pretty(&spec).expect("serialisable")),
    ];
    for name in CharacterDir::FILES {
        let path = Path::new("character").join(name);
        files.push((path.clone(), std::fs::read(dir.path().join(&path)).expect("seed character file")));
    }
    files
}

/// An export folder of the seed networks (`character.json`, the SkinNet, AlbedoNet and motion
/// offsets' graphs, `template.ply`, the initial weights) for a skeleton of `spec.joints` joints
/// in a row: what `animate` reads.
fn seed_export(mesh: &TriMesh, spec: &ModelSpec, points: &QueryPoints) -> Vec<(PathBuf, Vec<u8>)> {
    use vinecs_models::nets::{MotionOffsetNetConfig, OffsetSpace};
    use vinecs_runtime::manifest::{
        self, FORMAT, FORMAT_VERSION, JointEntry, Manifest, MotionOffsetsSpec, NormalizedPoseSpec, PoseEntry,
        SkinningSpec, TemplateSpec,
    };
    let dir = tempfile::tempdir().expect("temporary folder");
    let device = ComputeDevice::default_compiled().burn_device().expect("a compiled-in device");
    let model = CharacterModel::new(spec.clone(), points, &device);
    let Skinning::Net(net) = &model.skinning else { unreachable!("the full variant has a SkinNet") };
    let (point_graph, graph) =
        export_skin_net(net, &spec.skin_net.encoding, spec.joints, &device, dir.path()).expect("seed SkinNet graphs");
    let albedo_net =
        export_albedo_net(&model.albedo, &spec.albedo_net.encoding, &device, dir.path()).expect("seed AlbedoNet graph");
    let offsets = MotionOffsetNetConfig {
        encoding: spec.skin_net.encoding.clone(),
        pose_dims: 3 * spec.joints,
        motion_scale: vec![1.0; vinecs_kinematics::motion_feature_count(spec.joints)],
        hidden: 16,
        depth: 2,
        scale: 0.1,
        pose_input: true,
        zero_when_still: true,
        space: OffsetSpace::Canonical,
        basis_rank: 4,
    };
    let (offsets_point_graph, offsets_graph) =
        export_motion_offset_net(&offsets.init(&device), &offsets, &device, dir.path()).expect("seed offsets graphs");
    vinecs_runtime::ply::write_ply(
        &dir.path().join("template.ply"),
        &mesh.positions.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
        &mesh.faces,
    )
    .expect("seed template");
    let weights: Vec<f32> = mesh.positions.iter().flat_map(|_| [0.5, 0.5]).collect();
    write_weights(&dir.path().join("initial_weights.npy"), &weights, spec.joints).expect("seed weights");
    let joints = (0..spec.joints)
        .map(|j| JointEntry {
            name: format!("joint{j}"),
            parent: j as i64 - 1,
            offset: [0.0, 0.0, if j == 0 { 0.0 } else { 0.5 }],
            rotation: [0.0, 0.0, 0.0, 1.0],
        })
        .collect();
    let manifest = Manifest {
        format: FORMAT.into(),
        version: FORMAT_VERSION,
        subject: "seed".into(),
        units: "meters".into(),
        up: [0.0, 0.0, 1.0],
        skeleton: joints,
        canonical_pose: PoseEntry { root_translation: [0.0; 3], rotations: vec![[0.0; 3]; spec.joints] },
        normalized_pose: NormalizedPoseSpec { length: 3 * spec.joints, layout: "seed".into(), removed: "seed".into() },
        template: TemplateSpec {
            file: "template.ply".into(),
            vertices: mesh.vertex_count(),
            faces: mesh.faces.len(),
            initial_weights: "initial_weights.npy".into(),
        },
        skinning: SkinningSpec::SkinNet { point_graph, graph, prior_epsilon: 1e-3 },
        albedo_net,
        shadow_net: None,
        motion_offsets: Some(MotionOffsetsSpec {
            point_graph: offsets_point_graph,
            graph: offsets_graph,
            space: manifest::OffsetSpace::Canonical,
            motion_features: motion_features_spec(spec.joints),
            zero_when_still: true,
        }),
    };
    manifest.write(dir.path()).expect("seed manifest");
    std::fs::read_dir(dir.path())
        .expect("seed export")
        .map(|entry| {
            let path = entry.expect("seed export entry").path();
            (PathBuf::from(path.file_name().expect("a file")), std::fs::read(&path).expect("seed export file"))
        })
        .collect()
}

/// Every target; `scratch` holds what the seeds are made from (the seed capture).
pub fn all_targets(scratch: &Path) -> Vec<Target> {
    let mesh = seed_mesh();
    let obj = bytes_of(|p| write_mesh(p, &mesh).unwrap(), "mesh.obj");
    let ply = bytes_of(|p| write_mesh(p, &mesh).unwrap(), "mesh.ply");
    let ascii_ply = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
        .to_vec();
    let mask: Vec<bool> = (0..64).map(|i| (i % 8) > 2 && (i / 8) > 1).collect();
    let exr = bytes_of(|p| write_distances(p, &SilhouetteDistances::new(&mask, 8, 8)).unwrap(), "d.exr");
    let weights = bytes_of(|p| write_weights(p, &[0.25, 0.75, 1.0, 0.0, 0.5, 0.5], 2).unwrap(), "w.npy");
    let skeleton = fixture("twenty.skeleton");
    let dofs = SkeletoolSkeleton::parse(Path::new("twenty.skeleton"), std::str::from_utf8(&skeleton).expect("text"))
        .expect("fixture skeleton")
        .dofs
        .len();
    let (spec, points, networks) = seed_networks(&mesh);
    let export = seed_export(&mesh, &spec, &points);
    let reconstruction_options =
        serde_json::to_vec_pretty(&ReconstructOptions::default()).expect("the options serialise");
    let capture = seed_capture(scratch);
    let opened = Capture::open(&capture).expect("seed capture opens");
    let run_files = seed_run_files(&opened);
    let joints = opened.skeleton.len();
    let mask_file = opened.mask_path(0, opened.subject.canonical_frame);
    let relative_mask = mask_file.strip_prefix(&capture).expect("inside the capture").to_path_buf();
    let capture_files: Vec<(PathBuf, Vec<u8>)> = ["cameras.json", "subject.json", "skeleton.json", "motion.json"]
        .iter()
        .map(|f| (PathBuf::from(f), std::fs::read(capture.join(f)).expect("seed capture file")))
        .chain(std::iter::once((relative_mask.clone(), std::fs::read(&mask_file).expect("mask"))))
        .collect();

    vec![
        Target {
            name: "obj",
            files: vec![("mesh.obj".into(), obj)],
            base: None,
            read: Box::new(|dir| read_mesh(&dir.join("mesh.obj")).map(drop).map_err(string_error)),
        },
        Target {
            name: "ply",
            files: vec![("binary.ply".into(), ply), ("ascii.ply".into(), ascii_ply)],
            base: None,
            read: Box::new(|dir| {
                let a = read_mesh(&dir.join("binary.ply")).map(drop).map_err(string_error);
                let b = read_mesh(&dir.join("ascii.ply")).map(drop).map_err(string_error);
                a.and(b)
            }),
        },
        Target {
            name: "capture",
            files: capture_files,
            base: Some(capture),
            read: Box::new(|dir| {
                let capture = Capture::open(dir).map_err(string_error)?;
                let frame = capture.subject.canonical_frame;
                capture.mask(0, frame).map_err(string_error)?;
                capture.template().map_err(string_error)?;
                Ok(())
            }),
        },
        Target {
            name: "export",
            files: export,
            base: None,
            read: Box::new(|dir| {
                let character = vinecs_runtime::Character::open_with_threads(dir, 1).map_err(string_error)?;
                let pose = |angle: f32, x: f32| {
                    character.checked_pose(&vec![[angle, 0.0, 0.0]; character.joint_count()], [x, 0.0, 0.0])
                };
                let (earlier, now) = (pose(0.1, 0.0).map_err(string_error)?, pose(0.2, 0.01).map_err(string_error)?);
                // A moving frame, so that the motion offsets' graph sees motion.
                character.pose_in_motion([&now, &earlier, &earlier]).map(drop).map_err(string_error)
            }),
        },
        Target {
            name: "reconstruct-options",
            files: vec![("options.json".into(), reconstruction_options)],
            base: None,
            read: Box::new(|dir| {
                let options: ReconstructOptions = read_json(&dir.join("options.json")).map_err(string_error)?;
                options.validate()?;
                options.check_hull_tolerance(8)
            }),
        },
        Target {
            name: "exr",
            files: vec![("d.exr".into(), exr)],
            base: None,
            read: Box::new(|dir| read_distances(&dir.join("d.exr")).map(drop).map_err(string_error)),
        },
        Target {
            name: "config",
            files: vec![("config.toml".into(), TrainConfig::default().to_toml().into_bytes())],
            base: None,
            read: Box::new(|dir| TrainConfig::read(&dir.join("config.toml")).map(drop).map_err(string_error)),
        },
        Target {
            name: "skeletool",
            files: vec![
                ("actor.skeleton".into(), skeleton),
                ("actor.motion".into(), fixture("twenty.motion")),
                ("actor.skin".into(), fixture("twenty.skin")),
                ("calibration".into(), fixture("two.calibration")),
                (
                    "actor.character".into(),
                    b"skeletool character file v1.0\nskeleton\n  actor.skeleton\nmesh\n  actor.obj\nskin\n  actor.skin\npose\n  actor.motion\n"
                        .to_vec(),
                ),
            ],
            base: None,
            read: Box::new(move |dir| {
                let skeleton = SkeletoolSkeleton::read(&dir.join("actor.skeleton")).map(|s| s.dofs.len());
                let motion = SkeletoolMotion::read(&dir.join("actor.motion"), dofs).map(drop);
                let skin = SkeletoolSkin::read(&dir.join("actor.skin")).map(drop);
                let calibration = Calibration::read(&dir.join("calibration")).map(drop);
                let character = CharacterFile::read(&dir.join("actor.character")).map(drop);
                skeleton.map(drop).and(motion).and(skin).and(calibration).and(character).map_err(string_error)
            }),
        },
        Target {
            name: "gltf",
            files: vec![("character.gltf".into(), CESIUM_MAN_GLTF.to_vec())],
            base: None,
            read: Box::new(|dir| Character::from_path(&dir.join("character.gltf"), UP).map(drop).map_err(string_error)),
        },
        Target {
            name: "glb",
            files: vec![("character.glb".into(), glb_container(CESIUM_MAN_GLTF, None))],
            base: None,
            read: Box::new(|dir| Character::from_path(&dir.join("character.glb"), UP).map(drop).map_err(string_error)),
        },
        Target {
            name: "burnpack",
            files: networks,
            base: None,
            read: Box::new(move |dir| {
                let device = ComputeDevice::default_compiled().burn_device().map_err(string_error)?;
                CharacterModel::new(spec.clone(), &points, &device).load(dir).map(drop).map_err(string_error)
            }),
        },
        Target {
            name: "run",
            files: run_files,
            base: None,
            read: Box::new(move |dir| {
                read_json::<RunInfo>(&dir.join("run.json")).map_err(string_error)?;
                read_json::<ModelSpec>(&dir.join("model.json")).map_err(string_error)?;
                TrainingCharacter::read(&dir.join("character"), joints).map(drop).map_err(string_error)
            }),
        },
        Target {
            name: "weights",
            files: vec![("weights.npy".into(), weights)],
            base: None,
            read: Box::new(|dir| read_weights(&dir.join("weights.npy"), 3, 2).map(drop).map_err(string_error)),
        },
    ]
}
