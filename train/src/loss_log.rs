//! `losses.csv`, the log of every training step: one [`LossRecord`] per iteration with each
//! loss term of [`LossTerm::ALL`] unweighted, the weighted total, the stepped network's
//! gradient norm and update, and the mean pose correction. Written by the run and its
//! checkpoints, read back by `--resume`, the figures and the tests.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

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

/// The terms the `losses.csv` of earlier builds logged, which `--resume` reads back, and how
/// many of the trailing columns followed them: today's first ten (before the motion offsets'
/// terms), first nine (before `weight_smoothness`), first seven (before the pose columns and
/// `pose_correction`) and first six (before `template_smoothness`).
fn earlier_layouts() -> [(&'static [LossTerm], usize); 4] {
    [(&LossTerm::ALL[..10], 4), (&LossTerm::ALL[..9], 4), (&LossTerm::ALL[..7], 3), (&LossTerm::ALL[..6], 3)]
}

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

    /// A row of [`Self::csv_header`], or of an earlier build's header (the terms and trailing
    /// columns of [`earlier_layouts`]).
    pub fn parse_csv_row(line: &str) -> Option<LossRecord> {
        let f: Vec<&str> = line.split(',').collect();
        let today: (&[LossTerm], usize) = (&LossTerm::ALL, TRAILING_COLUMNS.len());
        let (terms, _) = std::iter::once(today)
            .chain(earlier_layouts())
            .find(|(terms, trailing)| f.len() == 2 + terms.len() + trailing)?;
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

/// The text of `losses.csv` for `records`.
pub fn losses_csv(records: &[LossRecord]) -> String {
    let mut text = LossRecord::csv_header();
    text.push('\n');
    for r in records {
        text.push_str(&r.csv_row());
        text.push('\n');
    }
    text
}

/// The records of the `losses.csv` at `path` (of this build or an earlier one).
pub fn parse_losses_csv(path: &Path) -> anyhow::Result<Vec<LossRecord>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    text.lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.is_empty())
        .map(|(i, l)| {
            LossRecord::parse_csv_row(l)
                .ok_or_else(|| anyhow::anyhow!("{}:{}: expected `{}`", path.display(), i + 1, LossRecord::csv_header()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_rows_read_back_and_unknown_stages_are_refused() {
        let mut record = LossRecord { stage: Stage::Shadow, iteration: 7, total: 0.25, ..Default::default() };
        record.terms[LossTerm::Rendering] = 0.25;
        record.pose_correction = 1.5;
        assert_eq!(LossRecord::parse_csv_row(&record.csv_row()), Some(record.clone()));
        let renamed = record.csv_row().replacen("shadow", "shading", 1);
        assert_eq!(LossRecord::parse_csv_row(&renamed), None);
        assert_eq!(LossRecord::csv_header().split(',').count(), record.csv_row().split(',').count());
        // The header as the builds before this table wrote it, with `weight_smoothness` and
        // the motion offsets' terms after.
        assert_eq!(
            LossRecord::csv_header(),
            "stage,iteration,silhouette,scan,rendering,laplacian,geodesic,part,template_smoothness,pose_prior,pose_smoothness,weight_smoothness,offset_smoothness,offset_magnitude,total,gradient_norm,update_ratio,pose_correction"
        );
        let before_offsets =
            "refinement,3,1.0e0,0.0e0,2.0e0,3.0e0,4.0e0,5.0e0,9.0e0,1.5e0,2.5e0,6.0e0,7.0e0,8.0e0,0.25e0,0.5e0";
        let parsed = LossRecord::parse_csv_row(before_offsets).expect("a row before the motion offsets");
        let smoothness = (parsed.term(LossTerm::WeightSmoothness), parsed.term(LossTerm::OffsetMagnitude));
        assert_eq!((smoothness, parsed.total, parsed.pose_correction), ((6.0, 0.0), 7.0, 0.5));
        let before_weight_smoothness =
            "refinement,3,1.0e0,0.0e0,2.0e0,3.0e0,4.0e0,5.0e0,9.0e0,1.5e0,2.5e0,6.0e0,7.0e0,8.0e0,0.5e0";
        let parsed = LossRecord::parse_csv_row(before_weight_smoothness).expect("a row before weight_smoothness");
        let poses = (parsed.term(LossTerm::PoseSmoothness), parsed.term(LossTerm::WeightSmoothness));
        assert_eq!((poses, parsed.total, parsed.pose_correction), ((2.5, 0.0), 6.0, 0.5));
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
