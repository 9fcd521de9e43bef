//! What each iteration of a stage draws: its frames and views, and the generator that draws
//! the rendering loss's pixels next, all from the run's seed, the stage and the iteration.

use rand_chacha::ChaCha8Rng;
use vinecs::Camera;

use crate::config::{AlbedoFrames, TrainConfig};
use crate::data::FramePose;
use crate::sampling::{distinct, iteration_rng};
use crate::stage::Stage;

/// The frames and cameras iterations draw from.
pub struct BatchSampler<'a> {
    config: &'a TrainConfig,
    /// The frames the stages learn from (the training frames, or the test frames in test-time
    /// fitting).
    pub frames: Vec<FramePose>,
    /// The canonical frame (for [`AlbedoFrames::Canonical`]).
    pub canonical: FramePose,
    /// The cameras the run sees its frames in, with their indices in the capture.
    pub cameras: Vec<(usize, Camera)>,
}

/// What one iteration draws before its pixels.
pub struct IterationDraws<'t> {
    /// Draws the rendering loss's pixels next.
    pub rng: ChaCha8Rng,
    pub frames: Vec<&'t FramePose>,
    /// Indices into [`BatchSampler::cameras`].
    pub views: Vec<usize>,
}

impl<'a> BatchSampler<'a> {
    pub fn new(
        config: &'a TrainConfig,
        frames: Vec<FramePose>,
        canonical: FramePose,
        cameras: Vec<(usize, Camera)>,
    ) -> BatchSampler<'a> {
        BatchSampler { config, frames, canonical, cameras }
    }

    /// The frames `stage` sees in one iteration: `frames_per_iteration` frames drawn from
    /// `rng`, or the canonical frame alone in the albedo stage with
    /// `albedo_frames = "canonical"`.
    pub fn iteration_frames(&self, stage: Stage, rng: &mut impl rand::Rng) -> Vec<&FramePose> {
        let count = match stage.fits_poses_alone() {
            true => self.config.pose_refinement.fit_frames_per_iteration,
            false => self.config.frames_per_iteration,
        };
        let drawn: Vec<&FramePose> =
            distinct(rng, self.frames.len(), count).into_iter().map(|i| &self.frames[i]).collect();
        // Training frames are drawn anyway, so that the views and pixels drawn next are those
        // `albedo_frames = "training"` would draw.
        if stage == Stage::Albedo && self.config.albedo_frames == AlbedoFrames::Canonical {
            return vec![&self.canonical];
        }
        drawn
    }

    /// What iteration `iteration` of `stage` draws: its frames and views (indices into
    /// `cameras`), and the generator that draws its pixels next.
    pub fn draws(&self, stage: Stage, iteration: usize) -> IterationDraws<'_> {
        let mut rng = iteration_rng(self.config.seed, stage.index(), iteration);
        let frames = self.iteration_frames(stage, &mut rng);
        let views = distinct(&mut rng, self.cameras.len(), self.config.views_per_iteration);
        IterationDraws { rng, frames, views }
    }
}
