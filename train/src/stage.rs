//! The training stages of Sec. 3.4 and what each one runs: its configuration, the loss terms
//! it optimises, the network it steps and whether a variant runs it at all.

use serde::{Deserialize, Serialize};

use crate::config::{LossTerm, StageConfig, Supervision, TrainConfig};
use crate::model::{Network, Variant};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    #[default]
    Skinning,
    Albedo,
    Shadow,
    Refinement,
    /// Pose corrections alone, before stage 1, fitted with the initial weights
    /// (`crate::pose_refinement`).
    Poses,
    /// Pose corrections alone again after stage 1, fitted with the skinning it learned.
    Refit,
    /// The motion offsets alone, after stage 4, with the skinning frozen
    /// (`vinecs_models::nets::MotionOffsetNet`).
    Offsets,
}

/// Every stage in the order a run goes through them: the paper's four, with [`Stage::Poses`]
/// before them and [`Stage::Refit`] after stage 1 when poses are refined, and
/// [`Stage::Offsets`] last when the run learns motion offsets.
pub const SCHEDULE: [Stage; 7] =
    [Stage::Poses, Stage::Skinning, Stage::Refit, Stage::Albedo, Stage::Shadow, Stage::Refinement, Stage::Offsets];

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Skinning => "skinning",
            Stage::Albedo => "albedo",
            Stage::Shadow => "shadow",
            Stage::Refinement => "refinement",
            Stage::Poses => "poses",
            Stage::Refit => "refit",
            Stage::Offsets => "offsets",
        }
    }

    /// The stage called `name` (as in `losses.csv` and `run.json`).
    pub fn from_name(name: &str) -> Option<Stage> {
        SCHEDULE.into_iter().find(|s| s.name() == name)
    }

    /// The stage's index in the seeds of its random draws: the paper's stages in order, then
    /// `poses`, `refit` and `offsets` (so that adding them changed no draw of the others).
    pub fn index(self) -> usize {
        match self {
            Stage::Skinning => 0,
            Stage::Albedo => 1,
            Stage::Shadow => 2,
            Stage::Refinement => 3,
            Stage::Poses => 4,
            Stage::Refit => 5,
            Stage::Offsets => 6,
        }
    }

    /// The stage's place in [`SCHEDULE`].
    pub fn position(self) -> usize {
        SCHEDULE.iter().position(|&s| s == self).expect("every stage is scheduled")
    }

    /// Whether this stage fits the pose corrections alone, on the silhouettes.
    pub fn fits_poses_alone(self) -> bool {
        self.network() == Network::Poses
    }

    pub fn config(self, config: &TrainConfig) -> &StageConfig {
        match self {
            Stage::Skinning if config.supervision == Supervision::Scans => &config.scan_skinning,
            Stage::Skinning => &config.skinning,
            Stage::Albedo => &config.albedo,
            Stage::Shadow => &config.shadow,
            Stage::Refinement => &config.refinement,
            Stage::Poses => &config.pose_refinement.fit,
            Stage::Refit => &config.pose_refinement.refit,
            Stage::Offsets => &config.motion_offsets.fit,
        }
    }

    /// The loss terms with a non-zero weight that this stage would optimise; empty when the
    /// configuration leaves it nothing to learn (then the run skips it with a warning).
    pub fn active_terms(self, config: &TrainConfig, variant: Variant) -> Vec<LossTerm> {
        let mut terms = Vec::new();
        if self.fits_poses_alone() {
            let poses = &config.pose_refinement;
            if config.weight(LossTerm::Silhouette) * poses.fit_silhouette > 0.0 {
                terms.push(LossTerm::Silhouette);
            }
            // The prior alone would leave the corrections at zero.
            if terms.is_empty() && poses.smoothness == 0.0 {
                return terms;
            }
            terms.extend([LossTerm::PosePrior, LossTerm::PoseSmoothness]);
            terms.retain(|&term| config.weight(term) > 0.0);
            return terms;
        }
        if self == Stage::Offsets {
            terms.extend([LossTerm::Silhouette, LossTerm::OffsetSmoothness, LossTerm::OffsetMagnitude]);
        }
        if self.trains_skinning() {
            terms.push(match config.supervision {
                Supervision::Scans => LossTerm::Scan,
                Supervision::Images => LossTerm::Silhouette,
            });
            terms.push(LossTerm::Laplacian);
            // The displacement variant has no weights for these to regularise.
            if variant != Variant::Displacement {
                terms.extend([LossTerm::Geodesic, LossTerm::Part, LossTerm::WeightSmoothness]);
            }
        }
        if self.uses_rendering(variant, config.supervision) {
            terms.push(LossTerm::Rendering);
        }
        terms.retain(|&term| config.weight(term) > 0.0);
        terms
    }

    /// Whether `variant` runs this stage at all (with scan supervision no stage renders).
    pub fn runs_for(self, variant: Variant, supervision: Supervision) -> bool {
        if supervision == Supervision::Scans && !self.trains_skinning() {
            return false;
        }
        match self {
            Stage::Albedo => variant != Variant::NoRend,
            Stage::Shadow => variant != Variant::NoRend && variant != Variant::AlbedoOnly,
            Stage::Poses | Stage::Refit | Stage::Offsets => supervision == Supervision::Images,
            _ => true,
        }
    }

    /// The network this stage optimises.
    pub fn network(self) -> Network {
        match self {
            Stage::Skinning | Stage::Refinement => Network::Skinning,
            Stage::Albedo => Network::Albedo,
            Stage::Shadow => Network::Shadow,
            Stage::Poses | Stage::Refit => Network::Poses,
            Stage::Offsets => Network::MotionOffsets,
        }
    }

    /// Whether the pose corrections learn in this stage (when there are any).
    pub fn refines_poses(self) -> bool {
        matches!(self, Stage::Poses | Stage::Refit | Stage::Skinning | Stage::Refinement)
    }

    /// Whether this stage steps the skinning model.
    pub fn trains_skinning(self) -> bool {
        self.network() == Network::Skinning
    }

    /// Whether this stage's objective holds the rendering loss.
    pub fn uses_rendering(self, variant: Variant, supervision: Supervision) -> bool {
        if supervision == Supervision::Scans {
            return false;
        }
        match self {
            Stage::Skinning | Stage::Poses | Stage::Refit => false,
            Stage::Refinement | Stage::Offsets => variant != Variant::NoRend,
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_is_scheduled_once_with_a_seed_index_and_a_name_of_its_own() {
        let mut indices: Vec<usize> = SCHEDULE.iter().map(|s| s.index()).collect();
        indices.sort();
        assert_eq!(indices, [0, 1, 2, 3, 4, 5, 6]);
        for (position, stage) in SCHEDULE.into_iter().enumerate() {
            assert_eq!(stage.position(), position);
            assert_eq!(Stage::from_name(stage.name()), Some(stage));
        }
        // The refit follows stage 1 and comes before the appearance stages.
        assert!(Stage::Skinning.position() < Stage::Refit.position());
        assert!(Stage::Refit.position() < Stage::Albedo.position());
        // The offsets learn on the finished skinning.
        assert_eq!(SCHEDULE.last(), Some(&Stage::Offsets));
        assert!(SCHEDULE.iter().filter(|s| s.fits_poses_alone()).eq([Stage::Poses, Stage::Refit].iter()));
    }
}
