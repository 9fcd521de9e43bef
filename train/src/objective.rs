//! The objective of one iteration (Eq. 10): the weighted sum of the loss terms a stage uses,
//! with every unweighted term kept in its [`LossRecord`] for `losses.csv`.

use vinecs_models::burn::tensor::{Device, Tensor};

use crate::config::LossTerm;
use crate::loss_log::LossRecord;
use crate::stage::Stage;

/// Eq. 10, `L = sum_k lambda_k L_k`, built one term at a time.
pub struct Objective {
    total: Tensor<1>,
    record: LossRecord,
}

impl Objective {
    pub fn new(stage: Stage, device: &Device) -> Objective {
        Objective { total: Tensor::zeros([1], device), record: LossRecord { stage, ..LossRecord::default() } }
    }

    /// Adds `weight * loss` (`loss` a one-element tensor) and logs the unweighted `loss`.
    pub fn add(&mut self, term: LossTerm, loss: Tensor<1>, weight: f32) {
        self.record.terms[term] = scalar(&loss);
        self.total = self.total.clone() + loss * weight;
    }

    /// The total to differentiate and the record with the total filled in.
    pub fn finish(self) -> (Tensor<1>, LossRecord) {
        let mut record = self.record;
        record.total = scalar(&self.total);
        (self.total, record)
    }
}

/// The value of a one-element tensor.
pub fn scalar(t: &Tensor<1>) -> f32 {
    t.clone().into_scalar::<f32>()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        vinecs_models::ComputeDevice::default_compiled().burn_device().unwrap()
    }

    #[test]
    fn the_total_is_the_weighted_sum_and_the_record_keeps_each_term_unweighted() {
        let device = device();
        let mut objective = Objective::new(Stage::Refinement, &device);
        objective.add(LossTerm::Silhouette, Tensor::from_floats([2.0], &device), 0.5);
        objective.add(LossTerm::Rendering, Tensor::from_floats([3.0], &device), 10.0);
        let (total, record) = objective.finish();
        assert_eq!(scalar(&total), 31.0);
        let terms = [LossTerm::Silhouette, LossTerm::Rendering, LossTerm::Laplacian].map(|t| record.term(t));
        assert_eq!((record.total, terms), (31.0, [2.0, 3.0, 0.0]));
        assert_eq!(record.stage, Stage::Refinement);
    }
}
