//! Tracker-like errors on a capture whose truth is known: the training frames' poses
//! perturbed as a marker-less tracker gets them wrong, and their masks eroded or dilated as a
//! segmenter's are. The canonical and test frames keep the truth, so that an evaluation
//! measures what the errors did to learning. The perturbed capture is a capture like any
//! other (docs/DATASET.md); what was done, and the true poses, are kept beside it in
//! `perturbation.json` and `truth/motion.json`, which only tools that measure pose errors read.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vinecs::Pose;
use vinecs::distance_transform::distance_to;
use vinecs::skeleton::{axis_angle_to_quat, quat_to_axis_angle};

use crate::capture::{Capture, read_motion};
use crate::error::{CaptureError, read_json, write_json};
use crate::writer::write_motion;

/// Where a perturbed capture records what was done.
pub const PERTURBATION_FILE: &str = "perturbation.json";
/// Where a perturbed capture keeps the true poses of every frame.
pub const TRUE_MOTION_FILE: &str = "truth/motion.json";

/// How much to perturb; zero leaves that part as it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerturbOptions {
    /// Standard deviation, degrees, of the Gaussian rotation about each axis composed on the
    /// right of every joint's local rotation (the root's included).
    pub pose_noise_degrees: f64,
    /// Standard deviation, metres, of the Gaussian added to each coordinate of the root
    /// translation.
    pub root_noise_meters: f64,
    /// Frames over which the pose errors' correlation falls to 1/e ([`TrackerNoise`]): a
    /// tracker's errors drift with the motion rather than jump every frame. 0: independent
    /// frames.
    #[serde(default)]
    pub pose_noise_frames: f64,
    /// Each training mask is eroded (negative) or dilated (positive) by a radius drawn
    /// uniformly from `[-mask_noise_pixels, mask_noise_pixels]`.
    pub mask_noise_pixels: f64,
    pub seed: u64,
    /// Also perturb the test frames' poses (not their masks), as when the test poses come
    /// from the same tracker: `eval --fit-test-poses` then has something to fit.
    #[serde(default)]
    pub test_poses: bool,
}

/// `perturbation.json`: what [`perturb_capture`] did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Perturbation {
    pub source: PathBuf,
    pub options: PerturbOptions,
    /// The frames whose poses and masks were perturbed (the train split less the canonical
    /// frame).
    pub frames: Vec<u32>,
    /// The test frames whose poses were perturbed (with `test_poses`; their masks never are).
    #[serde(default)]
    pub test_frames: Vec<u32>,
    /// The true motion of every frame, relative to the capture root.
    pub true_motion: PathBuf,
    /// Per camera name, the erosion (< 0) or dilation radius in pixels of each frame of
    /// `frames`, in that order; empty without mask noise.
    pub mask_radii: BTreeMap<String, Vec<f32>>,
}

/// Upper bounds far beyond any tracker's error, so that a slip of the unit (radians given as
/// degrees, centimetres as metres) is refused rather than written.
const MAX_POSE_NOISE_DEGREES: f64 = 45.0;
const MAX_ROOT_NOISE_METERS: f64 = 0.5;
const MAX_MASK_NOISE_PIXELS: f64 = 32.0;
const MAX_POSE_NOISE_FRAMES: f64 = 1000.0;

impl PerturbOptions {
    pub fn validate(&self) -> Result<(), String> {
        for (flag, value, max) in [
            ("--pose-noise", self.pose_noise_degrees, MAX_POSE_NOISE_DEGREES),
            ("--root-noise", self.root_noise_meters, MAX_ROOT_NOISE_METERS),
            ("--mask-noise", self.mask_noise_pixels, MAX_MASK_NOISE_PIXELS),
            ("--pose-noise-frames", self.pose_noise_frames, MAX_POSE_NOISE_FRAMES),
        ] {
            if !(value >= 0.0 && value <= max) {
                return Err(format!("{flag} must be in [0, {max}], got {value}"));
            }
        }
        Ok(())
    }
}

/// A tracker's errors frame after frame: per joint and axis, and per coordinate of the root
/// translation, a stationary Gaussian AR(1) process `n_t = a n_s + sqrt(1 - a^2) sigma e_t`
/// with `a = exp(-(t - s) / correlation_frames)` from the previous frame `s`, so that every
/// frame's error has the deviation asked for and the errors of frames `k` apart correlate by
/// `exp(-k / correlation_frames)`. With `correlation_frames = 0` the frames are independent.
pub struct TrackerNoise {
    sigma: f64,
    root_sigma: f64,
    correlation_frames: f64,
    previous: Option<(u32, Vec<Vec3>, Vec3)>,
}

impl TrackerNoise {
    /// `sigma` radians per rotation axis, `root_sigma` metres per root coordinate.
    pub fn new(sigma: f64, root_sigma: f64, correlation_frames: f64) -> TrackerNoise {
        TrackerNoise { sigma, root_sigma, correlation_frames, previous: None }
    }

    /// The errors of `frame` (after every frame before it, in increasing order):
    /// `(per-joint rotation, root shift)`.
    pub fn next(&mut self, frame: u32, joints: usize, rng: &mut impl Rng) -> (Vec<Vec3>, Vec3) {
        let mut gaussian = |s: f64| -> f32 {
            if s > 0.0 {
                rng.sample(rand_distr::Normal::new(0.0, s).expect("a positive deviation")) as f32
            } else {
                0.0
            }
        };
        let mut draw = |s: f64| Vec3::new(gaussian(s), gaussian(s), gaussian(s));
        let fresh_rotations: Vec<Vec3> = (0..joints).map(|_| draw(self.sigma)).collect();
        let fresh_shift = draw(self.root_sigma);
        let (rotations, shift) = match &self.previous {
            Some((previous, rotations, shift)) if self.correlation_frames > 0.0 && frame > *previous => {
                let a = (-((frame - previous) as f64) / self.correlation_frames).exp() as f32;
                let b = (1.0 - a * a).sqrt();
                let rotations = rotations.iter().zip(&fresh_rotations).map(|(&p, &e)| a * p + b * e).collect();
                (rotations, a * *shift + b * fresh_shift)
            }
            _ => (fresh_rotations, fresh_shift),
        };
        self.previous = Some((frame, rotations.clone(), shift));
        (rotations, shift)
    }
}

/// `pose` with the rotation `noise[j]` (axis-angle) composed on the right of every local
/// rotation and `shift` added to the root translation.
pub fn perturb_pose(pose: &Pose, noise: &[Vec3], shift: Vec3) -> Pose {
    let rotations = pose
        .rotations
        .iter()
        .zip(noise)
        .map(|(&r, &n)| quat_to_axis_angle(axis_angle_to_quat(r) * axis_angle_to_quat(n)))
        .collect();
    Pose { root_translation: pose.root_translation + shift, rotations }
}

/// `mask` (> 127 is foreground) dilated by `radius` pixels when positive, eroded when
/// negative: a pixel is foreground when its centre lies within `radius` of a foreground
/// pixel's (dilation), or farther than `-radius` from every background pixel's (erosion).
pub fn shift_mask(mask: &image::GrayImage, radius: f32) -> image::GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let foreground: Vec<bool> = mask.pixels().map(|p| p.0[0] > 127).collect();
    let inside: Vec<bool> = if radius >= 0.0 {
        distance_to(&foreground, w, h).iter().map(|&d| d <= radius).collect()
    } else {
        let background: Vec<bool> = foreground.iter().map(|f| !f).collect();
        distance_to(&background, w, h).iter().map(|&d| d > -radius).collect()
    };
    image::GrayImage::from_raw(mask.width(), mask.height(), inside.iter().map(|&f| if f { 255 } else { 0 }).collect())
        .expect("one byte per pixel")
}

/// Copies the capture `input` to `output` (absent or empty) with the training frames' poses
/// and, with mask noise, their masks perturbed by `options`; the canonical frame and the test
/// frames keep the truth. Returns what `perturbation.json` records.
pub fn perturb_capture(input: &Path, output: &Path, options: &PerturbOptions) -> anyhow::Result<Perturbation> {
    options.validate().map_err(|e| anyhow::anyhow!(e))?;
    let capture = Capture::open(input)?;
    anyhow::ensure!(
        options.mask_noise_pixels == 0.0 || capture.has_masks,
        "{}: --mask-noise perturbs masks/, which this capture does not have (it is colour keyed)",
        input.display()
    );
    anyhow::ensure!(
        !input.join(PERTURBATION_FILE).exists(),
        "{}: already perturbed; perturb the original capture instead ({})",
        input.display(),
        PERTURBATION_FILE
    );
    if output.exists() {
        let empty = std::fs::read_dir(output).map(|mut d| d.next().is_none()).unwrap_or(false);
        anyhow::ensure!(empty, "{}: already exists and is not empty; choose another --out", output.display());
    }
    copy_tree(input, output)?;
    let canonical = capture.subject.canonical_frame;
    let frames: Vec<u32> = capture.subject.train.iter().copied().filter(|&f| f != canonical).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut motion = capture.motion.clone();
    let sigma = options.pose_noise_degrees.to_radians();
    let joints = capture.skeleton.joints.len();
    let mut perturb_frames = |frames: &[u32], rng: &mut ChaCha8Rng| {
        let mut noise = TrackerNoise::new(sigma, options.root_noise_meters, options.pose_noise_frames);
        let mut ordered = frames.to_vec();
        ordered.sort_unstable();
        for frame in ordered {
            let (rotations, shift) = noise.next(frame, joints, rng);
            motion.insert(frame, perturb_pose(&capture.motion[&frame], &rotations, shift));
        }
    };
    perturb_frames(&frames, &mut rng);
    // From a generator of their own, so that the training frames' poses and the masks' radii
    // drawn after them stay as without `test_poses`.
    let mut test_rng = ChaCha8Rng::seed_from_u64(options.seed.wrapping_add(1));
    let test_frames: Vec<u32> = if options.test_poses { capture.subject.test.clone() } else { Vec::new() };
    perturb_frames(&test_frames, &mut test_rng);
    std::fs::create_dir_all(output.join("truth")).map_err(|e| CaptureError::io(&output.join("truth"), e))?;
    write_motion(&output.join(TRUE_MOTION_FILE), &capture.motion)?;
    write_motion(&output.join("motion.json"), &motion)?;
    let mut mask_radii = BTreeMap::new();
    if options.mask_noise_pixels > 0.0 {
        for (camera, info) in capture.cameras.iter().enumerate() {
            let mut radii = Vec::with_capacity(frames.len());
            for &frame in &frames {
                let radius = rng.random_range(-options.mask_noise_pixels..=options.mask_noise_pixels) as f32;
                let path = capture.mask_path(camera, frame);
                let mask = image::open(&path)
                    .map_err(|e| CaptureError::content(&path, format!("cannot read: {e}")))?
                    .into_luma8();
                let target = output.join(path.strip_prefix(input).expect("the capture's own file"));
                // Copies may be hard links to the source: replace the file, never write into it.
                std::fs::remove_file(&target).map_err(|e| CaptureError::io(&target, e))?;
                shift_mask(&mask, radius)
                    .save(&target)
                    .map_err(|e| CaptureError::content(&target, format!("cannot write PNG: {e}")))?;
                radii.push(radius);
            }
            mask_radii.insert(info.name.clone(), radii);
        }
    }
    let record = Perturbation {
        source: input.to_path_buf(),
        options: *options,
        frames,
        test_frames,
        true_motion: PathBuf::from(TRUE_MOTION_FILE),
        mask_radii,
    };
    write_json(&output.join(PERTURBATION_FILE), &record)?;
    // The result must satisfy the reader's contract like any capture.
    Capture::open(output)?;
    Ok(record)
}

/// The true poses of a perturbed capture, by frame.
pub type TrueMotion = BTreeMap<u32, Pose>;

/// A perturbed capture's record and true motion, or None for a capture that was not perturbed.
pub fn read_perturbation(capture: &Capture) -> Result<Option<(Perturbation, TrueMotion)>, CaptureError> {
    let file = capture.root.join(PERTURBATION_FILE);
    if !file.exists() {
        return Ok(None);
    }
    let record: Perturbation = read_json(&file)?;
    let truth = read_motion(&capture.root.join(&record.true_motion), &capture.skeleton)?;
    for &frame in record.frames.iter().chain(&record.test_frames) {
        if !truth.contains_key(&frame) {
            return Err(CaptureError::field(&file, "frames", "frames of the true motion", frame));
        }
    }
    Ok(Some((record, truth)))
}

/// Rotation error in radians between two local rotations (axis-angle).
pub fn rotation_error(a: Vec3, b: Vec3) -> f32 {
    let q: Quat = axis_angle_to_quat(a).inverse() * axis_angle_to_quat(b);
    quat_to_axis_angle(q).length()
}

/// Copies the files under `from` into `to`, hard-linked where the file system allows
/// (captures are large and the copies are never written into).
fn copy_tree(from: &Path, to: &Path) -> Result<(), CaptureError> {
    std::fs::create_dir_all(to).map_err(|e| CaptureError::io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| CaptureError::io(from, e))? {
        let entry = entry.map_err(|e| CaptureError::io(from, e))?;
        let (source, target) = (entry.path(), to.join(entry.file_name()));
        let kind = entry.file_type().map_err(|e| CaptureError::io(&source, e))?;
        if kind.is_dir() {
            copy_tree(&source, &target)?;
        } else if std::fs::hard_link(&source, &target).is_err() {
            std::fs::copy(&source, &target).map_err(|e| CaptureError::io(&source, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_noise_has_the_requested_deviation_per_axis() {
        let pose = Pose { root_translation: Vec3::ZERO, rotations: vec![Vec3::new(0.3, -0.2, 0.5); 2000] };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (noise, shift) = TrackerNoise::new(3f64.to_radians(), 0.01, 0.0).next(0, 2000, &mut rng);
        let perturbed = perturb_pose(&pose, &noise, shift);
        // The rotation of the noise alone: R(r)^-1 R(r') = R(noise).
        let errors: Vec<f32> =
            pose.rotations.iter().zip(&perturbed.rotations).map(|(&a, &b)| rotation_error(a, b)).collect();
        // The angle of a 3D Gaussian vector of deviation s has RMS s sqrt(3).
        let rms = (errors.iter().map(|e| e * e).sum::<f32>() / errors.len() as f32).sqrt();
        let expected = 3f32.to_radians() * 3f32.sqrt();
        assert!((rms - expected).abs() < 0.05 * expected, "rms {rms} vs {expected}");
        assert!(perturbed.root_translation.length() > 0.0 && perturbed.root_translation.length() < 0.1);
        let (none, no_shift) = TrackerNoise::new(0.0, 0.0, 0.0).next(0, 2000, &mut rng);
        let same = perturb_pose(&pose, &none, no_shift);
        assert!(same.rotations.iter().zip(&pose.rotations).all(|(a, b)| (*a - *b).length() < 1e-5));
    }

    #[test]
    fn correlated_noise_keeps_its_deviation_and_correlates_over_its_frames() {
        let (sigma, joints) = (2f64.to_radians(), 4000);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut noise = TrackerNoise::new(sigma, 0.01, 10.0);
        let frames: Vec<(Vec<Vec3>, Vec3)> = [0, 1, 2, 12].iter().map(|&f| noise.next(f, joints, &mut rng)).collect();
        let axes = |f: usize| frames[f].0.iter().flat_map(|v| v.to_array()).collect::<Vec<f32>>();
        let deviation = |x: &[f32]| (x.iter().map(|v| v * v).sum::<f32>() / x.len() as f32).sqrt();
        let correlation = |x: &[f32], y: &[f32]| {
            x.iter().zip(y).map(|(a, b)| a * b).sum::<f32>() / (deviation(x) * deviation(y) * x.len() as f32)
        };
        for f in 0..4 {
            let d = deviation(&axes(f));
            assert!((d - sigma as f32).abs() < 0.05 * sigma as f32, "frame {f}: deviation {d}");
        }
        // Frames k apart correlate by exp(-k / 10), across a gap in the frames too.
        for (a, b, k) in [(0, 1, 1.0f32), (2, 3, 10.0), (0, 3, 12.0)] {
            let measured = correlation(&axes(a), &axes(b));
            assert!((measured - (-k / 10.0).exp()).abs() < 0.03, "{k} frames apart: {measured}");
        }
        // Without correlation the frames are independent.
        let mut independent = TrackerNoise::new(sigma, 0.0, 0.0);
        let (a, b) = (independent.next(0, joints, &mut rng).0, independent.next(1, joints, &mut rng).0);
        let flat = |v: &[Vec3]| v.iter().flat_map(|v| v.to_array()).collect::<Vec<f32>>();
        assert!(correlation(&flat(&a), &flat(&b)).abs() < 0.05);
    }

    #[test]
    fn masks_grow_and_shrink_by_the_radius() {
        // A disc of radius 10 px.
        let mut mask = image::GrayImage::new(40, 40);
        for (x, y, p) in mask.enumerate_pixels_mut() {
            let (dx, dy) = (x as f32 + 0.5 - 20.0, y as f32 + 0.5 - 20.0);
            p.0[0] = if dx * dx + dy * dy <= 100.0 { 255 } else { 0 };
        }
        let area = |m: &image::GrayImage| m.pixels().filter(|p| p.0[0] > 127).count() as f32;
        let disc = |r: f32| std::f32::consts::PI * r * r;
        let ratio = |r: f32| area(&shift_mask(&mask, r)) / area(&mask);
        assert!((ratio(2.0) - disc(12.0) / disc(10.0)).abs() < 0.06, "{}", ratio(2.0));
        assert!((ratio(-2.0) - disc(8.0) / disc(10.0)).abs() < 0.06, "{}", ratio(-2.0));
        assert_eq!(shift_mask(&mask, 0.0), mask);
    }

    #[test]
    fn implausible_noise_is_refused_with_its_flag() {
        let options = PerturbOptions {
            pose_noise_degrees: 90.0,
            root_noise_meters: 0.0,
            mask_noise_pixels: 0.0,
            pose_noise_frames: 0.0,
            seed: 1,
            test_poses: false,
        };
        assert!(options.validate().unwrap_err().contains("--pose-noise"));
        let options = PerturbOptions { pose_noise_degrees: 1.0, root_noise_meters: -1.0, ..options };
        assert!(options.validate().unwrap_err().contains("--root-noise"));
        let options = PerturbOptions { root_noise_meters: 0.01, mask_noise_pixels: f64::NAN, ..options };
        assert!(options.validate().unwrap_err().contains("--mask-noise"));
        let options = PerturbOptions { mask_noise_pixels: 1.0, pose_noise_frames: -2.0, ..options };
        assert!(options.validate().unwrap_err().contains("--pose-noise-frames"));
    }
}
