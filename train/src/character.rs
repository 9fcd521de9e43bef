//! The prepared character as training and evaluation read it back from a run directory
//! (`RUN/character/`, written by [`crate::prepare::PreparedCharacter::write`]).

use std::path::{Path, PathBuf};

use vinecs::TriMesh;
use vinecs_datasets::Capture;

use crate::character_dir::CharacterDir;
use crate::prepare::{CharacterSummary, PrepareError, UNLABELLED, read_template};

/// Template, initial weights and regulariser sets, at the template's resolution.
#[derive(Clone, Debug)]
pub struct TrainingCharacter {
    pub template: TriMesh,
    pub joints: usize,
    /// Initial (bone-heat) weights `[N, J]`.
    pub weights: Vec<f32>,
    /// Rigid skin set R of Eq. 9.
    pub rigid: Vec<bool>,
    /// Parsing label id per vertex (names in `summary.labels`; `UNLABELLED` when unknown).
    pub labels: Vec<u8>,
    /// Geodesic distances `[J][N]` of Eq. 8.
    pub geodesic: Vec<Vec<f32>>,
    pub max_geodesic: f32,
    pub summary: CharacterSummary,
}

#[derive(Debug, thiserror::Error)]
pub enum CharacterError {
    #[error(transparent)]
    Prepare(#[from] PrepareError),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

fn file_error(path: &Path, message: impl Into<String>) -> CharacterError {
    CharacterError::File { path: path.to_path_buf(), message: message.into() }
}

fn read_npy<T: npyz::Deserialize>(path: &Path, shape: &[u64]) -> Result<Vec<T>, CharacterError> {
    let bytes = std::fs::read(path).map_err(|e| file_error(path, format!("cannot read: {e}")))?;
    let file = vinecs_datasets::weights_file::open_npy(&bytes).map_err(|e| file_error(path, e))?;
    if file.shape() != shape {
        return Err(file_error(path, format!("expected shape {shape:?}, found {:?}", file.shape())));
    }
    file.into_vec::<T>().map_err(|e| file_error(path, format!("unexpected element type: {e}")))
}

/// `dir/character.json`.
pub fn read_summary(dir: &Path) -> Result<CharacterSummary, CharacterError> {
    let path = CharacterDir::new(dir).summary();
    let text = std::fs::read_to_string(&path).map_err(|e| file_error(&path, format!("cannot read: {e}")))?;
    serde_json::from_str(vinecs_datasets::error::without_byte_order_mark(&text))
        .map_err(|e| file_error(&path, format!("invalid: {e}")))
}

/// `capture` as the character in `dir` was prepared from it: in the canonical frame the
/// character is in (a capture without a template may have had another frame chosen for it,
/// [`crate::prepare::settle_canonical_frame`], and everything that poses the character must
/// start from that frame) and with its masks keyed as they were.
pub fn open_as_prepared(capture: Capture, dir: &Path) -> Result<Capture, CharacterError> {
    let summary = read_summary(dir)?;
    // Characters of earlier builds recorded the keying among their options.
    let capture = match summary.key.or(summary.options.recorded_key) {
        Some(key) if !capture.has_masks => capture.with_key_options(key),
        _ => capture,
    };
    match summary.canonical_frame {
        Some(frame) => character_frame(capture, frame, &CharacterDir::new(dir).summary()),
        None => Ok(capture),
    }
}

/// `capture` in the canonical frame `frame` recorded in the `character.json` at `path`.
fn character_frame(capture: Capture, frame: u32, path: &Path) -> Result<Capture, CharacterError> {
    if frame == capture.subject.canonical_frame {
        return Ok(capture);
    }
    if capture.template_path().exists() {
        return Err(file_error(
            path,
            format!(
                "canonical_frame: the character is in the pose of frame {frame}, but the capture's template ({}) is in that of its canonical frame {}",
                capture.template_path().display(),
                capture.subject.canonical_frame
            ),
        ));
    }
    if capture.pose(frame).is_none() {
        return Err(file_error(
            path,
            format!("canonical_frame: frame {frame} is not in {}", capture.root.join("motion.json").display()),
        ));
    }
    capture.with_canonical_frame(frame).map_err(|e| file_error(path, format!("canonical_frame: {e}")))
}

/// An error unless the character (its `character.json` at `path`) is in the pose of
/// `capture`'s canonical frame.
pub fn check_character_frame(capture: &Capture, summary: &CharacterSummary, path: &Path) -> Result<(), CharacterError> {
    match summary.canonical_frame {
        Some(frame) if frame != capture.subject.canonical_frame => Err(file_error(
            path,
            format!(
                "canonical_frame: the character is in the pose of frame {frame}, but the capture is opened with canonical frame {} (runs whose templates were reconstructed from different frames cannot be evaluated together)",
                capture.subject.canonical_frame
            ),
        )),
        _ => Ok(()),
    }
}

impl TrainingCharacter {
    /// The vertices whose parsing label is `name`, or `None` when no vertex has it.
    pub fn vertices_labelled(&self, name: &str) -> Option<Vec<bool>> {
        let id = self.summary.labels.iter().position(|l| l == name)? as u8;
        let labelled: Vec<bool> = self.labels.iter().map(|&l| l == id).collect();
        labelled.contains(&true).then_some(labelled)
    }

    /// Reads `dir`; `joints` is the capture skeleton's joint count, which every file must match.
    pub fn read(dir: &Path, joints: usize) -> Result<TrainingCharacter, CharacterError> {
        let files = CharacterDir::new(dir);
        let summary_path = files.summary();
        let summary = read_summary(dir)?;
        if summary.joints.len() != joints {
            return Err(file_error(
                &summary_path,
                format!("the character has {} joints, the capture's skeleton {joints}", summary.joints.len()),
            ));
        }
        let template = read_template(dir)?;
        let n = template.vertex_count() as u64;
        let j = joints as u64;
        let weights_path = files.weights();
        let weights = vinecs_datasets::weights_file::read_weights(&weights_path, n as usize, joints)
            .map_err(PrepareError::from)?;
        let rigid: Vec<u8> = read_npy(&files.rigid(), &[n])?;
        let labels_path = files.labels();
        let labels: Vec<u8> = read_npy(&labels_path, &[n])?;
        let label_count = summary.labels.len();
        if let Some(v) = labels.iter().position(|&l| l != UNLABELLED && l as usize >= label_count) {
            return Err(file_error(
                &labels_path,
                format!(
                    "vertex {v} has label {}; expected one of the {label_count} labels of {} or {UNLABELLED}",
                    labels[v],
                    summary_path.display()
                ),
            ));
        }
        let geodesic_path = files.geodesic();
        let geodesic: Vec<f32> = read_npy(&geodesic_path, &[j, n])?;
        if let Some(k) = geodesic.iter().position(|d| !d.is_finite() || *d < 0.0) {
            return Err(file_error(
                &geodesic_path,
                format!(
                    "distance {} (joint {}, vertex {}) is {}; expected finite distances",
                    k,
                    k / n as usize,
                    k % n as usize,
                    geodesic[k]
                ),
            ));
        }
        Ok(TrainingCharacter {
            template,
            joints,
            weights,
            rigid: rigid.into_iter().map(|r| r != 0).collect(),
            labels,
            geodesic: geodesic.chunks(n as usize).map(|c| c.to_vec()).collect(),
            max_geodesic: summary.max_geodesic,
            summary,
        })
    }
}
