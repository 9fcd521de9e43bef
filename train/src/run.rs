//! A whole training run: the run directory, character preparation, the four stages with
//! progress bars and checkpoints, and the final records.

use anyhow::Context;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use vinecs_datasets::error::{read_json, write_atomically, write_json};
use vinecs_datasets::{Capture, KeyOptions};
use vinecs_models::ComputeDevice;
use vinecs_models::burn::optim::ModuleOptimizer;
use vinecs_reconstruct::ReconstructOptions;

use crate::character::{TrainingCharacter, check_character_frame, open_as_prepared};
use crate::checkpoint::{self, CheckpointState};
use crate::config::{Supervision, TrainConfig};
use crate::data::ViewCache;
use crate::loss_log::{LossRecord, losses_csv};
use crate::model::{
    CharacterModel, ModelSpec, POSE_CORRECTIONS_FILE, TEMPLATE_OFFSETS_FILE, Variant, skinning_support,
};
use crate::optimizer::new_optimizer;
use crate::pose_refinement;
use crate::prepare::{PrepareOptions, prepare, settle_canonical_frame};
use crate::run_dir::{
    RunDir, RunInfo, StageSummary, TrainSummary, capture_fingerprint, check_same_capture, relative_path,
};
use crate::scans::Scans;
use crate::stage::{SCHEDULE, Stage};
use crate::still_joints::joint_groups;
use crate::template_refinement::{self, RefinementReport};
use crate::trainer::{StepOutcome, Trainer, warn_skipped};

pub struct TrainOptions {
    pub data: PathBuf,
    pub out: PathBuf,
    pub config: TrainConfig,
    /// The configuration came from a file the user named (checked against a resumed run's).
    pub config_given: bool,
    pub resume: bool,
    pub variant: Variant,
    /// Train on this many cameras, evenly spread over the capture's.
    pub views: Option<usize>,
    pub device: ComputeDevice,
    /// How masks are keyed where the capture has no `masks/`: the defaults when None (a
    /// resumed run: as the run's character was prepared, which a given value must equal).
    pub key: Option<KeyOptions>,
    pub progress: bool,
    /// Memory for cached views (silhouette targets and images), bytes.
    pub cache_bytes: usize,
    /// Initial weights on the capture template's vertices instead of bone heat.
    pub initial_weights: Option<PathBuf>,
    /// For a capture without a template, the frame to reconstruct it from
    /// ([`settle_canonical_frame`]).
    pub reconstruct_frame: Option<u32>,
}

impl TrainOptions {
    /// A new run of the full method from `data` into `out` with `config` (given by the
    /// caller, so a resumed run must match it), on ndarray, bone-heat initial weights, no
    /// progress bars and a 1 GiB view cache: the defaults of library callers and tests.
    pub fn new(data: &Path, out: &Path, config: TrainConfig) -> TrainOptions {
        TrainOptions {
            data: data.to_path_buf(),
            out: out.to_path_buf(),
            config,
            config_given: true,
            resume: false,
            variant: Variant::Full,
            views: None,
            device: ComputeDevice::default_compiled(),
            key: None,
            progress: false,
            cache_bytes: 1 << 30,
            initial_weights: None,
            reconstruct_frame: None,
        }
    }
}

/// `count` of `total` camera indices, evenly spread.
pub fn spread_cameras(total: usize, count: usize) -> Vec<usize> {
    let count = count.clamp(1, total);
    (0..count).map(|i| i * total / count).collect()
}

fn is_empty_dir(path: &Path) -> bool {
    std::fs::read_dir(path).map(|mut d| d.next().is_none()).unwrap_or(true)
}

/// Trains (or, with `options.resume`, continues) a run: the run folder, the prepared
/// character, the four stages with checkpoints, and the final networks and records.
pub fn run_training(options: &TrainOptions) -> anyhow::Result<TrainSummary> {
    // `TrainConfig::read` checks a file's configuration; library callers build theirs.
    options.config.validate().map_err(|e| anyhow::anyhow!("configuration: {e}"))?;
    let capture = Capture::open(&options.data)?;
    let run = RunDir::new(&options.out);
    if options.resume {
        let capture = match run.character().summary().exists() {
            true => open_as_prepared(capture, &run.character())?,
            false => capture.with_key_options(options.key.unwrap_or_default()),
        };
        check_resumed_keying(options, &capture)?;
        let views = ViewCache::new(&capture, options.cache_bytes);
        let (config, info) = reopen_run(options, &run, &capture)?;
        if run.is_complete() {
            tracing::info!("{}: training is already complete", run.root.display());
            return Ok(read_json(&run.summary())?);
        }
        return train_run(options, &run, &capture, &views, config, info, None);
    }
    let prepare_options = prepare_options(options);
    let capture = settle_canonical_frame(capture.with_key_options(options.key.unwrap_or_default()), &prepare_options)?;
    let views = ViewCache::new(&capture, options.cache_bytes);
    let existed = run.root.exists();
    let (config, info, scans) = start_run(options, &prepare_options, &run, &capture, &views)?;
    let result = train_run(options, &run, &capture, &views, config, info, scans);
    if result.is_err() {
        discard_unresumable(&run, existed);
    }
    result
}

/// A resumed run keys its masks as its character was prepared: a `--key-tolerance` given
/// again must say the same.
pub fn check_resumed_keying(options: &TrainOptions, capture: &Capture) -> anyhow::Result<()> {
    match options.key {
        Some(key) if !capture.has_masks && key != *capture.key_options() => anyhow::bail!(
            "--key-tolerance {}: the run's masks were keyed with tolerance {} (clean radius {}); resume without the flag or with that value",
            key.tolerance,
            capture.key_options().tolerance,
            capture.key_options().clean_radius
        ),
        _ => Ok(()),
    }
}

/// After a failure: a run folder without a checkpoint has nothing to resume from, so it is put
/// back as it was before (absent, or empty), and a retry is not refused as an existing run.
/// A folder with a checkpoint is kept for `--resume`.
fn discard_unresumable(run: &RunDir, existed: bool) {
    if checkpoint::latest(run).is_some() {
        return;
    }
    let removed = std::fs::remove_dir_all(&run.root).and_then(|()| match existed {
        true => std::fs::create_dir(&run.root),
        false => Ok(()),
    });
    match removed {
        Ok(()) => tracing::info!("{}: removed the run folder, which had no checkpoint yet", run.root.display()),
        Err(e) => tracing::warn!("{}: cannot remove the failed run's folder: {e}", run.root.display()),
    }
}

/// Logs the joints outside the learned skinning's support.
fn log_excluded(skeleton: &vinecs::Skeleton, support: &[bool]) {
    let excluded: Vec<&str> =
        skeleton.joints.iter().zip(support).filter(|(_, s)| !**s).map(|(joint, _)| joint.name.as_str()).collect();
    if !excluded.is_empty() {
        tracing::info!(
            "skinning over {} of {} joints: the other {} lie inside one-axis chains or at their parent's place ({}{})",
            skeleton.len() - excluded.len(),
            skeleton.len(),
            excluded.len(),
            excluded.iter().take(6).copied().collect::<Vec<_>>().join(", "),
            if excluded.len() > 6 { ", ..." } else { "" }
        );
    }
}

/// [`joint_groups`] of the training frames' poses, logged when any joint is still.
fn still_joint_groups(config: &TrainConfig, capture: &Capture) -> Vec<usize> {
    // The reader guarantees a pose for every frame of the splits.
    let Some(canonical) = capture.pose(capture.subject.canonical_frame) else {
        return (0..capture.skeleton.len()).collect();
    };
    let poses: Vec<vinecs::Pose> = capture.subject.train.iter().filter_map(|&f| capture.pose(f).cloned()).collect();
    let groups = joint_groups(&capture.skeleton, canonical, &poses, config.still_joint_degrees);
    let count = groups.iter().max().map_or(0, |g| g + 1);
    if count < groups.len() {
        tracing::info!(
            "{} joints turn less than {} degrees against their parents over the training frames: they keep their \
             parents' share of the initial weights ({count} joint groups learn)",
            groups.len() - count,
            config.still_joint_degrees
        );
    }
    groups
}

/// The stages of a run whose folder is written, from its last checkpoint when resumed.
fn train_run(
    options: &TrainOptions,
    run: &RunDir,
    capture: &Capture,
    views: &ViewCache,
    config: TrainConfig,
    info: RunInfo,
    scans: Option<Scans>,
) -> anyhow::Result<TrainSummary> {
    let j = capture.skeleton.len();
    let character = read_character(run, capture)?;
    let cameras = training_cameras(&info, capture)?;

    let device = options.device.burn_device()?.autodiff();
    device.seed(config.seed);
    let mut spec = ModelSpec::new(&config, options.variant, &character.template, j);
    if config.skinning_joints_only {
        spec.skin_net.support = skinning_support(&capture.skeleton, &character.weights);
        log_excluded(&capture.skeleton, &spec.skin_net.support);
    }
    if config.still_joint_degrees > 0.0 {
        spec.skin_net.joint_groups = still_joint_groups(&config, capture);
    }
    if config.motion_offsets.enabled && Stage::Offsets.runs_for(options.variant, config.supervision) {
        let frames = crate::data::frame_poses(capture, &capture.subject.train);
        spec = spec.with_motion_offsets(&config, &character.template, &frames);
        tracing::info!("the run learns motion offsets after the skinning (motion_offsets)");
    }
    write_json(&run.model(), &spec)?;
    let scans = match (config.supervision, scans) {
        (Supervision::Scans, Some(scans)) => Some(scans),
        (Supervision::Scans, None) => Some(Scans::load(capture, &capture.subject.train)?),
        (Supervision::Images, _) => None,
    };
    if let Some(scans) = &scans {
        tracing::info!("scan supervision: {} training scans", scans.len());
    }
    let encoding = &spec.skin_net.encoding;
    let mut trainer =
        Trainer::new(&config, device.clone(), character, capture, cameras, views, encoding).with_scans(scans);

    let mut model = CharacterModel::new(spec.clone(), &trainer.character().points, &device);
    let restore_from = if options.resume { checkpoint::latest(run) } else { None };
    // A checkpoint holds the offsets only until they are baked (after stage 1).
    let learns_offsets = match &restore_from {
        Some(dir) => dir.join(TEMPLATE_OFFSETS_FILE).exists(),
        None => template_refinement::refines(&config, capture),
    };
    if learns_offsets {
        tracing::info!("stage 1 also refines the template (template_refinement)");
        model = model.with_template_offsets(&device);
    }
    let refines_poses = match &restore_from {
        Some(dir) => dir.join(POSE_CORRECTIONS_FILE).exists(),
        None => config.pose_refinement.enabled && Stage::Poses.runs_for(options.variant, config.supervision),
    };
    if refines_poses {
        tracing::info!("refining the poses of the {} training frames (pose_refinement)", capture.subject.train.len());
        model = model.with_pose_corrections(capture.subject.train.len(), &device);
    }
    let mut progress = Progress {
        model,
        optimizer: new_optimizer(),
        state: CheckpointState::start(if refines_poses { Stage::Poses } else { Stage::Skinning }),
        losses: Vec::new(),
    };
    let resumed = restore_from.is_some();
    if let Some(dir) = restore_from {
        let restored = checkpoint::load(&dir, progress.model, progress.optimizer)?;
        progress = Progress {
            model: restored.model,
            optimizer: restored.optimizer,
            state: restored.state,
            losses: restored.losses,
        };
        tracing::info!("resuming at stage {} iteration {}", progress.state.stage.name(), progress.state.next_iteration);
    }

    if progress.state.stage == Stage::Poses {
        train_stage(&trainer, run, options, Stage::Poses, &mut progress)?;
    }
    if progress.state.stage == Stage::Skinning || progress.state.stage == Stage::Poses {
        train_stage(&trainer, run, options, Stage::Skinning, &mut progress)?;
    }
    if let Some(offsets) = progress.model.template_offsets.take() {
        let report = template_refinement::bake(&run.character(), &offsets)?;
        tracing::info!(
            "the template offsets moved the template's vertices by {:.2} mm on average, {:.2} mm at most; baked into {}",
            report.mean_offset * 1e3,
            report.max_offset * 1e3,
            run.character().template().display()
        );
        // Stage 1 is complete; its optimiser state (the offsets' included) is not needed.
        progress.optimizer = new_optimizer();
        checkpoint::save(run, &progress.model, &progress.optimizer, &progress.state, &progress.losses)?;
        trainer.replace_character(read_character(run, capture)?, encoding);
    }
    for stage in SCHEDULE.into_iter().skip(progress.state.stage.position().max(Stage::Refit.position())) {
        train_stage(&trainer, run, options, stage, &mut progress)?;
    }
    finish_run(run, options, capture, &config, progress, resumed)
}

/// What training has reached: the networks, their optimiser, where in the schedule, and
/// every iteration's losses so far.
struct Progress {
    model: CharacterModel,
    optimizer: ModuleOptimizer,
    state: CheckpointState,
    losses: Vec<LossRecord>,
}

/// A run to resume: its own configuration and run record, checked against the capture and
/// the options.
fn reopen_run(options: &TrainOptions, run: &RunDir, capture: &Capture) -> anyhow::Result<(TrainConfig, RunInfo)> {
    anyhow::ensure!(
        run.config().exists(),
        "{}: no run to resume here (config.toml missing); start one without --resume",
        run.root.display()
    );
    let config = TrainConfig::read_resolved(&run.config())?;
    if options.config_given && config != options.config {
        anyhow::bail!(
            "{}: the run was started with another configuration; resume without --config, or start a new run",
            run.config().display()
        );
    }
    let info: RunInfo = read_json(&run.info())?;
    check_same_capture(&info, &run.info(), capture)?;
    anyhow::ensure!(
        info.variant == options.variant,
        "{}: the run trains variant `{}`, not `{}`",
        run.info().display(),
        info.variant.name(),
        options.variant.name()
    );
    Ok((config, info))
}

/// A new run: everything that can be refused is checked (every training view read once, or
/// the scans loaded), and the character prepared, before the run folder gets its first file, so a
/// refused run leaves nothing that blocks a retry.
fn start_run(
    options: &TrainOptions,
    prepare_options: &PrepareOptions,
    run: &RunDir,
    capture: &Capture,
    views: &ViewCache,
) -> anyhow::Result<(TrainConfig, RunInfo, Option<Scans>)> {
    if run.root.exists() && !is_empty_dir(&run.root) {
        anyhow::bail!(
            "{}: already exists and is not empty; continue it with --resume, or choose another --out",
            run.root.display()
        );
    }
    let cameras = match options.views {
        Some(k) => {
            anyhow::ensure!(
                k >= 1 && k <= capture.cameras.len(),
                "--views {k}: the capture has {} cameras",
                capture.cameras.len()
            );
            spread_cameras(capture.cameras.len(), k)
        }
        None => (0..capture.cameras.len()).collect(),
    };
    check_training_cameras(capture, &cameras)?;
    // Scan supervision reads no image; image supervision reads the training frames' views and
    // the canonical frame's (the albedo stage's).
    let scans = match options.config.supervision {
        Supervision::Scans => Some(Scans::load(capture, &capture.subject.train)?),
        Supervision::Images => {
            let mut surveyed = capture.subject.train.clone();
            if !surveyed.contains(&capture.subject.canonical_frame) {
                surveyed.push(capture.subject.canonical_frame);
            }
            views.survey(&surveyed, &cameras)?;
            None
        }
    };
    // Absolute, so that `eval --run` from any folder finds the capture, and relative to the
    // run, so that the two moved together still do.
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let capture_path = absolute(&capture.root);
    let info = RunInfo {
        capture_from_run: relative_path(&absolute(&run.root), &capture_path),
        capture: capture_path,
        subject: capture.subject.name.clone(),
        device: options.device.to_string(),
        variant: options.variant,
        cameras,
        capture_fingerprint: capture_fingerprint(capture),
    };
    tracing::info!("preparing the character ({} vertices)", options.config.vertices);
    let prepared = prepare(capture, prepare_options)?;
    std::fs::create_dir_all(&run.root).with_context(|| format!("{}: cannot create", run.root.display()))?;
    prepared.write(&run.character(), capture, prepare_options)?;
    write_atomically(&run.config(), options.config.to_toml().as_bytes())?;
    write_json(&run.info(), &info)?;
    Ok((options.config.clone(), info, scans))
}

/// How a new run prepares its character.
fn prepare_options(options: &TrainOptions) -> PrepareOptions {
    let defaults = PrepareOptions::default();
    PrepareOptions {
        vertices: options.config.vertices,
        initial_weights: options.initial_weights.clone(),
        reconstruct: ReconstructOptions { frame: options.reconstruct_frame, ..defaults.reconstruct.clone() },
        ..defaults
    }
}

/// `f` run with a trainer of `run`'s finished training on `capture` (its configuration,
/// character and training cameras; views read as needed, `cache_bytes` of them kept, their
/// masks keyed as `capture` keys them) and its trained
/// networks, on the default compiled device with autodiff, seeded as the run was.
pub fn with_run_trainer<R>(
    run: &RunDir,
    capture: &Capture,
    cache_bytes: usize,
    f: impl FnOnce(Trainer<'_>, CharacterModel) -> anyhow::Result<R>,
) -> anyhow::Result<R> {
    let config = TrainConfig::read_resolved(&run.config())?;
    let info: RunInfo = read_json(&run.info())?;
    let character = read_character(run, capture)?;
    let cameras = training_cameras(&info, capture)?;
    let spec = ModelSpec::read(&run.model())?;
    let device = ComputeDevice::default_compiled().burn_device()?.autodiff();
    device.seed(config.seed);
    let views = ViewCache::new(capture, cache_bytes);
    let trainer = Trainer::new(&config, device.clone(), character, capture, cameras, &views, &spec.skin_net.encoding);
    let model = CharacterModel::new(spec, &trainer.character().points, &device).load(&run.root)?;
    f(trainer, model)
}

/// The prepared character of the run, checked against the capture's skeleton and canonical
/// frame.
pub(crate) fn read_character(run: &RunDir, capture: &Capture) -> anyhow::Result<TrainingCharacter> {
    let j = capture.skeleton.len();
    let character = TrainingCharacter::read(&run.character(), j)?;
    check_character_frame(capture, &character.summary, &run.character().summary())?;
    let names: Vec<String> = capture.skeleton.joints.iter().map(|j| j.name.clone()).collect();
    anyhow::ensure!(
        character.summary.joints == names,
        "{}: the prepared character's joints {:?} differ from the capture skeleton's {:?}",
        run.character().display(),
        character.summary.joints,
        names
    );
    Ok(character)
}

/// The run's training cameras, checked as `start_run` checked them (a resumed run's capture
/// may have changed since).
pub(crate) fn training_cameras(info: &RunInfo, capture: &Capture) -> anyhow::Result<Vec<(usize, vinecs::Camera)>> {
    check_training_cameras(capture, &info.cameras)?;
    Ok(info.cameras.iter().map(|&c| (c, capture.cameras[c].clone())).collect())
}

/// Training cameras all of one image size, and a non-empty train split.
fn check_training_cameras(capture: &Capture, cameras: &[usize]) -> anyhow::Result<()> {
    let first = &capture.cameras[cameras[0]];
    if let Some(odd) =
        cameras.iter().map(|&c| &capture.cameras[c]).find(|c| (c.width, c.height) != (first.width, first.height))
    {
        anyhow::bail!(
            "cameras.json: camera {} is {}x{} but {} is {}x{}; training needs one image size for all cameras",
            odd.name,
            odd.width,
            odd.height,
            first.name,
            first.width,
            first.height
        );
    }
    anyhow::ensure!(
        !capture.subject.train.is_empty(),
        "{}: the train split is empty",
        capture.root.join("subject.json").display()
    );
    Ok(())
}

/// The iterations of `stage` still to run, with a progress bar and a checkpoint every
/// `checkpoint_every` iterations and at the end.
fn train_stage(
    trainer: &Trainer,
    run: &RunDir,
    options: &TrainOptions,
    stage: Stage,
    progress: &mut Progress,
) -> anyhow::Result<()> {
    let config = trainer.config();
    let iterations = stage.config(config).iterations;
    let first = if stage == progress.state.stage { progress.state.next_iteration } else { 0 };
    if stage != progress.state.stage {
        progress.optimizer = new_optimizer();
        progress.state = CheckpointState { stage, next_iteration: 0, ..progress.state };
    }
    // A pose-only stage corrects the poses of a run that refines them, the offsets stage the
    // offsets of a run that learns them; there are none else.
    let nothing_to_fit = (stage.fits_poses_alone() && progress.model.pose_corrections.is_none())
        || (stage == Stage::Offsets && progress.model.motion_offsets.is_none());
    if !stage.runs_for(options.variant, config.supervision) || nothing_to_fit || first >= iterations {
        return Ok(());
    }
    let terms = stage.active_terms(config, options.variant);
    if terms.is_empty() {
        tracing::warn!(
            "stage {}: every loss term it optimises has weight 0 in the configuration ([losses]); stage skipped",
            stage.name()
        );
        return Ok(());
    }
    let bar = if options.progress { ProgressBar::new(iterations as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{prefix:>10} [{bar:30}] {pos}/{len} {per_sec} ETA {eta} {msg}")?
            .progress_chars("=> "),
    );
    bar.set_prefix(stage.name());
    bar.set_position(first as u64);
    bar.reset_eta();
    let mut clock = Instant::now();
    for iteration in first..iterations {
        let (record, outcome) = trainer.step(&mut progress.model, &mut progress.optimizer, stage, iteration)?;
        if outcome == StepOutcome::Skipped {
            progress.state.skipped_steps += 1;
            warn_skipped(stage, iteration, progress.state.skipped_steps);
        }
        let shown: Vec<String> = terms.iter().map(|&t| format!("{} {:.2e}", t.name(), record.term(t))).collect();
        bar.set_message(shown.join(" "));
        bar.inc(1);
        progress.losses.push(record);
        let done = iteration + 1;
        if done % config.checkpoint_every == 0 || done == iterations {
            *progress.state.seconds_mut(stage) += clock.elapsed().as_secs_f64();
            clock = Instant::now();
            progress.state.next_iteration = done;
            checkpoint::save(run, &progress.model, &progress.optimizer, &progress.state, &progress.losses)?;
        }
    }
    bar.finish_and_clear();
    if let Some(r) = progress.losses.iter().rev().find(|r| r.stage == stage) {
        println!(
            "{:>10}: {iterations} iterations in {:.1} s, final total loss {:.4e}",
            stage.name(),
            progress.state.seconds(stage),
            r.total
        );
    }
    Ok(())
}

/// The final networks, `losses.csv`, `losses.png` and `train_summary.json` (with whether this
/// process resumed the run and how many steps the run skipped).
fn finish_run(
    run: &RunDir,
    options: &TrainOptions,
    capture: &Capture,
    config: &TrainConfig,
    progress: Progress,
    resumed: bool,
) -> anyhow::Result<TrainSummary> {
    let Progress { model, state, losses, .. } = progress;
    model.save(&run.root).with_context(|| format!("{}: cannot write the networks", run.root.display()))?;
    write_atomically(&run.losses_csv(), losses_csv(&losses).as_bytes())?;
    crate::figures::plot_losses(&losses, &run.losses_png())?;
    if let Some(corrections) = &model.pose_corrections {
        write_refined_motion(run, capture, corrections)?;
    }
    let refined_poses = model.pose_corrections.is_some();
    let stages: Vec<StageSummary> = SCHEDULE
        .iter()
        .filter(|s| match (s.fits_poses_alone(), **s == Stage::Offsets) {
            (true, _) => refined_poses && s.config(config).iterations > 0,
            (_, true) => model.motion_offsets.is_some() && s.config(config).iterations > 0,
            _ => s.runs_for(options.variant, config.supervision),
        })
        .map(|s| StageSummary {
            name: s.name().to_string(),
            iterations: losses.iter().filter(|r| r.stage == *s).count(),
            seconds: state.seconds(*s),
            final_losses: losses.iter().rev().find(|r| r.stage == *s).cloned(),
        })
        .collect();
    let summary = TrainSummary {
        template_refinement: RefinementReport::of_character(&run.character())?,
        mean_pose_correction_degrees: model
            .pose_corrections
            .as_ref()
            .map(crate::pose_refinement::mean_correction_degrees),
        backend: options.device.to_string(),
        variant: options.variant,
        total_seconds: stages.iter().map(|s| s.seconds).sum(),
        total_iterations: losses.len(),
        stages,
        resumed,
        skipped_steps: state.skipped_steps,
    };
    write_json(&run.summary(), &summary)?;
    Ok(summary)
}

/// Writes the run's `refined_motion.json` (the training frames' refined poses, in the format
/// of a capture's `motion.json`) and `pose_corrections.png` (the mean correction per joint).
fn write_refined_motion(
    run: &RunDir,
    capture: &vinecs_datasets::Capture,
    corrections: &pose_refinement::PoseCorrections,
) -> anyhow::Result<()> {
    let train = &capture.subject.train;
    anyhow::ensure!(
        corrections.frames() == train.len(),
        "the pose corrections hold {} frames, the train split {}",
        corrections.frames(),
        train.len()
    );
    let (rotations, shifts) = corrections.to_host()?;
    vinecs_datasets::writer::write_motion(
        &run.refined_motion(),
        &pose_refinement::refined_poses(capture, train, &rotations, &shifts),
    )?;
    let names: Vec<&str> = capture.skeleton.joints.iter().map(|j| j.name.as_str()).collect();
    crate::figures::plot_joint_degrees(
        &names,
        &pose_refinement::mean_correction_per_joint(&rotations),
        "mean correction of the tracked pose per joint (degrees)",
        &run.pose_corrections_png(),
    )?;
    tracing::info!(
        "refined poses in {} (mean correction {:.2} deg; per joint in {})",
        run.refined_motion().display(),
        pose_refinement::mean_correction_degrees(corrections),
        run.pose_corrections_png().display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_run_without_checkpoint_is_put_back_as_it_was() {
        let dir = tempfile::tempdir().unwrap();
        for existed in [false, true] {
            let run = RunDir::new(&dir.path().join(format!("run-{existed}")));
            std::fs::create_dir_all(run.character()).unwrap();
            std::fs::write(run.config(), "seed = 1\n").unwrap();
            discard_unresumable(&run, existed);
            assert_eq!(run.root.exists(), existed);
            assert!(!existed || std::fs::read_dir(&run.root).unwrap().next().is_none());
        }
        // With a checkpoint there is something to resume: kept.
        let run = RunDir::new(&dir.path().join("checkpointed"));
        let checkpoint = run.checkpoint();
        std::fs::create_dir_all(&checkpoint).unwrap();
        std::fs::write(checkpoint.join("state.json"), "{}").unwrap();
        assert!(checkpoint::latest(&run).is_some());
        discard_unresumable(&run, false);
        assert!(checkpoint.join("state.json").exists());
    }
}
