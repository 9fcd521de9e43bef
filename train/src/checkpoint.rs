//! Checkpoints: every `checkpoint_every` iterations the networks, the current stage's Adam
//! state, the loss log and the position in the schedule are written to
//! `RUN/checkpoint.partial/`, which then replaces `RUN/checkpoint/` by renames. A run killed
//! at any moment (even by SIGKILL) leaves a complete `checkpoint/` or `checkpoint.old/`
//! behind, so `--resume` loses at most one interval.

use anyhow::Context;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::optim::ModuleOptimizer;
use serde::{Deserialize, Serialize};
use vinecs_models::burn;

use crate::model::CharacterModel;
use vinecs_datasets::error::{read_json, write_atomically, write_json};
use vinecs_datasets::source_key::source_key;

use crate::loss_log::{LossRecord, losses_csv, parse_losses_csv};
use crate::run_dir::RunDir;
use crate::stage::Stage;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CheckpointState {
    /// The stage to continue and its next iteration.
    pub stage: Stage,
    pub next_iteration: usize,
    /// Wall-clock seconds spent so far in each of the paper's stages.
    pub stage_seconds: [f64; 4],
    /// Wall-clock seconds spent so far in the `poses` stage (absent from earlier builds' states).
    #[serde(default)]
    pub poses_seconds: f64,
    /// Wall-clock seconds spent so far in the `refit` stage (absent from earlier builds' states).
    #[serde(default)]
    pub refit_seconds: f64,
    /// Wall-clock seconds spent so far in the `offsets` stage (absent from earlier builds' states).
    #[serde(default)]
    pub offsets_seconds: f64,
    /// Steps skipped so far because nothing they saw depended on the network (absent from
    /// earlier builds' states).
    #[serde(default)]
    pub skipped_steps: usize,
}

impl CheckpointState {
    /// A run's state before its first iteration of `stage`.
    pub fn start(stage: Stage) -> CheckpointState {
        CheckpointState {
            stage,
            next_iteration: 0,
            stage_seconds: [0.0; 4],
            poses_seconds: 0.0,
            refit_seconds: 0.0,
            offsets_seconds: 0.0,
            skipped_steps: 0,
        }
    }

    pub fn seconds(&self, stage: Stage) -> f64 {
        match stage {
            Stage::Poses => self.poses_seconds,
            Stage::Refit => self.refit_seconds,
            Stage::Offsets => self.offsets_seconds,
            paper => self.stage_seconds[paper.index()],
        }
    }

    pub fn seconds_mut(&mut self, stage: Stage) -> &mut f64 {
        match stage {
            Stage::Poses => &mut self.poses_seconds,
            Stage::Refit => &mut self.refit_seconds,
            Stage::Offsets => &mut self.offsets_seconds,
            paper => &mut self.stage_seconds[paper.index()],
        }
    }
}

const STATE: &str = "state.json";
const OPTIMIZER: &str = "optimizer.bpk";
const LOSSES: &str = "losses.csv";
/// The content key of every other file of the checkpoint, checked by `--resume`: a damaged
/// optimiser state or network file is named at once, not found as a NaN loss iterations later.
const DIGESTS: &str = "digests.json";

/// The content key ([`source_key`]) of every file in `dir` but the state and the digests.
fn digests(dir: &Path) -> anyhow::Result<BTreeMap<String, String>> {
    let mut digests = BTreeMap::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))? {
        let path = entry?.path();
        let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
        if path.is_file() && name != STATE && name != DIGESTS {
            digests.insert(name, source_key(std::slice::from_ref(&path), "checkpoint file")?);
        }
    }
    Ok(digests)
}

/// Checks the files of the checkpoint `dir` against the digests it recorded (checkpoints of
/// earlier builds have none) and its loss log against its state.
fn verify(dir: &Path, state: &CheckpointState, losses: &[LossRecord]) -> anyhow::Result<()> {
    let recorded = dir.join(DIGESTS);
    if recorded.exists() {
        let recorded: BTreeMap<String, String> = read_json(&recorded)?;
        let found = digests(dir)?;
        for (name, key) in &recorded {
            match found.get(name) {
                Some(now) if now == key => {}
                Some(_) => anyhow::bail!(
                    "{}: damaged: its content differs from what the checkpoint recorded when it was written; this checkpoint cannot be resumed",
                    dir.join(name).display()
                ),
                None => anyhow::bail!("{}: missing from the checkpoint", dir.join(name).display()),
            }
        }
    }
    let logged: Vec<usize> = losses.iter().filter(|r| r.stage == state.stage).map(|r| r.iteration).collect();
    if logged.len() != state.next_iteration || logged.iter().enumerate().any(|(k, &i)| k != i) {
        anyhow::bail!(
            "{}: holds {} iterations of stage {}, but {} says the stage continues at iteration {}: the loss log was cut short or edited",
            dir.join(LOSSES).display(),
            logged.len(),
            state.stage.name(),
            dir.join(STATE).display(),
            state.next_iteration
        );
    }
    Ok(())
}

pub fn save(
    run: &RunDir,
    model: &CharacterModel,
    optimizer: &ModuleOptimizer,
    state: &CheckpointState,
    losses: &[LossRecord],
) -> anyhow::Result<()> {
    let target = run.checkpoint();
    let partial = target.with_extension("partial");
    let old = target.with_extension("old");
    if partial.exists() {
        std::fs::remove_dir_all(&partial)?;
    }
    std::fs::create_dir_all(&partial)?;
    model.save(&partial).with_context(|| format!("{}: cannot write the networks", partial.display()))?;
    optimizer
        .save(partial.join(OPTIMIZER))
        .with_context(|| format!("{}: cannot write the optimiser state", partial.display()))?;
    write_atomically(&partial.join(LOSSES), losses_csv(losses).as_bytes())?;
    write_json(&partial.join(DIGESTS), &digests(&partial)?)?;
    write_json(&partial.join(STATE), state)?;
    if target.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old)?;
        }
        std::fs::rename(&target, &old)?;
    }
    std::fs::rename(&partial, &target)?;
    if old.exists() {
        std::fs::remove_dir_all(&old)?;
    }
    Ok(())
}

/// The newest complete checkpoint of a run, if any.
pub fn latest(run: &RunDir) -> Option<PathBuf> {
    let target = run.checkpoint();
    [target.clone(), target.with_extension("old")].into_iter().find(|dir| dir.join(STATE).exists())
}

pub struct Restored {
    pub state: CheckpointState,
    pub model: CharacterModel,
    pub optimizer: ModuleOptimizer,
    pub losses: Vec<LossRecord>,
}

pub fn load(dir: &Path, model: CharacterModel, optimizer: ModuleOptimizer) -> anyhow::Result<Restored> {
    let state: CheckpointState = read_json(&dir.join(STATE))?;
    let losses = parse_losses_csv(&dir.join(LOSSES))?;
    verify(dir, &state, &losses)?;
    let model = model.load(dir)?;
    let optimizer = optimizer
        .load(dir.join(OPTIMIZER))
        .with_context(|| format!("{}: cannot read the optimiser state", dir.display()))?;
    Ok(Restored { state, model, optimizer, losses })
}
