//! Reading a capture directory (format version 1, docs/DATASET.md) into validated data.
//!
//! `Capture::open` reads and checks every JSON file and the header of every image the
//! splits need, so that training never fails half-way on a bad file: each problem is
//! reported with the file, the field and what was expected.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use glam::{Mat3, Quat, Vec3};
use image::{ImageDecoder, ImageReader};
use rayon::prelude::*;
use vinecs::mesh_io::read_mesh;
use vinecs::skeleton::Joint;
use vinecs::{Camera, Pose, Skeleton, TriMesh};

use crate::error::{CaptureError, read_json};
use crate::format::*;
use crate::key_options::KeyOptions;

/// Tolerance on |q| - 1 for rest quaternions and on R^T R - I for camera rotations.
const UNIT_TOLERANCE: f64 = 1e-3;

/// What the capture is: subject.json after validation.
#[derive(Clone, Debug)]
pub struct Subject {
    pub name: String,
    /// Unit up axis of the world.
    pub up: Vec3,
    pub fps: f32,
    pub canonical_frame: u32,
    pub train: Vec<u32>,
    pub test: Vec<u32>,
    pub background: Option<[u8; 3]>,
    pub parsing_labels: Option<Vec<String>>,
}

pub struct Capture {
    pub root: PathBuf,
    pub subject: Subject,
    pub cameras: Vec<Camera>,
    pub skeleton: Skeleton,
    pub motion: BTreeMap<u32, Pose>,
    pub has_masks: bool,
    pub has_parsing: bool,
    /// How masks are keyed where the capture has no `masks/` ([`Capture::with_key_options`]).
    key: KeyOptions,
    /// Whether a cache could not be written already (warned once, not for every view).
    pub(crate) cache_warned: std::sync::atomic::AtomicBool,
}

/// Every number must stay finite once it is an f32, which is how the pipeline holds it (1e300 is a
/// finite f64 but an infinite f32).
fn finite(file: &Path, field: &str, values: &[f64]) -> Result<(), CaptureError> {
    match values.iter().find(|v| !finite_f32(**v)) {
        Some(v) => {
            Err(CaptureError::field(file, field, "finite numbers within the f32 range (|x| < 3.4e38)", number(*v)))
        }
        None => Ok(()),
    }
}

/// A template or ground-truth surface of a capture, its vertices within [`MAX_COORDINATE`].
fn read_surface(path: &Path) -> Result<TriMesh, CaptureError> {
    let mesh = read_mesh(path)?;
    match vertex_out_of_range(&mesh) {
        Some(message) => Err(CaptureError::content(path, message)),
        None => Ok(mesh),
    }
}

/// What is wrong with the first vertex of `mesh` that is not finite within [`MAX_COORDINATE`]
/// metres of the origin, if one is not.
pub fn vertex_out_of_range(mesh: &TriMesh) -> Option<String> {
    let v = mesh.positions.iter().position(|p| !p.is_finite() || p.abs().max_element() as f64 > MAX_COORDINATE)?;
    Some(format!(
        "vertex {v} is at {}; expected finite coordinates within {MAX_COORDINATE} m of the origin (units are metres)",
        mesh.positions[v]
    ))
}

/// Longest axis-angle rotation a motion may hold, radians: trackers write a few turns at
/// most, and past about 10^4 an f32 angle keeps no precision (the runtime has the same bound).
pub const MAX_ROTATION_RADIANS: f64 = 1000.0;
/// Largest coordinate of a position (a root translation, a joint offset, a camera centre), in
/// metres: 10 km, far beyond any capture volume.
pub const MAX_COORDINATE: f64 = 1.0e4;

/// `values` are finite coordinates within [`MAX_COORDINATE`] metres.
fn position(file: &Path, field: &str, values: &[f64]) -> Result<(), CaptureError> {
    finite(file, field, values)?;
    match values.iter().find(|v| v.abs() > MAX_COORDINATE) {
        Some(v) => Err(CaptureError::field(
            file,
            field,
            format!("coordinates within {MAX_COORDINATE} m of the origin (units are metres)"),
            number(*v),
        )),
        None => Ok(()),
    }
}

/// `r` is a finite axis-angle vector of at most [`MAX_ROTATION_RADIANS`].
fn rotation(file: &Path, field: &str, r: &[f64; 3]) -> Result<(), CaptureError> {
    finite(file, field, r)?;
    let angle = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    match angle <= MAX_ROTATION_RADIANS {
        true => Ok(()),
        false => Err(CaptureError::field(
            file,
            field,
            format!("an axis-angle rotation of at most {MAX_ROTATION_RADIANS} radians"),
            format!("{} radians", number(angle)),
        )),
    }
}

fn finite_f32(v: f64) -> bool {
    (v as f32).is_finite()
}

/// A number as an error shows it: 1e300 rather than its 301 digits.
fn number(v: f64) -> String {
    if v.abs() >= 1e9 { format!("{v:e}") } else { v.to_string() }
}

fn vec3(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

impl Capture {
    pub fn open(root: &Path) -> Result<Capture, CaptureError> {
        if !root.is_dir() {
            return Err(CaptureError::content(root, "capture directory does not exist"));
        }
        let skeleton = read_skeleton(&root.join("skeleton.json"))?;
        let motion = read_motion(&root.join("motion.json"), &skeleton)?;
        let subject = read_subject(&root.join("subject.json"), &motion)?;
        let cameras = read_cameras(&root.join("cameras.json"))?;
        let has_masks = root.join("masks").is_dir();
        let has_parsing = root.join("parsing").is_dir();
        if !has_masks && subject.background.is_none() {
            return Err(CaptureError::field(
                &root.join("subject.json"),
                "background",
                "a key colour [r, g, b] because the capture has no masks/ folder",
                "nothing",
            ));
        }
        if has_parsing && subject.parsing_labels.is_none() {
            return Err(CaptureError::field(
                &root.join("subject.json"),
                "parsing_labels",
                "label names because the capture has a parsing/ folder",
                "nothing",
            ));
        }
        let capture = Capture {
            root: root.to_path_buf(),
            subject,
            cameras,
            skeleton,
            motion,
            has_masks,
            has_parsing,
            key: KeyOptions::default(),
            cache_warned: Default::default(),
        };
        capture.check_camera_folders()?;
        capture.check_images()?;
        for warning in capture.implausible_cameras().into_iter().chain(capture.implausible_frames()) {
            tracing::warn!("{warning}");
        }
        Ok(capture)
    }

    /// The capture with its masks keyed by `key` where it has no `masks/` (the default keying
    /// otherwise): set once, when the capture is opened, for everything that reads its masks.
    pub fn with_key_options(self, key: KeyOptions) -> Capture {
        Capture { key, ..self }
    }

    /// How the capture's masks are keyed where it has no `masks/`.
    pub fn key_options(&self) -> &KeyOptions {
        &self.key
    }

    /// The capture with `frame` as its canonical frame instead of subject.json's: the frame a
    /// template reconstructed from the images was made in. Refused where the capture has a
    /// template (which is in the pose of its declared canonical frame) or no pose for `frame`.
    pub fn with_canonical_frame(mut self, frame: u32) -> Result<Capture, CaptureError> {
        let declared = self.subject.canonical_frame;
        if frame == declared {
            return Ok(self);
        }
        if self.template_path().exists() {
            return Err(CaptureError::field(
                &self.root.join("subject.json"),
                "canonical_frame",
                format!("frame {declared}, the pose of the capture's template ({})", self.template_path().display()),
                format!("frame {frame} asked for"),
            ));
        }
        if self.pose(frame).is_none() {
            return Err(CaptureError::field(
                &self.root.join("motion.json"),
                "frames",
                format!("a pose for frame {frame}, asked for as the canonical frame"),
                "none",
            ));
        }
        self.subject.canonical_frame = frame;
        Ok(self)
    }

    /// Cameras that are valid but probably wrong: a principal point outside the image (K in
    /// other units, or for another image size), or no joint of the canonical frame in view
    /// (R and t not world-to-camera, or another unit of length). One line per camera, naming
    /// `cameras.json` and the field.
    pub fn implausible_cameras(&self) -> Vec<String> {
        let file = self.root.join("cameras.json");
        let joints = self.skeleton.joint_positions(self.canonical_pose());
        let mut warnings = Vec::new();
        for (i, c) in self.cameras.iter().enumerate() {
            let (w, h) = (c.width as f32, c.height as f32);
            if !(0.0..=w).contains(&c.cx) || !(0.0..=h).contains(&c.cy) {
                warnings.push(format!(
                    "{}: cameras[{i}].K (camera {}): principal point ({}, {}) lies outside its {}x{} image; is K for another image size?",
                    file.display(),
                    c.name,
                    c.cx,
                    c.cy,
                    c.width,
                    c.height
                ));
            }
            let seen = joints
                .iter()
                .filter_map(|&x| c.project(x))
                .any(|(p, _)| p.x >= 0.0 && p.y >= 0.0 && p.x < w && p.y < h);
            if !seen {
                warnings.push(format!(
                    "{}: cameras[{i}].R/t (camera {}): none of the {} joints of the canonical frame {} projects into its image; are R and t world-to-camera, in metres?",
                    file.display(),
                    c.name,
                    joints.len(),
                    self.subject.canonical_frame
                ));
            }
        }
        warnings
    }

    /// Frames of the splits whose root joint lies far outside the space the cameras surround
    /// (twice their farthest distance from their centroid): a root translation in other units
    /// or another world frame, which would train on poses the images do not show.
    pub fn implausible_frames(&self) -> Vec<String> {
        if self.cameras.len() < 2 {
            return Vec::new();
        }
        let centres: Vec<Vec3> = self.cameras.iter().map(|c| c.centre()).collect();
        let centroid = centres.iter().copied().sum::<Vec3>() / centres.len() as f32;
        let reach = centres.iter().map(|c| c.distance(centroid)).fold(0.0, f32::max);
        let far: Vec<(u32, f32)> = self
            .used_frames()
            .into_iter()
            .map(|f| (f, self.skeleton.joint_positions(&self.motion[&f])[0].distance(centroid)))
            .filter(|&(_, d)| d > 2.0 * reach)
            .collect();
        match far.as_slice() {
            [] => Vec::new(),
            [(frame, distance), ..] => vec![format!(
                "{}: frame {frame}{}: the root joint lies {distance:.1} m from the centre of the cameras, which stand at most {reach:.1} m from it; is root_translation in metres, in the world frame of cameras.json?",
                self.root.join("motion.json").display(),
                if far.len() > 1 { format!(" and {} more frames", far.len() - 1) } else { String::new() },
            )],
        }
    }

    /// Every frame the splits use, plus the canonical frame, sorted.
    pub fn used_frames(&self) -> Vec<u32> {
        let mut frames: BTreeSet<u32> = self.subject.train.iter().chain(&self.subject.test).copied().collect();
        frames.insert(self.subject.canonical_frame);
        frames.into_iter().collect()
    }

    pub fn pose(&self, frame: u32) -> Option<&Pose> {
        self.motion.get(&frame)
    }

    pub fn canonical_pose(&self) -> &Pose {
        &self.motion[&self.subject.canonical_frame]
    }

    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }

    pub fn image_path(&self, camera: usize, frame: u32) -> PathBuf {
        self.root.join("images").join(&self.cameras[camera].name).join(frame_file_name(frame))
    }

    pub fn mask_path(&self, camera: usize, frame: u32) -> PathBuf {
        self.root.join("masks").join(&self.cameras[camera].name).join(frame_file_name(frame))
    }

    pub fn parsing_path(&self, camera: usize, frame: u32) -> PathBuf {
        self.root.join("parsing").join(&self.cameras[camera].name).join(frame_file_name(frame))
    }

    pub fn template_path(&self) -> PathBuf {
        self.root.join("template").join("mesh.obj")
    }

    /// The RGB image of a camera and frame.
    pub fn image(&self, camera: usize, frame: u32) -> Result<image::RgbImage, CaptureError> {
        let path = self.image_path(camera, frame);
        let image = image::open(&path).map_err(|e| CaptureError::content(&path, format!("cannot decode PNG: {e}")))?;
        match image {
            image::DynamicImage::ImageRgb8(rgb) => Ok(rgb),
            other => Err(CaptureError::field(&path, "colour type", "8-bit RGB", format!("{:?}", other.color()))),
        }
    }

    /// The 8-bit label map of a camera and frame, or `None` when the capture has no parsing.
    pub fn parsing(&self, camera: usize, frame: u32) -> Result<Option<image::GrayImage>, CaptureError> {
        if !self.has_parsing {
            return Ok(None);
        }
        let path = self.parsing_path(camera, frame);
        let labels = read_gray(&path, &self.cameras[camera])?;
        let count = self.subject.parsing_labels.as_ref().map_or(0, Vec::len);
        if let Some(bad) = labels.pixels().find(|p| p.0[0] as usize >= count) {
            return Err(CaptureError::field(
                &path,
                "label id",
                format!("ids below {count} (parsing_labels in subject.json)"),
                bad.0[0],
            ));
        }
        Ok(Some(labels))
    }

    /// The canonical template, when the capture has one.
    pub fn template(&self) -> Result<Option<TriMesh>, CaptureError> {
        let path = self.template_path();
        if !path.exists() {
            return Ok(None);
        }
        read_surface(&path).map(Some)
    }

    /// Path of the ground-truth surface of a frame (`gt/<frame>.ply` or `.obj`), if any.
    pub fn gt_path(&self, frame: u32) -> Option<PathBuf> {
        ["ply", "obj"].iter().map(|ext| self.root.join("gt").join(format!("{frame:06}.{ext}"))).find(|p| p.exists())
    }

    /// The ground-truth surface of a frame; both a `.ply` and an `.obj` of one frame is an
    /// error, since which of them is the truth cannot be told.
    pub fn gt(&self, frame: u32) -> Result<Option<TriMesh>, CaptureError> {
        let [ply, obj] = ["ply", "obj"].map(|ext| self.root.join("gt").join(format!("{frame:06}.{ext}")));
        if ply.exists() && obj.exists() {
            return Err(CaptureError::content(
                &obj,
                format!("{} exists too; keep one ground-truth surface per frame", ply.display()),
            ));
        }
        match self.gt_path(frame) {
            None => Ok(None),
            Some(path) => read_surface(&path).map(Some),
        }
    }

    fn check_camera_folders(&self) -> Result<(), CaptureError> {
        let images = self.root.join("images");
        let entries = std::fs::read_dir(&images).map_err(|e| CaptureError::io(&images, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| CaptureError::io(&images, e))?;
            let name = entry.file_name().to_string_lossy().to_string();
            if entry.path().is_dir() && self.camera_index(&name).is_none() {
                return Err(CaptureError::content(
                    &entry.path(),
                    "image folder has no camera of that name in cameras.json",
                ));
            }
        }
        Ok(())
    }

    /// Checks that every image, mask and parsing map the splits need exists with the
    /// camera's size and the right pixel format (headers only).
    fn check_images(&self) -> Result<(), CaptureError> {
        let frames = self.used_frames();
        let jobs: Vec<(usize, u32)> =
            (0..self.cameras.len()).flat_map(|c| frames.iter().map(move |&f| (c, f))).collect();
        jobs.par_iter().try_for_each(|&(camera, frame)| {
            let cam = &self.cameras[camera];
            check_header(&self.image_path(camera, frame), cam, image::ColorType::Rgb8, "8-bit RGB")?;
            if self.has_masks {
                check_header(&self.mask_path(camera, frame), cam, image::ColorType::L8, "8-bit grey")?;
            }
            if self.has_parsing {
                check_header(&self.parsing_path(camera, frame), cam, image::ColorType::L8, "8-bit label ids")?;
            }
            Ok(())
        })
    }
}

pub(crate) fn read_gray(path: &Path, camera: &Camera) -> Result<image::GrayImage, CaptureError> {
    let image = image::open(path).map_err(|e| match e {
        image::ImageError::IoError(io) => CaptureError::io(path, io),
        other => CaptureError::content(path, format!("cannot decode PNG: {other}")),
    })?;
    let image::DynamicImage::ImageLuma8(gray) = image else {
        return Err(CaptureError::field(path, "colour type", "8-bit grey", format!("{:?}", image.color())));
    };
    if gray.dimensions() != (camera.width, camera.height) {
        return Err(CaptureError::field(
            path,
            "size",
            format!("{}x{} (camera {})", camera.width, camera.height, camera.name),
            format!("{}x{}", gray.width(), gray.height()),
        ));
    }
    Ok(gray)
}

fn check_header(path: &Path, camera: &Camera, color: image::ColorType, what: &str) -> Result<(), CaptureError> {
    let reader = ImageReader::open(path).map_err(|e| CaptureError::io(path, e))?;
    let decoder = reader
        .with_guessed_format()
        .map_err(|e| CaptureError::io(path, e))?
        .into_decoder()
        .map_err(|e| CaptureError::content(path, format!("cannot read image header: {e}")))?;
    let (w, h) = decoder.dimensions();
    if (w, h) != (camera.width, camera.height) {
        return Err(CaptureError::field(
            path,
            "size",
            format!("{}x{} (camera {} in cameras.json)", camera.width, camera.height, camera.name),
            format!("{w}x{h}"),
        ));
    }
    if decoder.color_type() != color {
        return Err(CaptureError::field(path, "colour type", what, format!("{:?}", decoder.color_type())));
    }
    Ok(())
}

fn read_subject(file: &Path, motion: &BTreeMap<u32, Pose>) -> Result<Subject, CaptureError> {
    let s: SubjectFile = read_json(file)?;
    if s.format != FORMAT_NAME {
        return Err(CaptureError::field(file, "format", format!("\"{FORMAT_NAME}\""), format!("\"{}\"", s.format)));
    }
    if s.version != FORMAT_VERSION {
        return Err(CaptureError::field(file, "version", FORMAT_VERSION, s.version));
    }
    if s.units != "meters" {
        return Err(CaptureError::field(file, "units", "\"meters\"", format!("\"{}\"", s.units)));
    }
    finite(file, "up", &s.up)?;
    let up = vec3(s.up);
    if up.length() < 1e-6 {
        return Err(CaptureError::field(file, "up", "a non-zero direction", format!("{:?}", s.up)));
    }
    if !(finite_f32(s.fps) && s.fps > 0.0) {
        return Err(CaptureError::field(file, "fps", "a positive number within the f32 range", number(s.fps)));
    }
    if !motion.contains_key(&s.canonical_frame) {
        return Err(CaptureError::field(file, "canonical_frame", "a frame listed in motion.json", s.canonical_frame));
    }
    let mut seen: BTreeMap<u32, &str> = BTreeMap::new();
    if let Some(split) = s.splits.keys().find(|k| *k != "train" && *k != "test") {
        return Err(CaptureError::field(
            file,
            format!("splits.{split}"),
            "only the splits \"train\" and \"test\"",
            format!("\"{split}\""),
        ));
    }
    for (split, frames) in ["train", "test"].iter().filter_map(|k| s.splits.get_key_value(*k)) {
        for (i, &frame) in frames.iter().enumerate() {
            if let Some(other) = seen.insert(frame, split.as_str()) {
                let expected = if other == split {
                    "each frame once".to_string()
                } else {
                    format!("a frame in one split only (frame {frame} is also in \"{other}\")")
                };
                return Err(CaptureError::field(file, format!("splits.{split}[{i}]"), expected, frame));
            }
            if !motion.contains_key(&frame) {
                return Err(CaptureError::field(
                    file,
                    format!("splits.{split}[{i}]"),
                    "a frame listed in motion.json",
                    frame,
                ));
            }
        }
    }
    let train = s.splits.get("train").cloned().unwrap_or_default();
    if train.is_empty() {
        return Err(CaptureError::field(file, "splits.train", "at least one training frame", "none"));
    }
    if let Some(labels) = &s.parsing_labels
        && labels.len() > 256
    {
        return Err(CaptureError::field(file, "parsing_labels", "at most 256 labels (8-bit ids)", labels.len()));
    }
    Ok(Subject {
        name: s.name,
        up: up.normalize(),
        fps: s.fps as f32,
        canonical_frame: s.canonical_frame,
        train,
        test: s.splits.get("test").cloned().unwrap_or_default(),
        background: s.background,
        parsing_labels: s.parsing_labels,
    })
}

/// Converts a camera entry to a [`Camera`], checking intrinsics and the rotation.
pub fn camera_from_entry(file: &Path, i: usize, c: &CameraEntry) -> Result<Camera, CaptureError> {
    let field = |name: &str| format!("cameras[{i}].{name}");
    if c.name.is_empty() || c.name.contains(['/', '\\']) || c.name == "." || c.name == ".." {
        return Err(CaptureError::field(file, field("name"), "a folder name", format!("\"{}\"", c.name)));
    }
    if c.width == 0 || c.height == 0 {
        return Err(CaptureError::field(
            file,
            field("width/height"),
            "positive image size",
            format!("{}x{}", c.width, c.height),
        ));
    }
    finite(file, &field("K"), c.k.as_flattened())?;
    finite(file, &field("R"), c.r.as_flattened())?;
    position(file, &field("t"), &c.t)?;
    let k = c.k;
    // Finite (checked above), so `<=` also refuses nothing else.
    if k[0][0] <= 0.0 {
        return Err(CaptureError::field(file, field("K[0][0]"), "a positive focal length fx", k[0][0]));
    }
    if k[1][1] <= 0.0 {
        return Err(CaptureError::field(file, field("K[1][1]"), "a positive focal length fy", k[1][1]));
    }
    if k[1][0] != 0.0 || k[2][0] != 0.0 || k[2][1] != 0.0 || k[2][2] != 1.0 {
        return Err(CaptureError::field(file, field("K"), "[[fx, s, cx], [0, fy, cy], [0, 0, 1]]", format!("{k:?}")));
    }
    let r = Mat3::from_cols_array_2d(&c.r.map(|row| row.map(|x| x as f32))).transpose();
    let orthogonality = (r.transpose() * r - Mat3::IDENTITY).to_cols_array().iter().fold(0.0f32, |m, x| m.max(x.abs()));
    if orthogonality as f64 > UNIT_TOLERANCE || r.determinant() <= 0.0 {
        return Err(CaptureError::field(
            file,
            field("R"),
            "a rotation matrix (orthonormal, determinant +1)",
            format!("{:?} (max |R^T R - I| = {orthogonality:.2e}, det = {:.4})", c.r, r.determinant()),
        ));
    }
    let distortion = c.distortion.unwrap_or([0.0; 5]);
    finite(file, &field("distortion"), &distortion)?;
    Ok(Camera {
        name: c.name.clone(),
        width: c.width,
        height: c.height,
        fx: k[0][0] as f32,
        fy: k[1][1] as f32,
        cx: k[0][2] as f32,
        cy: k[1][2] as f32,
        skew: k[0][1] as f32,
        rotation: r,
        translation: vec3(c.t),
        distortion: distortion.map(|x| x as f32),
    })
}

fn read_cameras(file: &Path) -> Result<Vec<Camera>, CaptureError> {
    let cameras: CamerasFile = read_json(file)?;
    if cameras.cameras.is_empty() {
        return Err(CaptureError::field(file, "cameras", "at least one camera", "none"));
    }
    let mut names = BTreeSet::new();
    cameras
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            if !names.insert(c.name.clone()) {
                return Err(CaptureError::field(
                    file,
                    format!("cameras[{i}].name"),
                    "a unique camera name",
                    format!("\"{}\" again", c.name),
                ));
            }
            camera_from_entry(file, i, c)
        })
        .collect()
}

fn read_skeleton(file: &Path) -> Result<Skeleton, CaptureError> {
    let s: SkeletonFile = read_json(file)?;
    if s.joints.is_empty() {
        return Err(CaptureError::field(file, "joints", "at least one joint", "none"));
    }
    let mut names = BTreeSet::new();
    let mut joints = Vec::with_capacity(s.joints.len());
    for (i, j) in s.joints.iter().enumerate() {
        let field = |name: &str| format!("joints[{i}].{name}");
        if !names.insert(j.name.clone()) {
            return Err(CaptureError::field(
                file,
                field("name"),
                "a unique joint name",
                format!("\"{}\" again", j.name),
            ));
        }
        let parent = match (i, j.parent) {
            (0, -1) => None,
            (0, p) => {
                return Err(CaptureError::field(file, field("parent"), "-1 (the first joint is the root)", p));
            }
            (_, p) if p >= 0 && (p as usize) < i => Some(p as usize),
            (_, p) => {
                return Err(CaptureError::field(
                    file,
                    field("parent"),
                    format!("the index of an earlier joint (0..{i})"),
                    p,
                ));
            }
        };
        position(file, &field("offset"), &j.offset)?;
        let rest_rotation = match j.rotation {
            None => Quat::IDENTITY,
            Some(q) => {
                finite(file, &field("rotation"), &q)?;
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > UNIT_TOLERANCE {
                    return Err(CaptureError::field(
                        file,
                        field("rotation"),
                        "a unit quaternion [x, y, z, w]",
                        format!("{q:?} (norm {norm:.6})"),
                    ));
                }
                Quat::from_xyzw(q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32).normalize()
            }
        };
        joints.push(Joint { name: j.name.clone(), parent, offset: vec3(j.offset), rest_rotation });
    }
    Ok(Skeleton { joints })
}

/// A file in the format of `motion.json` for `skeleton`, checked as the capture reader checks it.
pub fn read_motion(file: &Path, skeleton: &Skeleton) -> Result<BTreeMap<u32, Pose>, CaptureError> {
    let m: MotionFile = read_json(file)?;
    if m.frames.is_empty() {
        return Err(CaptureError::field(file, "frames", "at least one frame", "none"));
    }
    let mut motion = BTreeMap::new();
    for (i, f) in m.frames.iter().enumerate() {
        let field = |name: &str| format!("frames[{i}].{name}");
        if f.rotations.len() != skeleton.len() {
            return Err(CaptureError::field(
                file,
                field("rotations"),
                format!("{} axis-angle vectors (one per joint of skeleton.json)", skeleton.len()),
                f.rotations.len(),
            ));
        }
        position(file, &field("root_translation"), &f.root_translation)?;
        for (j, r) in f.rotations.iter().enumerate() {
            rotation(file, &format!("frames[{i}].rotations[{j}]"), r)?;
        }
        let pose = Pose {
            root_translation: vec3(f.root_translation),
            rotations: f.rotations.iter().map(|&r| vec3(r)).collect(),
        };
        if motion.insert(f.frame, pose).is_some() {
            return Err(CaptureError::field(file, field("frame"), "each frame index once", f.frame));
        }
    }
    Ok(motion)
}
