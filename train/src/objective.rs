//! The objective of one iteration (Eq. 10): the weighted sum of the loss terms a stage uses,
//! with every unweighted term kept for `losses.csv`.

use serde::{Deserialize, Serialize};
use vinecs_models::burn::tensor::{Device, Tensor};

use crate::config::LossTerm;
use crate::stage::Stage;

/// The unweighted value of every loss term in one iteration, by [`LossTerm`] (0 where the
/// stage did not compute it). In JSON one key per term ([`LossTerm::name`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TermValues([f32; LossTerm::ALL.len()]);

impl std::ops::Index<LossTerm> for TermValues {
    type Output = f32;
    fn index(&self, term: LossTerm) -> &f32 {
        &self.0[term.index()]
    }
}

impl std::ops::IndexMut<LossTerm> for TermValues {
    fn index_mut(&mut self, term: LossTerm) -> &mut f32 {
        &mut self.0[term.index()]
    }
}

impl Serialize for TermValues {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(LossTerm::ALL.len()))?;
        for term in LossTerm::ALL {
            map.serialize_entry(term.name(), &self[term])?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for TermValues {
    /// Keys of other fields (the record's flattened neighbours) and terms an older run did
    /// not log are passed over (those stay 0).
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = TermValues;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a map of loss term names to numbers")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<TermValues, A::Error> {
                let mut values = TermValues::default();
                while let Some(key) = map.next_key::<String>()? {
                    match LossTerm::ALL.into_iter().find(|t| t.name() == key) {
                        Some(term) => values[term] = map.next_value()?,
                        None => {
                            map.next_value::<serde::de::IgnoredAny>()?;
                        }
                    }
                }
                Ok(values)
            }
        }
        deserializer.deserialize_map(Visitor)
    }
}

/// Loss terms of one iteration (unweighted) and their weighted total.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LossRecord {
    pub stage: Stage,
    pub iteration: usize,
    /// Each term unweighted (scan supervision in cm^2).
    #[serde(flatten)]
    pub terms: TermValues,
    pub total: f32,
    /// Norm of the stepped network's gradient of `total`.
    pub gradient_norm: f32,
    /// `|theta_after - theta_before| / |theta_before|` of the stepped network.
    pub update_ratio: f32,
    /// Mean angle, degrees, of the pose corrections after the step (0 without them).
    pub pose_correction: f32,
}

/// The columns after the terms' in `losses.csv`.
const TRAILING_COLUMNS: [&str; 4] = ["total", "gradient_norm", "update_ratio", "pose_correction"];

/// The columns of `losses.csv` written by earlier builds, which `--resume` reads back: the
/// terms each logged, in today's order.
const EARLIER_TERMS: [&[LossTerm]; 2] = [
    // Before the pose columns.
    &[
        LossTerm::Silhouette,
        LossTerm::Scan,
        LossTerm::Rendering,
        LossTerm::Laplacian,
        LossTerm::Geodesic,
        LossTerm::Part,
        LossTerm::TemplateSmoothness,
    ],
    // Before `template_smoothness`.
    &[
        LossTerm::Silhouette,
        LossTerm::Scan,
        LossTerm::Rendering,
        LossTerm::Laplacian,
        LossTerm::Geodesic,
        LossTerm::Part,
    ],
];

impl LossRecord {
    /// The header of `losses.csv`: stage, iteration, every term, then the trailing columns.
    pub fn csv_header() -> String {
        let mut columns = vec!["stage", "iteration"];
        columns.extend(LossTerm::ALL.map(LossTerm::name));
        columns.extend(TRAILING_COLUMNS);
        columns.join(",")
    }

    pub fn term(&self, term: LossTerm) -> f32 {
        self.terms[term]
    }

    pub fn csv_row(&self) -> String {
        let mut row = format!("{},{}", self.stage.name(), self.iteration);
        let trailing = [self.total, self.gradient_norm, self.update_ratio, self.pose_correction];
        for value in LossTerm::ALL.map(|t| self.terms[t]).into_iter().chain(trailing) {
            row.push_str(&format!(",{value:.6e}"));
        }
        row
    }

    /// A row of [`Self::csv_header`], or of an earlier build's header (the terms of
    /// [`EARLIER_TERMS`], then total, gradient norm and update ratio).
    pub fn parse_csv_row(line: &str) -> Option<LossRecord> {
        let f: Vec<&str> = line.split(',').collect();
        let today = LossTerm::ALL.len() + 2 + TRAILING_COLUMNS.len();
        let terms: &[LossTerm] = match f.len() {
            n if n == today => &LossTerm::ALL,
            n => EARLIER_TERMS.into_iter().find(|terms| n == terms.len() + 2 + TRAILING_COLUMNS.len() - 1)?,
        };
        let numbers: Vec<f32> = f[2..].iter().map(|v| v.parse::<f32>().ok()).collect::<Option<_>>()?;
        let mut record =
            LossRecord { stage: Stage::from_name(f[0])?, iteration: f[1].parse().ok()?, ..Default::default() };
        for (&term, &value) in terms.iter().zip(&numbers) {
            record.terms[term] = value;
        }
        let rest = &numbers[terms.len()..];
        (record.total, record.gradient_norm, record.update_ratio) = (rest[0], rest[1], rest[2]);
        record.pose_correction = rest.get(3).copied().unwrap_or(0.0);
        Some(record)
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

    #[test]
    fn csv_rows_read_back_and_unknown_stages_are_refused() {
        let mut record = LossRecord { stage: Stage::Shadow, iteration: 7, total: 0.25, ..Default::default() };
        record.terms[LossTerm::Rendering] = 0.25;
        record.pose_correction = 1.5;
        assert_eq!(LossRecord::parse_csv_row(&record.csv_row()), Some(record.clone()));
        let renamed = record.csv_row().replacen("shadow", "shading", 1);
        assert_eq!(LossRecord::parse_csv_row(&renamed), None);
        assert_eq!(LossRecord::csv_header().split(',').count(), record.csv_row().split(',').count());
        // The header as the builds before this table wrote it.
        assert_eq!(
            LossRecord::csv_header(),
            "stage,iteration,silhouette,scan,rendering,laplacian,geodesic,part,template_smoothness,pose_prior,pose_smoothness,total,gradient_norm,update_ratio,pose_correction"
        );
        let earlier = "refinement,3,1.0e0,0.0e0,2.0e0,3.0e0,4.0e0,5.0e0,6.0e0,7.0e0,8.0e0";
        let parsed = LossRecord::parse_csv_row(earlier).expect("a row of an earlier build");
        let part = (parsed.term(LossTerm::Part), parsed.term(LossTerm::TemplateSmoothness));
        assert_eq!((part, parsed.total, parsed.update_ratio), ((5.0, 0.0), 6.0, 8.0));
        let before_poses = "refinement,3,1.0e0,0.0e0,2.0e0,3.0e0,4.0e0,5.0e0,9.0e0,6.0e0,7.0e0,8.0e0";
        let parsed = LossRecord::parse_csv_row(before_poses).expect("a row before the pose columns");
        let smoothness = (parsed.term(LossTerm::TemplateSmoothness), parsed.term(LossTerm::PosePrior));
        assert_eq!((smoothness, parsed.total, parsed.pose_correction), ((9.0, 0.0), 6.0, 0.0));
    }

    #[test]
    fn records_keep_their_json_keys() {
        let mut record = LossRecord { stage: Stage::Skinning, iteration: 2, total: 4.0, ..Default::default() };
        record.terms[LossTerm::Geodesic] = 0.5;
        let json = serde_json::to_value(&record).unwrap();
        assert_eq!(json["geodesic"], 0.5);
        assert_eq!(json["pose_smoothness"], 0.0);
        assert_eq!(json["total"], 4.0);
        assert_eq!(serde_json::from_value::<LossRecord>(json).unwrap(), record);
    }
}
