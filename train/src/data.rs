//! What training reads from a capture: the pose of every training frame as skinning
//! transforms and SkinNet input, and per (frame, camera) the silhouette target and image,
//! loaded on first use and kept in memory up to a budget.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use glam::Affine3A;
use vinecs::skeleton::Pose;
use vinecs_datasets::{Capture, CaptureError};
use vinecs_models::burn::tensor::{Device, Tensor, TensorData};
use vinecs_models::ops::SilhouetteTarget;

/// Per frame: `G(theta) G(theta_c)^-1` as `[J, 3, 4]` row-major and the normalised pose, and
/// the inputs of the corrected kinematics (`vinecs_models::kinematics::local_frames`).
#[derive(Clone, Debug)]
pub struct FramePose {
    pub frame: u32,
    pub transforms: Vec<f32>,
    pub affines: Vec<Affine3A>,
    pub normalized: Vec<f32>,
    /// Row of the frame's pose corrections (`crate::pose_refinement`): its index among the
    /// training frames; `None` for the canonical frame, which is never corrected.
    pub slot: Option<usize>,
    /// `R(rest) R(pose)` of every joint, row-major `[J, 3, 3]`.
    pub local_rotations: Vec<f32>,
    /// Local translation of every joint `[J, 3]`.
    pub local_translations: Vec<f32>,
    /// The motion at the frame (`vinecs::Skeleton::motion_features`), the motion offsets'
    /// input: from the capture's poses of this frame and the two before it.
    pub motion: Vec<f32>,
}

pub use vinecs_models::kinematics::affine_rows;

/// The network inputs of a batch of frames: skinning transforms `[B, J, 3, 4]` and normalised
/// poses `[B, 3J]`.
pub fn pose_tensors(frames: &[&FramePose], joints: usize, device: &Device) -> (Tensor<4>, Tensor<2>) {
    let transforms: Vec<f32> = frames.iter().flat_map(|f| f.transforms.iter().copied()).collect();
    (
        Tensor::from_data(TensorData::new(transforms, [frames.len(), joints, 3, 4]), device),
        normalized_poses(frames, joints, device),
    )
}

/// The normalised poses `[B, 3J]` of a batch of frames (SkinNet's pose input).
pub fn normalized_poses(frames: &[&FramePose], joints: usize, device: &Device) -> Tensor<2> {
    let normalized: Vec<f32> = frames.iter().flat_map(|f| f.normalized.iter().copied()).collect();
    Tensor::from_data(TensorData::new(normalized, [frames.len(), 3 * joints]), device)
}

/// The motion offsets' inputs `[B, 6J + 8]` of a batch of frames.
pub fn motion_tensor(frames: &[&FramePose], device: &Device) -> Tensor<2> {
    let motion: Vec<f32> = frames.iter().flat_map(|f| f.motion.iter().copied()).collect();
    let width = motion.len() / frames.len().max(1);
    Tensor::from_data(TensorData::new(motion, [frames.len(), width]), device)
}

/// The clip's `index`-th pose and the two before it in `clip`, its first poses repeating the
/// first (the window of [`frame_pose_in_motion`]).
pub fn clip_window<'a>(clip: &[&'a Pose], index: usize) -> [&'a Pose; 3] {
    vinecs_kinematics::clip_window(clip, index).map(|p| *p)
}

/// The poses of `frame` and the two frames before it, as the capture's motion holds them
/// (`pose` for `frame` itself, which may be a corrected or fitted one). A split is a clip of its
/// own: a frame before it that lies in the other split (where a capture's test motion starts
/// anew, as every generated and imported capture's does) or before the motion's first is not
/// its past, and the window repeats the earliest frame it holds, as a clip's first frames do.
/// Frames in no split (a motion's context between the splits) are past like any other.
pub fn motion_window<'a>(capture: &'a Capture, frame: u32, pose: &'a Pose) -> [&'a Pose; 3] {
    let splits = &capture.subject;
    let split_of = |f: u32| (splits.train.contains(&f), splits.test.contains(&f));
    let own = split_of(frame);
    let past = |f: u32| split_of(f) == own || split_of(f) == (false, false);
    let earlier = |back: u32| frame.checked_sub(back).filter(|&f| past(f)).and_then(|f| capture.pose(f));
    let Some(previous) = earlier(1) else { return [pose, pose, pose] };
    [pose, previous, earlier(2).unwrap_or(previous)]
}

/// `frame` of the capture in `pose`, its motion from the capture's poses before it.
pub fn frame_pose(capture: &Capture, frame: u32, pose: &Pose) -> FramePose {
    frame_pose_in_motion(capture, frame, motion_window(capture, frame, pose))
}

/// `frame` in the pose `window[0]` of a motion whose two frames before it are `window[1]` and
/// `window[2]` (a clip's own, not the capture's).
pub fn frame_pose_in_motion(capture: &Capture, frame: u32, window: [&Pose; 3]) -> FramePose {
    let pose = window[0];
    let motion = capture.skeleton.motion_features(window, capture.subject.up);
    let affines = capture.skeleton.skinning_transforms(capture.canonical_pose(), pose);
    let (local_rotations, local_translations) = vinecs_models::kinematics::local_frames(&capture.skeleton, pose);
    FramePose {
        frame,
        transforms: affines.iter().flat_map(affine_rows).collect(),
        affines,
        normalized: capture.skeleton.normalized_pose(pose, capture.subject.up),
        slot: None,
        local_rotations,
        local_translations,
        motion,
    }
}

/// The poses of the training `frames` (which the capture reader has checked exist), each in
/// the slot of its index, the canonical frame's left without.
pub fn frame_poses(capture: &Capture, frames: &[u32]) -> Vec<FramePose> {
    frames
        .iter()
        .enumerate()
        .map(|(slot, &f)| FramePose {
            slot: (f != capture.subject.canonical_frame).then_some(slot),
            ..frame_pose(capture, f, capture.pose(f).expect("the capture reader checks every split frame has a pose"))
        })
        .collect()
}

/// One camera's data at one frame.
#[derive(Debug)]
pub struct ViewData {
    pub target: Arc<SilhouetteTarget>,
    /// sRGB in `[0, 1]`, `[H, W, 3]` row-major.
    pub rgb: Vec<f32>,
}

/// What a view's silhouette covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Silhouette {
    Empty,
    Partial,
    Full,
}

impl ViewData {
    pub fn is_foreground(&self, pixel: usize) -> bool {
        self.target.signed[pixel] < 0.0
    }

    pub fn silhouette(&self) -> Silhouette {
        let foreground = self.target.signed.iter().filter(|&&d| d < 0.0).count();
        match foreground {
            0 => Silhouette::Empty,
            n if n == self.target.signed.len() => Silhouette::Full,
            _ => Silhouette::Partial,
        }
    }

    fn bytes(&self) -> usize {
        (self.target.signed.len() + self.rgb.len() + 2 * self.target.edge_points.len()) * 4
    }
}

type ViewMap = HashMap<(u32, usize), Arc<ViewData>>;

/// Lazily loaded views, cached while their total size stays under `budget` bytes.
pub struct ViewCache<'a> {
    capture: &'a Capture,
    budget: usize,
    /// The cached views by (frame, camera) and their total size in bytes.
    cached: Mutex<(ViewMap, usize)>,
    /// Views already reported as having an empty mask.
    empty: Mutex<std::collections::HashSet<(u32, usize)>>,
}

impl<'a> ViewCache<'a> {
    pub fn new(capture: &'a Capture, budget: usize) -> ViewCache<'a> {
        ViewCache { capture, budget, cached: Mutex::new((HashMap::new(), 0)), empty: Mutex::new(Default::default()) }
    }

    /// Loads every view of `frames` x `cameras` once before training, so that an unreadable
    /// image or mask is refused before the run folder is written, and says what the
    /// silhouettes hold: views without a foreground pixel (an error when no view has one: then
    /// nothing can be learned) and views without a background pixel (an inverted mask?).
    pub fn survey(&self, frames: &[u32], cameras: &[usize]) -> anyhow::Result<()> {
        use rayon::prelude::*;
        let started = std::time::Instant::now();
        let views: Vec<(u32, usize)> = frames.iter().flat_map(|&f| cameras.iter().map(move |&c| (f, c))).collect();
        let kinds: Vec<Silhouette> = views
            .par_iter()
            .map(|&(frame, camera)| {
                // Reported here, in one line, rather than once per view by `get`.
                self.empty.lock().unwrap().insert((frame, camera));
                self.get(frame, camera).map(|view| view.silhouette())
            })
            .collect::<Result<_, _>>()?;
        let of_kind = |kind: Silhouette| -> Vec<(u32, usize)> {
            views.iter().zip(&kinds).filter(|(_, k)| **k == kind).map(|(v, _)| *v).collect()
        };
        let (empty, full) = (of_kind(Silhouette::Empty), of_kind(Silhouette::Full));
        tracing::info!("read the {} views in {:.1} s", views.len(), started.elapsed().as_secs_f32());
        let first = |list: &[(u32, usize)]| self.silhouette_source(list[0].1, list[0].0).display().to_string();
        anyhow::ensure!(
            empty.is_empty() || empty.len() < views.len(),
            "{}: none of the {} views ({} frames x {} cameras) has a foreground pixel (first: {}); nothing can be learned from these silhouettes",
            if self.capture.has_masks { "masks" } else { "colour keying" },
            views.len(),
            frames.len(),
            cameras.len(),
            first(&empty)
        );
        if !empty.is_empty() {
            tracing::warn!(
                "{} of {} views have no foreground pixel (first: {}); their silhouettes pull the model away and they teach no colour",
                empty.len(),
                views.len(),
                first(&empty)
            );
        }
        if !full.is_empty() {
            tracing::warn!(
                "{} of {} views have no background pixel (first: {}); is the mask inverted (foreground is > 127), or the subject filling the image?",
                full.len(),
                views.len(),
                first(&full)
            );
        }
        Ok(())
    }

    fn silhouette_source(&self, camera: usize, frame: u32) -> std::path::PathBuf {
        if self.capture.has_masks {
            self.capture.mask_path(camera, frame)
        } else {
            self.capture.image_path(camera, frame)
        }
    }

    pub fn get(&self, frame: u32, camera: usize) -> Result<Arc<ViewData>, CaptureError> {
        if let Some(view) = self.cached.lock().unwrap().0.get(&(frame, camera)) {
            return Ok(view.clone());
        }
        let distances = self.capture.distances(camera, frame)?;
        let image = self.capture.image(camera, frame)?;
        let view = Arc::new(ViewData {
            target: Arc::new(SilhouetteTarget::new(&distances)),
            rgb: image.into_raw().into_iter().map(|c| c as f32 / 255.0).collect(),
        });
        if view.silhouette() == Silhouette::Empty && self.empty.lock().unwrap().insert((frame, camera)) {
            tracing::warn!(
                "{}: no foreground pixel (frame {frame}, camera {}); its silhouette pulls the model away and it teaches no colour",
                self.silhouette_source(camera, frame).display(),
                self.capture.cameras[camera].name
            );
        }
        let mut cached = self.cached.lock().unwrap();
        if cached.1 + view.bytes() <= self.budget {
            cached.1 += view.bytes();
            cached.0.insert((frame, camera), view.clone());
        }
        Ok(view)
    }
}
