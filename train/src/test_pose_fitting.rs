//! Test-time pose fitting (`eval --fit-test-poses`): with a trained run frozen, a correction of
//! every test frame's pose is fitted to that frame's images, as GART and InstantAvatar fit their
//! test poses before they score. Useful when the test poses come from the same tracker as the
//! training poses: the surface is then judged by what the skinning can do, not by the tracker.
//!
//! The fit is the `poses` stage of pose refinement (`crate::pose_refinement`) on the test frames:
//! the silhouettes, the prior towards the given pose and the smoothness of the corrected motion,
//! with `[pose_refinement]` of the run's configuration, and either the run's own skinning or
//! the initial weights ([`PosesSkinning`]), so that each method is scored with poses fitted to
//! its own skinning.

use std::collections::BTreeMap;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use vinecs::Pose;
use vinecs_datasets::Capture;

use crate::batch_losses::PosesSkinning;
use crate::config::LossTerm;
use crate::optimizer::new_optimizer;
use crate::run_dir::RunDir;
use crate::stage::Stage;
use crate::trainer::{StepOutcome, warn_skipped};

/// The views of test frames kept in memory at once.
const CACHE_BYTES: usize = 1 << 30;

/// The test frames' poses of `capture` fitted to their images with `run`'s skinning frozen
/// (`PosesSkinning::Model`) or with its initial weights (`PosesSkinning::Initial`), by frame.
/// The run's training cameras see the frames; the canonical frame keeps its pose.
pub fn fit_test_poses(
    run: &RunDir,
    capture: &Capture,
    skinning: PosesSkinning,
    progress: bool,
) -> anyhow::Result<BTreeMap<u32, Pose>> {
    let frames = capture.subject.test.clone();
    anyhow::ensure!(!frames.is_empty(), "{}: the test split is empty", capture.root.join("subject.json").display());
    crate::run::with_run_trainer(run, capture, CACHE_BYTES, |trainer, model| {
        let cameras: Vec<usize> = trainer.sampler().cameras.iter().map(|(c, _)| *c).collect();
        trainer.views().survey(&frames, &cameras)?;
        let device = trainer.device().clone();
        let trainer = trainer.with_frames(capture, &frames, skinning);
        let mut model = model.with_pose_corrections(frames.len(), &device);
        let mut optimizer = new_optimizer();
        let config = trainer.config();

        let iterations = config.pose_refinement.fit.iterations;
        let bar = if progress { ProgressBar::new(iterations as u64) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template("{prefix:>18} [{bar:30}] {pos}/{len} ETA {eta} {msg}")?.progress_chars("=> "),
        );
        bar.set_prefix(match skinning {
            PosesSkinning::Model => "test poses (run)",
            PosesSkinning::Initial => "test poses (init)",
        });
        let started = Instant::now();
        let mut last = None;
        let mut skipped = 0;
        for iteration in 0..iterations {
            let (record, outcome) = trainer.step(&mut model, &mut optimizer, Stage::Poses, iteration)?;
            if outcome == StepOutcome::Skipped {
                skipped += 1;
                warn_skipped(Stage::Poses, iteration, skipped);
            }
            bar.set_message(format!(
                "sil {:.2e} correction {:.2} deg",
                record.term(LossTerm::Silhouette),
                record.pose_correction
            ));
            bar.inc(1);
            last = Some(record);
        }
        bar.finish_and_clear();
        if let Some(record) = last {
            tracing::info!(
                "fitted the {} test frames' poses in {iterations} iterations ({:.1} s): silhouette {:.3e}, mean correction {:.2} deg",
                frames.len(),
                started.elapsed().as_secs_f32(),
                record.term(LossTerm::Silhouette),
                record.pose_correction
            );
        }
        let corrections = model.pose_corrections.as_ref().expect("the model was given corrections");
        let (rotations, shifts) = corrections.to_host()?;
        Ok(crate::pose_refinement::refined_poses(capture, &frames, &rotations, &shifts))
    })
}
