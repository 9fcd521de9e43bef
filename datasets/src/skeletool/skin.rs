//! Skeletool skinning files (`Skeletool character skinning file V1.0`): a line of bone names,
//! then per vertex `id (bone_index weight)+`.
//!
//! Released files have a quirk: every weight token of a row but the last may carry the row's
//! vertex id glued to its digits (vertex 1: `0.3693061` is 0.369306 then the id `1`), which a
//! naive parse turns into a wrong weight. A row is repaired when stripping the id from those
//! tokens makes it sum to 1 within [`SUM_TOLERANCE`] and closer to 1 than before; rows that
//! still do not sum to 1 are divided by their sum. Both are counted and reported with a
//! warning.

use std::fmt::Write;
use std::path::Path;

use super::error::{SkeletoolError, read_text, write_text};
use super::skeleton::SkeletoolSkeleton;
use super::text::Lines;

pub const SKIN_HEADER: &str = "Skeletool character skinning file V1.0";

/// How far from 1 a row's weights may sum before it counts as not normalised.
pub const SUM_TOLERANCE: f64 = 1e-5;

#[derive(Clone, Debug, PartialEq)]
pub struct SkinRow {
    pub vertex: usize,
    /// `(bone index, weight)`; weights sum to 1 after reading.
    pub influences: Vec<(usize, f64)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SkeletoolSkin {
    pub bones: Vec<String>,
    pub rows: Vec<SkinRow>,
}

/// What reading had to fix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SkinRepairs {
    /// Rows whose weight tokens carried the glued vertex id.
    pub glued_ids: usize,
    /// Rows divided by their sum.
    pub renormalized: usize,
}

/// How a bone name of a skin file finds the joint that drives it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum BoneRule {
    /// The last joint whose name up to its first `_` equals the bone (`Spine` -> `Spine_rx`).
    #[default]
    Stem,
    /// The last joint whose name starts with the bone, as the original C++ tools match
    /// (`LeftForeArm` -> `LeftForeArmRoll_rx`).
    Prefix,
}

impl BoneRule {
    pub fn matches(self, bone: &str, joint: &str) -> bool {
        match self {
            BoneRule::Stem => joint.split('_').next() == Some(bone),
            BoneRule::Prefix => joint.starts_with(bone),
        }
    }

    /// The joint of `bone` under this rule, if any.
    pub fn resolve(self, bone: &str, skeleton: &SkeletoolSkeleton) -> Option<usize> {
        skeleton.joints.iter().rposition(|j| self.matches(bone, &j.name))
    }
}

/// A bone that the two rules map to different joints.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RuleDifference {
    pub bone: String,
    pub stem: Option<String>,
    pub prefix: Option<String>,
}

/// The bones that [`BoneRule::Stem`] and [`BoneRule::Prefix`] map differently.
pub fn rule_differences(bones: &[String], skeleton: &SkeletoolSkeleton) -> Vec<RuleDifference> {
    let name = |j: Option<usize>| j.map(|j| skeleton.joints[j].name.clone());
    bones
        .iter()
        .filter_map(|bone| {
            let stem = name(BoneRule::Stem.resolve(bone, skeleton));
            let prefix = name(BoneRule::Prefix.resolve(bone, skeleton));
            (stem != prefix).then(|| RuleDifference { bone: bone.clone(), stem, prefix })
        })
        .collect()
}

impl SkeletoolSkin {
    /// Reads a skin, repairing glued ids and renormalising rows (with counted warnings).
    pub fn read(file: &Path) -> Result<(SkeletoolSkin, SkinRepairs), SkeletoolError> {
        let (skin, repairs) = Self::parse(file, &read_text(file)?)?;
        if repairs.glued_ids > 0 {
            tracing::warn!(
                "{}: {} vertex rows carried their vertex id glued to their weights; the ids were stripped",
                file.display(),
                repairs.glued_ids
            );
        }
        if repairs.renormalized > 0 {
            tracing::warn!(
                "{}: {} vertex rows had weights that do not sum to 1; they were divided by their sum",
                file.display(),
                repairs.renormalized
            );
        }
        Ok((skin, repairs))
    }

    pub fn parse(file: &Path, text: &str) -> Result<(SkeletoolSkin, SkinRepairs), SkeletoolError> {
        let mut lines = Lines::new(file, text);
        lines.header(SKIN_HEADER)?;
        let mut f = lines.next("`bones:`")?;
        if f.word("`bones:`")? != "bones:" {
            return Err(SkeletoolError::syntax(file, f.line, "`bones:`", f.quoted()));
        }
        // The names follow on the same line or on the next one.
        if f.remaining() == 0 {
            f = lines.next("a line of bone names")?;
        }
        let mut bones = Vec::new();
        while f.remaining() > 0 {
            bones.push(f.word("a bone name")?.to_string());
        }
        lines.label("vertex weights:")?;
        let mut rows = Vec::new();
        let mut repairs = SkinRepairs::default();
        let mut seen = std::collections::HashMap::new();
        while !lines.is_done() {
            let mut f = lines.next("a vertex row")?;
            let vertex: usize = f.parse("a vertex id")?;
            if let Some(first) = seen.insert(vertex, f.line) {
                return Err(f.error(format!("vertex {vertex} has a second row (first on line {first})")));
            }
            if f.remaining() == 0 || f.remaining() % 2 != 0 {
                return Err(SkeletoolError::syntax(
                    file,
                    f.line,
                    "pairs `bone_index weight` after the vertex id",
                    format!("{} fields", f.remaining()),
                ));
            }
            let mut bone_indices = Vec::new();
            let mut tokens = Vec::new();
            while f.remaining() > 0 {
                let bone: usize = f.parse("a bone index")?;
                if bone >= bones.len() {
                    return Err(SkeletoolError::syntax(
                        file,
                        f.line,
                        format!("a bone index below {} (the number of bones)", bones.len()),
                        bone,
                    ));
                }
                bone_indices.push(bone);
                tokens.push(f.word("a weight")?);
            }
            let mut weights = Vec::with_capacity(tokens.len());
            for token in &tokens {
                match token.parse::<f64>() {
                    Ok(w) if w.is_finite() && w >= 0.0 => weights.push(w),
                    _ => return Err(SkeletoolError::syntax(file, f.line, "a weight >= 0", format!("`{token}`"))),
                }
            }
            // The id is glued when stripping it brings the row closer to a sum of 1 (small
            // ids with six decimals change the sum by less than the tolerance, still a wrong weight).
            let naive: f64 = weights.iter().sum();
            if let Some(repaired) = strip_glued_id(&tokens, vertex) {
                let stripped: f64 = repaired.iter().sum();
                if (stripped - 1.0).abs() < (naive - 1.0).abs() {
                    weights = repaired;
                    repairs.glued_ids += 1;
                }
            }
            let sum: f64 = weights.iter().sum();
            if sum <= 0.0 {
                return Err(f.error(format!("vertex {vertex} has no positive weight")));
            }
            if (sum - 1.0).abs() > SUM_TOLERANCE {
                repairs.renormalized += 1;
            }
            weights.iter_mut().for_each(|w| *w /= sum);
            rows.push(SkinRow { vertex, influences: bone_indices.into_iter().zip(weights).collect() });
        }
        Ok((SkeletoolSkin { bones, rows }, repairs))
    }

    /// The text of the skin. With `glue_ids`, weights are written with six decimals and every
    /// weight but the last of a row carries the vertex id, as released files do.
    pub fn to_text(&self, glue_ids: bool) -> String {
        let mut s = String::new();
        writeln!(s, "{SKIN_HEADER}").unwrap();
        writeln!(s, "bones:").unwrap();
        writeln!(s, "{}", self.bones.join(" ")).unwrap();
        writeln!(s, "vertex weights:").unwrap();
        for row in &self.rows {
            write!(s, "{}", row.vertex).unwrap();
            for (k, &(bone, weight)) in row.influences.iter().enumerate() {
                let last = k + 1 == row.influences.len();
                match (glue_ids, last) {
                    (true, false) => write!(s, " {bone} {weight:.6}{}", row.vertex).unwrap(),
                    (true, true) => write!(s, " {bone} {weight:.6}").unwrap(),
                    (false, _) => write!(s, " {bone} {weight}").unwrap(),
                }
            }
            writeln!(s).unwrap();
        }
        s
    }

    pub fn write(&self, file: &Path, glue_ids: bool) -> Result<(), SkeletoolError> {
        write_text(file, &self.to_text(glue_ids))
    }

    /// The joint of every bone under `rule`; a bone no joint matches is an error.
    pub fn bone_joints(
        &self,
        file: &Path,
        skeleton: &SkeletoolSkeleton,
        rule: BoneRule,
    ) -> Result<Vec<usize>, SkeletoolError> {
        self.bones
            .iter()
            .map(|bone| {
                rule.resolve(bone, skeleton).ok_or_else(|| {
                    SkeletoolError::file(
                        file,
                        format!("bone `{bone}` matches no joint of the skeleton ({rule:?} rule)"),
                    )
                })
            })
            .collect()
    }
}

/// The weights of a row with the vertex id stripped from every token but the last, if every
/// such token ends with it and the stripped row sums to 1.
fn strip_glued_id(tokens: &[&str], vertex: usize) -> Option<Vec<f64>> {
    let id = vertex.to_string();
    let mut weights = Vec::with_capacity(tokens.len());
    for (k, token) in tokens.iter().enumerate() {
        let text = if k + 1 < tokens.len() {
            let stripped = token.strip_suffix(id.as_str())?;
            // What remains must still have digits after its decimal point.
            let (_, decimals) = stripped.split_once('.')?;
            if decimals.is_empty() {
                return None;
            }
            stripped
        } else {
            token
        };
        weights.push(text.parse::<f64>().ok()?);
    }
    let sum: f64 = weights.iter().sum();
    ((sum - 1.0).abs() <= SUM_TOLERANCE).then_some(weights)
}
