//! What the prepared character defines on the training device: the query points of its
//! template, its topology and the regularisers' constants. Built again when stage 1 bakes the
//! template offsets into a new template.

use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use vinecs::TriMesh;
use vinecs_models::burn;
use vinecs_models::nets::PositionalEncoding;
use vinecs_models::ops::Topology;

use crate::character::TrainingCharacter;
use crate::config::TrainConfig;
use crate::losses::{self, RigidSet, UniformLaplacian};
use crate::model::QueryPoints;

/// A character and its constants on one device.
pub struct CharacterTensors {
    pub character: TrainingCharacter,
    /// The template's vertices with what the skinning needs at them.
    pub points: QueryPoints,
    pub topology: Arc<Topology>,
    /// Eq. 6's Laplacian of the template.
    pub laplacian: UniformLaplacian,
    /// Eq. 8's penalty `[N, J]`.
    pub geodesic_penalty: Tensor<2>,
    /// Eq. 9's rigid set, where the character has one.
    pub rigid: Option<RigidSet>,
    /// Per template vertex, what a motion offset there costs in the size term (1, or
    /// `motion_offsets.skin` on skin) `[N]`.
    pub offset_costs: Tensor<1>,
}

impl CharacterTensors {
    pub fn new(
        character: TrainingCharacter,
        config: &TrainConfig,
        encoding: &PositionalEncoding,
        device: &Device,
    ) -> CharacterTensors {
        let j = character.joints;
        CharacterTensors {
            points: QueryPoints::new(&character.template.positions, &character.weights, j, encoding, device),
            topology: Topology::new(character.template.faces.clone()),
            laplacian: UniformLaplacian::new(&character.template, device),
            geodesic_penalty: losses::geodesic_penalty(&character.geodesic, character.max_geodesic, device),
            rigid: RigidSet::new(&character.rigid, &character.weights, j, device),
            offset_costs: offset_costs(&character, config.motion_offsets.skin, device),
            character,
        }
    }

    pub fn template(&self) -> &TriMesh {
        &self.character.template
    }

    /// The initial weights `[N, J]`, which SkinNet starts from.
    pub fn initial_weights(&self) -> &[f32] {
        &self.character.weights
    }

    /// Joints `J`.
    pub fn joints(&self) -> usize {
        self.character.joints
    }
}

/// Per vertex of `character`, the cost of a motion offset there: `skin` times more on the
/// vertices labelled `skin`.
fn offset_costs(character: &TrainingCharacter, skin: f32, device: &Device) -> Tensor<1> {
    let n = character.template.vertex_count();
    let costs: Vec<f32> = match character.vertices_labelled("skin") {
        Some(labelled) => labelled.iter().map(|&s| if s { skin.max(1.0) } else { 1.0 }).collect(),
        None => vec![1.0; n],
    };
    Tensor::from_data(TensorData::new(costs, [n]), device)
}
