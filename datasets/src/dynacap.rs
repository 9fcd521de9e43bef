//! Importing a DynaCap-style capture folder (Skeletool files plus images) into the capture
//! format.
//!
//! The folder holds a `calibration` file (or one `*.calibration`), the actor's `.character`
//! with its files, the tracked `.motion`, and per camera its images and foreground masks under
//! `images/` and `masks/`: either a folder of PNG or JPEG files (the frame number is the last
//! run of digits in the file name) or a video `.mp4` / `.avi`, decoded with `ffmpeg`, whose
//! first frame is the motion's first frame unless told otherwise. A camera's folder or video
//! is named after the camera in the calibration or after its position, `stream%03d`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, bail};
use glam::Vec3;
use image::{GrayImage, RgbImage, imageops::FilterType};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use vinecs::lbs::linear_blend_skinning;
use vinecs::mesh_io::write_mesh;
use vinecs::{Camera, Pose};

use crate::capture::Subject;
use crate::format::frame_file_name;
use crate::frame_range::FrameRange;
use crate::generator::TEMPLATE_WEIGHTS;
use crate::generator::render::Appearance;
use crate::mask_cleanup::clean_mask;
use crate::skeletool::{BoneRule, Calibration, CharacterFile, SkeletoolCharacter, SkeletoolMotion, SkeletoolSkeleton};
use crate::video::decode_frames;
use crate::weights_file::write_weights;
use crate::writer::write_metadata;

const IMAGE_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];
const VIDEO_EXTENSIONS: [&str; 2] = ["mp4", "avi"];

#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub root: PathBuf,
    pub out: PathBuf,
    /// Defaults: `root/calibration` or the one `*.calibration` in `root`.
    pub calibration: Option<PathBuf>,
    /// Default: the one `.character` in `root` or a folder below it.
    pub character: Option<PathBuf>,
    /// Default: the one `.motion` in `root` or a folder below it, other than the rest pose.
    pub motion: Option<PathBuf>,
    /// Default: `root/images` and `root/masks`.
    pub images: Option<PathBuf>,
    pub masks: Option<PathBuf>,
    /// Cameras to import by calibration name; all when empty.
    pub cameras: Vec<String>,
    /// Motion frames to import; all when `None`.
    pub frames: Option<FrameRange>,
    /// Every `step`-th of the selected frames.
    pub step: usize,
    /// Frames of the import that form the test split.
    pub test_frames: Option<FrameRange>,
    /// Image width after resizing (height in proportion); intrinsics follow.
    pub resize: Option<u32>,
    /// Motion frame shown by the first frame of every video; default the motion's first.
    pub video_first_frame: Option<u32>,
    pub bone_rule: BoneRule,
    pub fps: f32,
}

impl ImportOptions {
    pub fn new(root: &Path, out: &Path) -> ImportOptions {
        ImportOptions {
            root: root.to_path_buf(),
            out: out.to_path_buf(),
            calibration: None,
            character: None,
            motion: None,
            images: None,
            masks: None,
            cameras: Vec::new(),
            frames: None,
            step: 1,
            test_frames: None,
            resize: None,
            video_first_frame: None,
            bone_rule: BoneRule::Stem,
            fps: 25.0,
        }
    }
}

/// Where one camera's frames come from.
#[derive(Clone, Debug)]
enum Source {
    Folder(BTreeMap<u32, PathBuf>),
    Video(PathBuf),
}

/// Files in `dirs` (and their sub-folders one level down) whose extension is `extension`.
fn find_files(dirs: &[&Path], extension: &str) -> Vec<PathBuf> {
    let mut found = BTreeSet::new();
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if let Ok(inner) = std::fs::read_dir(&path) {
                    found.extend(
                        inner.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == extension)),
                    );
                }
            } else if path.extension().is_some_and(|e| e == extension) {
                found.insert(path);
            }
        }
    }
    found.into_iter().collect()
}

fn the_one(root: &Path, what: &str, mut candidates: Vec<PathBuf>, flag: &str) -> anyhow::Result<PathBuf> {
    match candidates.len() {
        1 => Ok(candidates.remove(0)),
        0 => bail!("{}: no {what} found; name it with {flag}", root.display()),
        _ => bail!(
            "{}: several {what}s ({}); name one with {flag}",
            root.display(),
            candidates.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// The frame number in a file name: its last run of digits.
fn frame_number(path: &Path) -> Option<u32> {
    let stem = path.file_stem()?.to_str()?;
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end].rfind(|c: char| !c.is_ascii_digit()).map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

/// The frames of camera `index` (named `name`) under `dir`.
fn find_source(dir: &Path, index: usize, name: &str) -> anyhow::Result<Source> {
    let names = [name.to_string(), format!("stream{index:03}")];
    for n in &names {
        let folder = dir.join(n);
        if folder.is_dir() {
            let mut frames = BTreeMap::new();
            for entry in std::fs::read_dir(&folder).with_context(|| folder.display().to_string())?.flatten() {
                let path = entry.path();
                let image = path
                    .extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
                if let (true, Some(f)) = (image, frame_number(&path))
                    && let Some(other) = frames.insert(f, path.clone())
                {
                    bail!("{} and {} both hold frame {f}", other.display(), path.display());
                }
            }
            return Ok(Source::Folder(frames));
        }
        for extension in VIDEO_EXTENSIONS {
            let video = dir.join(format!("{n}.{extension}"));
            if video.is_file() {
                return Ok(Source::Video(video));
            }
        }
    }
    bail!(
        "{}: camera {name} has no image folder or video (looked for {} as a folder or .mp4 / .avi)",
        dir.display(),
        names.join(" and ")
    )
}

/// What an import wrote.
#[derive(Clone, Debug)]
pub struct ImportReport {
    pub cameras: usize,
    pub frames: Vec<u32>,
    pub character: PathBuf,
    pub motion: PathBuf,
}

/// Converts a DynaCap-style folder into a capture at `options.out` (empty or absent).
pub fn import(options: &ImportOptions, show_progress: bool) -> anyhow::Result<ImportReport> {
    let root = &options.root;
    let out = &options.out;
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        bail!("{}: output folder is not empty; choose a new folder so no capture is overwritten", out.display());
    }
    if options.step == 0 {
        bail!("--step must be at least 1");
    }
    if !root.is_dir() {
        bail!("{}: --root: no such folder", root.display());
    }
    let calibration_file = match &options.calibration {
        Some(f) => f.clone(),
        None if root.join("calibration").is_file() => root.join("calibration"),
        None => the_one(root, "calibration file", find_files(&[root], "calibration"), "--calibration")?,
    };
    let character_file = match &options.character {
        Some(f) => f.clone(),
        None => the_one(root, "`.character` file", find_files(&[root], "character"), "--character")?,
    };
    let character_paths = CharacterFile::read(&character_file)?.resolved(&character_file);
    let motion_file = match &options.motion {
        Some(f) => f.clone(),
        None => {
            let rest = std::fs::canonicalize(&character_paths.pose).ok();
            let motions =
                find_files(&[root], "motion").into_iter().filter(|p| std::fs::canonicalize(p).ok() != rest).collect();
            the_one(root, "tracked `.motion` file", motions, "--motion")?
        }
    };
    let skeleton = SkeletoolSkeleton::read(&character_paths.skeleton)?;
    let motion = SkeletoolMotion::read(&motion_file, skeleton.dofs.len())?;
    let actor = SkeletoolCharacter::load(&character_file, options.bone_rule, &[(&motion_file, &motion)])?;

    let calibration = Calibration::read(&calibration_file)?;
    let all_cameras = calibration.to_cameras(&calibration_file)?;
    let chosen: Vec<usize> = if options.cameras.is_empty() {
        (0..all_cameras.len()).collect()
    } else {
        options
            .cameras
            .iter()
            .map(|name| {
                all_cameras
                    .iter()
                    .position(|c| &c.name == name)
                    .with_context(|| format!("{}: no camera `{name}` in the calibration", calibration_file.display()))
            })
            .collect::<anyhow::Result<_>>()?
    };

    let mut frames: Vec<u32> =
        motion.frames.iter().map(|(f, _)| *f).filter(|f| options.frames.is_none_or(|r| r.contains(*f))).collect();
    frames.sort_unstable();
    let frames: Vec<u32> = frames.into_iter().step_by(options.step).collect();
    if frames.is_empty() {
        bail!("{}: no motion frame in the selected range", motion_file.display());
    }
    let (test, train): (Vec<u32>, Vec<u32>) =
        frames.iter().partition(|&&f| options.test_frames.is_some_and(|r| r.contains(f)));
    if train.is_empty() {
        bail!("every selected frame is a test frame; at least one training frame is needed");
    }
    let first_motion_frame = motion.frames.iter().map(|(f, _)| *f).min().unwrap_or(0);
    let video_first = options.video_first_frame.unwrap_or(first_motion_frame);

    let images_dir = options.images.clone().unwrap_or_else(|| root.join("images"));
    let masks_dir = options.masks.clone().unwrap_or_else(|| root.join("masks"));
    let mut cameras: Vec<Camera> = Vec::new();
    let mut sources = Vec::new();
    for &c in &chosen {
        let camera = &all_cameras[c];
        sources.push((find_source(&images_dir, c, &camera.name)?, find_source(&masks_dir, c, &camera.name)?));
        cameras.push(match options.resize {
            Some(width) => {
                let height = ((camera.height as f64 * width as f64 / camera.width as f64).round() as u32).max(1);
                camera.rescaled(width, height)
            }
            None => camera.clone(),
        });
    }

    for folder in ["images", "masks"] {
        for cam in &cameras {
            std::fs::create_dir_all(out.join(folder).join(&cam.name))?;
        }
    }
    let progress =
        if show_progress { ProgressBar::new((cameras.len() * frames.len() * 2) as u64) } else { ProgressBar::hidden() };
    progress.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} images, {per_sec}, ETA {eta}")
            .unwrap()
            .progress_chars("=> "),
    );
    progress.set_message("importing");
    let wanted: BTreeSet<u32> = frames.iter().copied().collect();
    let jobs: Vec<(usize, bool)> = (0..cameras.len()).flat_map(|k| [(k, false), (k, true)]).collect();
    jobs.par_iter().try_for_each(|&(k, is_mask)| -> anyhow::Result<()> {
        let original = &all_cameras[chosen[k]];
        let camera = &cameras[k];
        let folder = if is_mask { "masks" } else { "images" };
        let target = |frame: u32| out.join(folder).join(&camera.name).join(frame_file_name(frame));
        let size = (original.width, original.height);
        let store = |frame: u32, image: image::DynamicImage, origin: &dyn Fn() -> String| -> anyhow::Result<()> {
            if image.width() != size.0 || image.height() != size.1 {
                bail!(
                    "{}: {}x{} pixels, but the calibration gives camera {} {}x{}",
                    origin(),
                    image.width(),
                    image.height(),
                    original.name,
                    size.0,
                    size.1
                );
            }
            let resized = |img: image::DynamicImage| match options.resize {
                Some(_) => img.resize_exact(camera.width, camera.height, FilterType::Triangle),
                None => img,
            };
            let path = target(frame);
            if is_mask {
                clean_mask(&resized(image).to_luma8()).save(&path)?;
            } else {
                resized(image).to_rgb8().save(&path)?;
            }
            progress.inc(1);
            Ok(())
        };
        let source = if is_mask { &sources[k].1 } else { &sources[k].0 };
        match source {
            Source::Folder(files) => frames.par_iter().try_for_each(|&f| {
                let path = files
                    .get(&f)
                    .with_context(|| format!("camera {}: no {folder} file for frame {f}", original.name))?;
                let image = image::open(path).with_context(|| format!("cannot read {}", path.display()))?;
                store(f, image, &|| path.display().to_string())
            }),
            Source::Video(video) => {
                if wanted.first().is_some_and(|&f| f < video_first) {
                    bail!(
                        "frame {} comes before the first frame of {} (motion frame {video_first})",
                        wanted.first().unwrap(),
                        video.display()
                    );
                }
                let indices: BTreeSet<u32> = wanted.iter().map(|f| f - video_first).collect();
                let pending = Mutex::new(Vec::new());
                let (w, h) = decode_frames(video, &indices, is_mask, |index, pixels| {
                    pending.lock().unwrap().push((index, pixels));
                    Ok(())
                })?;
                for (index, pixels) in pending.into_inner().unwrap() {
                    let image = if is_mask {
                        image::DynamicImage::ImageLuma8(GrayImage::from_raw(w, h, pixels).expect("frame size"))
                    } else {
                        image::DynamicImage::ImageRgb8(RgbImage::from_raw(w, h, pixels).expect("frame size"))
                    };
                    store(index + video_first, image, &|| format!("{} frame {index}", video.display()))?;
                }
                Ok(())
            }
        }
    })?;
    progress.finish_and_clear();

    // Template: the OBJ carried from its rest pose to the canonical frame, coloured by its texture.
    let poses: BTreeMap<u32, Pose> =
        frames.iter().map(|&f| (f, actor.conversion.pose(motion.frame(f).expect("selected")))).collect();
    let canonical = train[0];
    let skeleton = &actor.conversion.skeleton;
    let transforms = skeleton.skinning_transforms(&actor.bind_pose, &poses[&canonical]);
    let mut template = actor.obj_mesh();
    template.positions = linear_blend_skinning(&template.positions, &actor.obj_weights, &transforms);
    let character = actor.to_character();
    let albedo = Appearance::new(&character).vertex_albedo();
    let mut colors = vec![Vec3::ONE; template.positions.len()];
    for (split, &v) in actor.obj.vertex_source.iter().enumerate().rev() {
        colors[v] = albedo[split];
    }
    template.colors = Some(colors);
    let template_path = out.join("template").join("mesh.obj");
    std::fs::create_dir_all(template_path.parent().unwrap())?;
    write_mesh(&template_path, &template)?;
    write_weights(&out.join(TEMPLATE_WEIGHTS), &actor.obj_weights, skeleton.len())?;

    let subject = Subject {
        name: character.name.clone(),
        up: Vec3::Y,
        fps: options.fps,
        canonical_frame: canonical,
        train,
        test,
        background: None,
        parsing_labels: None,
    };
    write_metadata(out, &subject, &cameras, skeleton, &poses)?;
    Ok(ImportReport { cameras: cameras.len(), frames, character: character_file, motion: motion_file })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_numbers_are_the_last_digit_run() {
        assert_eq!(frame_number(Path::new("a/image_c_003_f_000127.png")), Some(127));
        assert_eq!(frame_number(Path::new("000042.png")), Some(42));
        assert_eq!(frame_number(Path::new("frame.png")), None);
    }
}
