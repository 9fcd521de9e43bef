//! The synthetic capture generator: renders a skinned character in motion from a ring of
//! cameras and writes a complete capture (docs/DATASET.md), ground truth included.

pub mod motion;
pub mod production_rig;
pub mod render;
pub mod rig;

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use vinecs::dual_quaternion_skinning::dual_quaternion_skinning;
use vinecs::lbs::linear_blend_skinning;
use vinecs::mesh_io::write_mesh;
use vinecs::{Pose, TriMesh};

use crate::capture::Subject;
use crate::error::CaptureError;
use crate::format::frame_file_name;
use crate::gltf_character::Character;
use crate::weights_file::write_weights;
use crate::writer::write_metadata;
pub use production_rig::{ProductionRig, RigStyle};
use render::{Appearance, Lighting, PARSING_LABELS, render_view};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionSource {
    /// The character's first animation clip, looped; test frames fall between its keys.
    Clip,
    /// Smooth random joint rotations; test poses use another seed and wider ranges.
    Random,
}

/// How the ground truth (and so the images) is posed from the character's rest mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Deformation {
    /// Linear blend skinning with the character's weights.
    Lbs,
    /// Dual quaternion skinning with the same weights: no static LBS weights reproduce it.
    Dqs,
}

/// Which frames get a ground-truth surface in `gt/`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GroundTruthFrames {
    Train,
    Test,
    All,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct GeneratorOptions {
    pub views: usize,
    pub resolution: u32,
    pub train_frames: usize,
    pub test_frames: usize,
    pub motion: MotionSource,
    /// Which animation clip `MotionSource::Clip` samples.
    pub clip: usize,
    pub seed: u64,
    pub fps: f32,
    pub background: [u8; 3],
    pub deform: Deformation,
    pub gt_frames: GroundTruthFrames,
    /// The skeleton the capture carries (the surface motion is the same).
    #[serde(default)]
    pub rig: RigStyle,
}

impl Default for GeneratorOptions {
    fn default() -> Self {
        GeneratorOptions {
            views: 8,
            resolution: 256,
            train_frames: 120,
            test_frames: 40,
            motion: MotionSource::Clip,
            clip: 0,
            seed: 1,
            fps: 24.0,
            background: [255, 0, 255],
            deform: Deformation::Lbs,
            gt_frames: GroundTruthFrames::Test,
            rig: RigStyle::Plain,
        }
    }
}

/// Limits of a generator request, far beyond any useful capture, so that a typo cannot ask
/// for more memory or disk than a machine has (`--res 100000` is 160 GB of one frame's
/// buffers): each is refused with its flag before anything is allocated or written.
pub const MAX_VIEWS: usize = 512;
pub const RESOLUTION_RANGE: std::ops::RangeInclusive<u32> = 16..=4096;
pub const MAX_FRAMES: usize = 20_000;

impl GeneratorOptions {
    /// Checks the request's sizes against the limits above, and the posed surfaces the
    /// generator keeps in memory (`frames x vertices`) against half the machine's memory.
    pub fn check_request(&self, frames: usize, vertices: usize) -> Result<(), String> {
        if !(1..=MAX_VIEWS).contains(&self.views) {
            return Err(format!("--views {}: expected 1 to {MAX_VIEWS} cameras", self.views));
        }
        if !RESOLUTION_RANGE.contains(&self.resolution) {
            return Err(format!(
                "--res {}: expected {} to {} pixels",
                self.resolution,
                RESOLUTION_RANGE.start(),
                RESOLUTION_RANGE.end()
            ));
        }
        if !(1..=MAX_FRAMES).contains(&frames) {
            return Err(format!(
                "--train-frames and --test-frames: {frames} frames in all, expected 1 to {MAX_FRAMES}"
            ));
        }
        if !(self.fps > 0.0 && self.fps <= 10_000.0) {
            return Err(format!("--fps {}: expected a rate in (0, 10000] frames per second", self.fps));
        }
        let posed_bytes = frames as u128 * vertices as u128 * 12;
        if let Some(memory) = crate::cli::physical_memory_bytes()
            && posed_bytes > memory as u128 / 2
        {
            return Err(format!(
                "--train-frames and --test-frames: {frames} frames of {vertices} vertices need {:.1} GB of posed surfaces, more than half of this machine's {:.1} GB",
                posed_bytes as f64 / 1e9,
                memory as f64 / 1e9
            ));
        }
        Ok(())
    }
}

/// The capture's up axis: the generator always writes Z-up worlds.
pub const UP: Vec3 = Vec3::Z;

/// The surface of `character` in `pose` (LBS from its rest pose with its own weights).
pub fn pose_character(character: &Character, pose: &Pose) -> Vec<Vec3> {
    pose_character_with(character, pose, Deformation::Lbs)
}

/// The surface of `character` in `pose`, skinned from its bind pose by `deform` with its own
/// weights.
pub fn pose_character_with(character: &Character, pose: &Pose, deform: Deformation) -> Vec<Vec3> {
    let transforms = character.skeleton.skinning_transforms(&character.bind_pose, pose);
    match deform {
        Deformation::Lbs => linear_blend_skinning(&character.mesh.positions, &character.weights, &transforms),
        Deformation::Dqs => dual_quaternion_skinning(&character.mesh.positions, &character.weights, &transforms),
    }
}

/// Where the generator writes the character's own skinning weights, `[N, J]` float32 in the
/// vertex order of `template/mesh.obj`: not part of the capture format, a reference for
/// `eval --weights` and for tests whose truth must be known.
pub const TEMPLATE_WEIGHTS: &str = "template/weights.npy";

fn save_png<P: image::PixelWithColorType>(
    image: &image::ImageBuffer<P, Vec<P::Subpixel>>,
    path: &Path,
) -> Result<(), CaptureError>
where
    [P::Subpixel]: image::EncodableLayout,
{
    image.save(path).map_err(|e| CaptureError::content(path, format!("cannot write PNG: {e}")))
}

/// Writes a complete capture of `character` into `out`, which must be empty or absent.
/// Frames `0..train` are the training split (frame 0 is canonical), the rest the test split.
pub fn generate(
    character: &Character,
    options: &GeneratorOptions,
    out: &Path,
    show_progress: bool,
) -> Result<(), CaptureError> {
    generate_with_up(character, options, UP, out, show_progress)
}

/// Refuses an output folder that holds anything, so that no capture is overwritten.
fn ensure_empty_output(out: &Path) -> Result<(), CaptureError> {
    if out.exists() && std::fs::read_dir(out).map_err(|e| CaptureError::io(out, e))?.next().is_some() {
        return Err(CaptureError::content(
            out,
            "output folder is not empty; choose a new folder so no capture is overwritten",
        ));
    }
    Ok(())
}

/// [`generate`] in a world whose up axis is `up` (a Skeletool character's world is y-up).
pub fn generate_with_up(
    character: &Character,
    options: &GeneratorOptions,
    up: Vec3,
    out: &Path,
    show_progress: bool,
) -> Result<(), CaptureError> {
    ensure_empty_output(out)?;
    if options.train_frames == 0 {
        return Err(CaptureError::Request { message: "--train-frames: need at least one training frame".into() });
    }
    let frames = options.train_frames.saturating_add(options.test_frames);
    options
        .check_request(frames, character.mesh.vertex_count())
        .map_err(|message| CaptureError::Request { message })?;
    let skeleton = &character.skeleton;
    let (train, test) = match options.motion {
        MotionSource::Clip => {
            if options.clip >= character.clips.len() {
                let names: Vec<String> =
                    character.clips.iter().enumerate().map(|(i, c)| format!("{i}: '{}'", c.name)).collect();
                return Err(CaptureError::Request {
                    message: format!(
                        "--clip {}: character '{}' has no such clip (clips: [{}]); use --motion random for a character without clips",
                        options.clip,
                        character.name,
                        names.join(", ")
                    ),
                });
            }
            let train = character.sample_clip(options.clip, options.fps, options.train_frames, 0.0);
            let test = character.sample_clip(options.clip, options.fps, options.test_frames, 0.5 / options.fps);
            (train, test)
        }
        MotionSource::Random => {
            let train = motion::random_motion(skeleton, up, options.train_frames, options.fps, options.seed, 1.0);
            let test = motion::random_motion(
                skeleton,
                up,
                options.test_frames,
                options.fps,
                options.seed.wrapping_add(1_000_003),
                motion::TEST_RANGE_SCALE,
            );
            (train, test)
        }
    };
    let mut poses: Vec<Pose> = train.into_iter().chain(test).collect();
    let rigged;
    let character = match options.rig {
        RigStyle::Plain => character,
        RigStyle::Production => {
            let rig = ProductionRig::new(skeleton);
            poses = poses.iter().map(|p| rig.pose(skeleton, p)).collect();
            rigged = rig.character(character);
            &rigged
        }
    };
    let plan = FramePlan {
        train: (0..options.train_frames as u32).collect(),
        test: (options.train_frames as u32..poses.len() as u32).collect(),
        poses: poses.into_iter().enumerate().map(|(f, p)| (f as u32, p)).collect(),
    };
    render_capture(character, options, &plan, up, out, show_progress)
}

/// The frames of a capture to render: poses by frame number and their split.
#[derive(Clone, Debug)]
pub struct FramePlan {
    pub poses: BTreeMap<u32, Pose>,
    /// The first training frame is the canonical frame.
    pub train: Vec<u32>,
    pub test: Vec<u32>,
}

/// Renders the frames of `plan` into `out` (empty or absent) in a world whose up axis is
/// `up`; `options` give the cameras, images and ground truth (its motion fields are unused).
pub fn render_capture(
    character: &Character,
    options: &GeneratorOptions,
    plan: &FramePlan,
    up: Vec3,
    out: &Path,
    show_progress: bool,
) -> Result<(), CaptureError> {
    ensure_empty_output(out)?;
    if plan.train.is_empty() {
        return Err(CaptureError::Request { message: "--train-frames: need at least one training frame".into() });
    }
    options
        .check_request(plan.train.len() + plan.test.len(), character.mesh.vertex_count())
        .map_err(|message| CaptureError::Request { message })?;
    let up = up.normalize();
    let frames: Vec<u32> = plan.train.iter().chain(&plan.test).copied().collect();
    let mut poses = Vec::with_capacity(frames.len());
    for f in &frames {
        let pose = plan.poses.get(f).ok_or_else(|| CaptureError::content(out, format!("frame {f} has no pose")))?;
        poses.push(pose.clone());
    }
    let skeleton = &character.skeleton;
    let frame_count = poses.len();
    let train_frames = plan.train.clone();
    let test_frames = plan.test.clone();

    let posed: Vec<Vec<Vec3>> = poses.par_iter().map(|p| pose_character_with(character, p, options.deform)).collect();
    let all: Vec<Vec3> = posed.iter().flatten().copied().collect();
    let (lo, hi) = vinecs::mesh::bounds_of(&all);
    let centre = (lo + hi) / 2.0;
    let radius = all.iter().map(|p| (*p - centre).length()).fold(0.0, f32::max).max(1e-3);
    let cameras = rig::two_rings(options.views, options.resolution, centre, radius, up);
    let distance = (cameras[0].centre() - centre).length();
    let depth_range = ((distance - 2.0 * radius).max(0.01), distance + 2.0 * radius);
    let side = up.any_orthonormal_vector();
    let lighting = Lighting {
        to_light: (up + 0.6 * side + 0.3 * up.cross(side)).normalize(),
        ambient: 0.35,
        background: options.background,
    };
    let appearance = Appearance::new(character);

    for folder in ["images", "masks", "parsing"] {
        for cam in &cameras {
            let dir = out.join(folder).join(&cam.name);
            std::fs::create_dir_all(&dir).map_err(|e| CaptureError::io(&dir, e))?;
        }
    }
    let progress = if show_progress { ProgressBar::new(frame_count as u64) } else { ProgressBar::hidden() };
    progress.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {per_sec}, ETA {eta}")
            .unwrap()
            .progress_chars("=> "),
    );
    progress.set_message("rendering");
    (0..frame_count).into_par_iter().try_for_each(|f| {
        let mesh = character.mesh.with_positions(posed[f].clone());
        let normals = mesh.vertex_normals_of(&mesh.positions);
        for cam in &cameras {
            let view = render_view(&appearance, &posed[f], &normals, cam, &lighting, depth_range);
            let name = frame_file_name(frames[f]);
            save_png(&view.rgb, &out.join("images").join(&cam.name).join(&name))?;
            save_png(&view.mask, &out.join("masks").join(&cam.name).join(&name))?;
            save_png(&view.parsing, &out.join("parsing").join(&cam.name).join(&name))?;
        }
        progress.inc(1);
        Ok::<_, CaptureError>(())
    })?;
    progress.finish_and_clear();

    // Template: the canonical frame's surface with albedo colours.
    let canonical_frame = frames[0];
    let mut template = character.mesh.with_positions(posed[0].clone());
    template.colors = Some(appearance.vertex_albedo());
    let template_path = out.join("template").join("mesh.obj");
    std::fs::create_dir_all(template_path.parent().unwrap()).map_err(|e| CaptureError::io(&template_path, e))?;
    write_mesh(&template_path, &template).map_err(|e| CaptureError::content(&template_path, e.to_string()))?;
    write_weights(&out.join(TEMPLATE_WEIGHTS), &character.weights, character.skeleton.len())?;
    let gt_dir = out.join("gt");
    std::fs::create_dir_all(&gt_dir).map_err(|e| CaptureError::io(&gt_dir, e))?;
    let gt_frames: Vec<u32> = match options.gt_frames {
        GroundTruthFrames::Train => train_frames.clone(),
        GroundTruthFrames::Test => test_frames.clone(),
        GroundTruthFrames::All => train_frames.iter().chain(&test_frames).copied().collect(),
    };
    gt_frames.par_iter().try_for_each(|&f| {
        let path = gt_dir.join(format!("{f:06}.ply"));
        let k = frames.iter().position(|&g| g == f).expect("gt frames are rendered frames");
        let gt = TriMesh::new(posed[k].clone(), character.mesh.faces.clone());
        write_mesh(&path, &gt).map_err(|e| CaptureError::content(&path, e.to_string()))
    })?;

    let subject = Subject {
        name: character.name.clone(),
        up,
        fps: options.fps,
        canonical_frame,
        train: train_frames,
        test: test_frames,
        background: Some(options.background),
        parsing_labels: Some(PARSING_LABELS.iter().map(|s| s.to_string()).collect()),
    };
    let motion: BTreeMap<u32, Pose> = frames.iter().copied().zip(poses).collect();
    write_metadata(out, &subject, &cameras, skeleton, &motion)?;
    Ok(())
}
