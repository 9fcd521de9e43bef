//! The objective of one iteration (Eq. 10): the weighted sum of the loss terms a stage uses,
//! with every unweighted term kept for `losses.csv`.

use serde::{Deserialize, Serialize};
use vinecs_models::burn::tensor::{Device, Tensor};

use crate::config::LossTerm;
use crate::stage::Stage;

/// Loss terms of one iteration (unweighted) and their weighted total.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LossRecord {
    pub stage: Stage,
    pub iteration: usize,
    pub silhouette: f32,
    /// Scan supervision (`--supervision scans`), cm^2.
    pub scan: f32,
    pub rendering: f32,
    pub laplacian: f32,
    pub geodesic: f32,
    pub part: f32,
    pub template_smoothness: f32,
    pub pose_prior: f32,
    pub pose_smoothness: f32,
    pub total: f32,
    /// Norm of the stepped network's gradient of `total`.
    pub gradient_norm: f32,
    /// `|theta_after - theta_before| / |theta_before|` of the stepped network.
    pub update_ratio: f32,
    /// Mean angle, degrees, of the pose corrections after the step (0 without them).
    pub pose_correction: f32,
}

impl LossRecord {
    pub const CSV_HEADER: &'static str = "stage,iteration,silhouette,scan,rendering,laplacian,geodesic,part,template_smoothness,pose_prior,pose_smoothness,total,gradient_norm,update_ratio,pose_correction";

    pub fn term(&self, term: LossTerm) -> f32 {
        match term {
            LossTerm::Silhouette => self.silhouette,
            LossTerm::Scan => self.scan,
            LossTerm::Rendering => self.rendering,
            LossTerm::Laplacian => self.laplacian,
            LossTerm::Geodesic => self.geodesic,
            LossTerm::Part => self.part,
            LossTerm::TemplateSmoothness => self.template_smoothness,
            LossTerm::PosePrior => self.pose_prior,
            LossTerm::PoseSmoothness => self.pose_smoothness,
        }
    }

    fn term_mut(&mut self, term: LossTerm) -> &mut f32 {
        match term {
            LossTerm::Silhouette => &mut self.silhouette,
            LossTerm::Scan => &mut self.scan,
            LossTerm::Rendering => &mut self.rendering,
            LossTerm::Laplacian => &mut self.laplacian,
            LossTerm::Geodesic => &mut self.geodesic,
            LossTerm::Part => &mut self.part,
            LossTerm::TemplateSmoothness => &mut self.template_smoothness,
            LossTerm::PosePrior => &mut self.pose_prior,
            LossTerm::PoseSmoothness => &mut self.pose_smoothness,
        }
    }

    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            self.stage.name(),
            self.iteration,
            self.silhouette,
            self.scan,
            self.rendering,
            self.laplacian,
            self.geodesic,
            self.part,
            self.template_smoothness,
            self.pose_prior,
            self.pose_smoothness,
            self.total,
            self.gradient_norm,
            self.update_ratio,
            self.pose_correction
        )
    }

    /// A row of [`Self::CSV_HEADER`], or of the headers before the pose columns or before
    /// `template_smoothness` (rows of runs started by earlier builds, which `--resume` reads
    /// back).
    pub fn parse_csv_row(line: &str) -> Option<LossRecord> {
        let mut f: Vec<&str> = line.split(',').collect();
        if f.len() == 11 {
            f.insert(8, "0");
        }
        if f.len() == 12 {
            f.insert(9, "0");
            f.insert(10, "0");
            f.push("0");
        }
        if f.len() != 15 {
            return None;
        }
        let n = |i: usize| f[i].parse::<f32>().ok();
        Some(LossRecord {
            stage: Stage::from_name(f[0])?,
            iteration: f[1].parse().ok()?,
            silhouette: n(2)?,
            scan: n(3)?,
            rendering: n(4)?,
            laplacian: n(5)?,
            geodesic: n(6)?,
            part: n(7)?,
            template_smoothness: n(8)?,
            pose_prior: n(9)?,
            pose_smoothness: n(10)?,
            total: n(11)?,
            gradient_norm: n(12)?,
            update_ratio: n(13)?,
            pose_correction: n(14)?,
        })
    }
}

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
        *self.record.term_mut(term) = scalar(&loss);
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
        assert_eq!((record.total, record.silhouette, record.rendering, record.laplacian), (31.0, 2.0, 3.0, 0.0));
        assert_eq!(record.stage, Stage::Refinement);
    }

    #[test]
    fn csv_rows_read_back_and_unknown_stages_are_refused() {
        let record =
            LossRecord { stage: Stage::Shadow, iteration: 7, rendering: 0.25, total: 0.25, ..Default::default() };
        assert_eq!(LossRecord::parse_csv_row(&record.csv_row()), Some(record.clone()));
        let renamed = record.csv_row().replacen("shadow", "shading", 1);
        assert_eq!(LossRecord::parse_csv_row(&renamed), None);
        assert_eq!(LossRecord::CSV_HEADER.split(',').count(), record.csv_row().split(',').count());
        let earlier = "refinement,3,1.0e0,0.0e0,2.0e0,3.0e0,4.0e0,5.0e0,6.0e0,7.0e0,8.0e0";
        let parsed = LossRecord::parse_csv_row(earlier).expect("a row of an earlier build");
        assert_eq!((parsed.part, parsed.template_smoothness, parsed.total, parsed.update_ratio), (5.0, 0.0, 6.0, 8.0));
    }
}
