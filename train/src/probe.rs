//! The pull of every loss term at fixed weights: each skinning-stage term averaged over all
//! training frames and all cameras, for the initial weights and any others (a generated
//! capture's true weights). On a capture whose truth is known, the truth must score better
//! on every data term; a term that prefers the initial weights holds training back.

use burn::tensor::{Tensor, TensorData};
use serde::Serialize;
use vinecs_models::burn;
use vinecs_models::nets::StaticWeights;

use crate::config::LossTerm;
use crate::losses;
use crate::model::{CharacterModel, ModelSpec, Skinning, Variant};
use crate::objective::scalar;
use crate::stage::Stage;
use crate::trainer::Trainer;

/// Mean loss terms over all training frames and cameras.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct ProbedLosses {
    pub silhouette: f64,
    /// Eq. 6 as plain smoothness of the posed mesh.
    pub laplacian_plain: f64,
    /// Eq. 6 against the same pose skinned with the initial weights.
    pub laplacian_vs_initial: f64,
    pub geodesic: f64,
    pub part: f64,
}

/// A model whose weights are `weights` `[N, J]` in every pose.
pub fn fixed_weights_model(trainer: &Trainer, spec: &ModelSpec, weights: &[f32]) -> CharacterModel {
    let [n, j] = [trainer.character().template().vertex_count(), trainer.character().joints()];
    let mut model = CharacterModel::new(
        ModelSpec { variant: Variant::Static, ..spec.clone() },
        &trainer.character().points,
        trainer.device(),
    );
    model.skinning = Skinning::Static(StaticWeights::new(Tensor::from_data(
        TensorData::new(weights.to_vec(), [n, j]),
        trainer.device(),
    )));
    model
}

/// Every term at `weights`, over all training frames (in batches of the configured frames per
/// iteration) and all of the trainer's cameras.
pub fn probe_losses(trainer: &Trainer, spec: &ModelSpec, weights: &[f32]) -> anyhow::Result<ProbedLosses> {
    let model = fixed_weights_model(trainer, spec, weights);
    let views: Vec<&(usize, vinecs::Camera)> = trainer.sampler().cameras.iter().collect();
    let frames: Vec<&crate::data::FramePose> = trainer.sampler().frames.iter().collect();
    let mut sum = ProbedLosses::default();
    let mut batches = 0usize;
    let mut rng = crate::sampling::iteration_rng(0, 0, 0);
    for batch in frames.chunks(trainer.config().frames_per_iteration.max(1)) {
        let (_, record) = trainer.batch_losses().losses(&model, Stage::Skinning, batch, &views, &mut rng, None)?;
        let (transforms, poses) = crate::data::pose_tensors(batch, trainer.character().joints(), trainer.device());
        let (posed, _) = model.pose_with_offsets(&trainer.character().points, transforms, poses, None);
        let plain = scalar(&losses::laplacian_loss(posed.clone(), None, &trainer.character().laplacian));
        let relative = scalar(&losses::laplacian_loss(
            posed,
            Some(trainer.batch_losses().reference_deltas(batch)),
            &trainer.character().laplacian,
        ));
        sum.silhouette += record.term(LossTerm::Silhouette) as f64;
        sum.laplacian_plain += plain as f64;
        sum.laplacian_vs_initial += relative as f64;
        sum.geodesic += record.term(LossTerm::Geodesic) as f64;
        sum.part += record.term(LossTerm::Part) as f64;
        batches += 1;
    }
    let n = batches.max(1) as f64;
    Ok(ProbedLosses {
        silhouette: sum.silhouette / n,
        laplacian_plain: sum.laplacian_plain / n,
        laplacian_vs_initial: sum.laplacian_vs_initial / n,
        geodesic: sum.geodesic / n,
        part: sum.part / n,
    })
}
