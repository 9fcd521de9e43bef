//! Posing a run's character on the capture's test frames and measuring it against the
//! ground-truth surfaces, with the initial (bone-heat) weights as the baseline row.

use std::collections::BTreeMap;
use std::path::Path;

use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use vinecs::closest_point::SurfaceQuery;
use vinecs::{Pose, TriMesh};
use vinecs_datasets::Capture;
use vinecs_train::data::{FramePose, frame_pose};
use vinecs_train::loaded_run::LoadedRun;

use crate::correspondence::Correspondence;
use crate::edge_stretch::{EdgeStretch, EdgeStretchAccumulator};
use crate::metrics::{SAMPLES_PER_SQUARE_METRE, SurfaceMetrics, compare, sample_surface};
use crate::pose_dependence::pose_dependence;

/// Metrics of one method on one frame, and its per-vertex distances to the ground truth.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FrameResult {
    pub frame: u32,
    pub method: String,
    pub metrics: SurfaceMetrics,
    /// Mean distance (cm) between each template vertex and the same vertex of the ground
    /// truth, where the ground truth has the template's vertices ([`Correspondence`]).
    pub vertex_error: Option<f64>,
    /// The same over the template vertices labelled [`CLOTHING`], where the character has any.
    #[serde(default)]
    pub clothing_vertex_error: Option<f64>,
}

pub struct Evaluation {
    pub frames: Vec<u32>,
    /// The rows' names, in order: [`INITIAL`], one per run, then the reference weights' if any.
    pub methods: Vec<String>,
    /// The name of the first evaluated run's row (of this evaluation; [`Evaluation::append`]
    /// keeps it).
    pub first_run: String,
    pub per_frame: Vec<FrameResult>,
    /// Per method and test frame, the per-vertex distances (cm) of its posed template to the
    /// ground truth (the error maps of Fig. 5).
    pub surface_distances: Vec<(String, u32, Vec<f32>)>,
    /// Per run, how much its weights change over the test frames ([`pose_dependence`]).
    pub pose_dependence: BTreeMap<String, f64>,
    /// Per method, how far its posed template stretches its edges over the test frames.
    pub edge_stretch: BTreeMap<String, EdgeStretch>,
    /// The same over the edges within the parsing label [`CLOTHING`], where the characters
    /// have it: a garment's tear is a small part of the whole mesh.
    pub clothing_edge_stretch: BTreeMap<String, EdgeStretch>,
    /// The same of the ground truth against the capture's template, where the ground truth has
    /// the template's vertices: what the true motion stretches (a cloth-simulated garment
    /// hardly; a volume-preserving twist a little).
    pub ground_truth_edge_stretch: Option<EdgeStretch>,
}

/// The ground truth of a test frame: its mesh, samples and query structure.
pub struct GroundTruth {
    pub mesh: TriMesh,
    pub samples: Vec<Vec3>,
    pub query: SurfaceQuery,
}

pub fn ground_truth(capture: &Capture, frame: u32) -> anyhow::Result<GroundTruth> {
    let mesh = capture.gt(frame)?.ok_or_else(|| {
        let stem = capture.root.join("gt").join(format!("{frame:06}"));
        anyhow::anyhow!(
            "{}.ply (or .obj): missing ground-truth mesh for test frame {frame}; evaluation needs one per test frame",
            stem.display()
        )
    })?;
    let samples = sample_surface(&mesh, SAMPLES_PER_SQUARE_METRE, frame as u64);
    let query = SurfaceQuery::new(&mesh)?;
    Ok(GroundTruth { mesh, samples, query })
}

/// Fixed weights at the first run's template vertices, evaluated as a reference row (LBS
/// with, for example, a generated character's own weights).
pub struct ReferenceWeights {
    pub name: String,
    /// `[N, J]` at the first run's template vertices.
    pub weights: Vec<f32>,
}

impl ReferenceWeights {
    /// Weights `[V, J]` on the capture template's vertices (`.npy`), carried to `run`'s
    /// prepared template by closest surface point.
    pub fn read(path: &Path, capture: &Capture, run: &LoadedRun) -> anyhow::Result<ReferenceWeights> {
        let template = capture.template()?.ok_or_else(|| {
            anyhow::anyhow!(
                "{}: --weights needs the capture's template, whose vertices the weights belong to",
                capture.template_path().display()
            )
        })?;
        let j = run.character.joints;
        let weights =
            vinecs_datasets::weights_file::read_weights_onto(path, &template, j, &run.character.template.positions)?;
        Ok(ReferenceWeights { name: "LBS, given weights".to_string(), weights })
    }
}

/// What a row is measured by beyond the surface distances, which depends on the template it
/// poses: its vertices against the ground truth's, its clothing, its edges.
#[derive(Clone)]
struct TemplateScoring {
    correspondence: Option<Correspondence>,
    clothing: Option<Vec<bool>>,
    stretch: EdgeStretchAccumulator,
    clothing_stretch: Option<EdgeStretchAccumulator>,
}

impl TemplateScoring {
    fn new(run: &LoadedRun, capture_template: Option<&TriMesh>) -> TemplateScoring {
        let template = &run.character.template;
        let clothing = run.character.vertices_labelled(CLOTHING);
        TemplateScoring {
            correspondence: capture_template.and_then(|t| Correspondence::between(&t.positions, &template.positions)),
            clothing_stretch: clothing.as_deref().map(|c| EdgeStretchAccumulator::within(template, Some(c))),
            clothing,
            stretch: EdgeStretchAccumulator::new(template),
        }
    }

    /// Adds a frame's posed template to the edge stretch; returns its vertex error over every
    /// vertex and over the clothing, where the ground truth has the capture template's vertices.
    fn add(&mut self, posed: &[Vec3], ground_truth: &[Vec3]) -> (Option<f64>, Option<f64>) {
        self.stretch.add(posed);
        if let Some(stretch) = self.clothing_stretch.as_mut() {
            stretch.add(posed);
        }
        let Some(correspondence) = &self.correspondence else { return (None, None) };
        let clothing =
            self.clothing.as_deref().and_then(|c| correspondence.vertex_error_cm_within(posed, ground_truth, Some(c)));
        (correspondence.vertex_error_cm(posed, ground_truth), clothing)
    }
}

/// Test poses fitted to the images (`vinecs_train::test_pose_fitting`), per method: those
/// fitted with the initial weights and those fitted with each run's skinning.
pub struct FittedTestPoses {
    pub initial: BTreeMap<u32, Pose>,
    /// One map per run, in the order of the runs.
    pub runs: Vec<BTreeMap<u32, Pose>>,
}

/// What the rows of the methods scored with fitted test poses are called after the method.
pub const FITTED_SUFFIX: &str = ", fitted test poses";

/// How a row's skinning poses a template.
enum Skinning<'r> {
    /// The first run's template with its initial weights.
    Initial(&'r LoadedRun),
    /// A run's own skinning.
    Run(&'r LoadedRun),
    /// Fixed weights on the first run's template, in the capture's test poses.
    Reference(&'r LoadedRun, &'r ReferenceWeights),
}

/// One row of an evaluation: its name, how it poses its template and in which poses, and
/// what it is measured by besides the surface distances.
struct Method<'r> {
    name: String,
    skinning: Skinning<'r>,
    /// The test poses fitted for this method, which it is scored in instead of the capture's.
    fitted: Option<&'r BTreeMap<u32, Pose>>,
    scoring: TemplateScoring,
}

impl Method<'_> {
    /// The method's template posed at test frame `frame` (`tracked`: the capture's pose).
    fn posed(&self, capture: &Capture, frame: u32, tracked: &FramePose) -> anyhow::Result<TriMesh> {
        let pose = match self.fitted {
            Some(poses) => {
                let pose = poses.get(&frame).ok_or_else(|| anyhow::anyhow!("test frame {frame}: no fitted pose"))?;
                frame_pose(capture, frame, pose)
            }
            None => tracked.clone(),
        };
        Ok(match self.skinning {
            Skinning::Initial(run) => run.character.template.with_positions(run.pose_initial(&pose)),
            Skinning::Run(run) => run.character.template.with_positions(run.pose(&pose)),
            Skinning::Reference(run, reference) => {
                let template = &run.character.template;
                template.with_positions(vinecs::lbs::linear_blend_skinning(
                    &template.positions,
                    &reference.weights,
                    &pose.affines,
                ))
            }
        })
    }
}

/// The rows of an evaluation of `runs` and `reference`, in order: the initial weights (on the
/// first run's template), each run, the reference weights; named with [`FITTED_SUFFIX`] when
/// scored in `fitted` poses (then without the reference row).
fn methods<'r>(
    capture_template: Option<&TriMesh>,
    runs: &'r [LoadedRun],
    reference: Option<&'r ReferenceWeights>,
    fitted: Option<&'r FittedTestPoses>,
) -> anyhow::Result<Vec<Method<'r>>> {
    if let Some(fitted) = fitted {
        anyhow::ensure!(
            fitted.runs.len() == runs.len(),
            "fitted test poses for {} runs, not {}",
            fitted.runs.len(),
            runs.len()
        );
    }
    let suffix = if fitted.is_some() { FITTED_SUFFIX } else { "" };
    // Initial and reference weights pose the first run's template.
    let first = TemplateScoring::new(&runs[0], capture_template);
    let mut methods = vec![Method {
        name: format!("{INITIAL}{suffix}"),
        skinning: Skinning::Initial(&runs[0]),
        fitted: fitted.map(|f| &f.initial),
        scoring: first.clone(),
    }];
    for (k, run) in runs.iter().enumerate() {
        let mut name = format!("{}{suffix}", run.name);
        if methods.iter().any(|m| m.name == name) {
            name = format!("{name} ({})", run.dir.display());
        }
        let scoring = if k == 0 { first.clone() } else { TemplateScoring::new(run, capture_template) };
        methods.push(Method { name, skinning: Skinning::Run(run), fitted: fitted.map(|f| &f.runs[k]), scoring });
    }
    if let (Some(reference), None) = (reference, fitted) {
        methods.push(Method {
            name: reference.name.clone(),
            skinning: Skinning::Reference(&runs[0], reference),
            fitted: None,
            scoring: first,
        });
    }
    Ok(methods)
}

/// Evaluates `runs` (the first also gives the `initial` baseline) and the `reference`
/// weights, if any (last row), on every test frame, in the capture's test poses or, with
/// `fitted`, each method in the poses fitted to its own skinning (rows named with
/// [`FITTED_SUFFIX`]; no reference row and no pose dependence, which the default rows give).
pub fn evaluate(
    capture: &Capture,
    runs: &[LoadedRun],
    reference: Option<&ReferenceWeights>,
    fitted: Option<&FittedTestPoses>,
    progress: bool,
) -> anyhow::Result<Evaluation> {
    let frames = capture.subject.test.clone();
    anyhow::ensure!(!frames.is_empty(), "{}: the test split is empty", capture.root.join("subject.json").display());
    let capture_template = capture.template()?;
    let mut methods = methods(capture_template.as_ref(), runs, reference, fitted)?;
    let bar = if progress { ProgressBar::new(frames.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("evaluating [{bar:30}] {pos}/{len} frames, ETA {eta}")?.progress_chars("=> "),
    );
    let mut ground_truth_stretch = capture_template.as_ref().map(EdgeStretchAccumulator::new);
    let poses: Vec<FramePose> = frames
        .iter()
        .map(|&frame| {
            frame_pose(
                capture,
                frame,
                capture.pose(frame).expect("the capture reader checks every split frame has a pose"),
            )
        })
        .collect();
    let mut per_frame = Vec::new();
    let mut surface_distances = Vec::new();
    for (&frame, pose) in frames.iter().zip(&poses) {
        let gt = ground_truth(capture, frame)?;
        if let Some(stretch) = ground_truth_stretch.as_mut() {
            match capture_template.as_ref() {
                Some(template) if template.vertex_count() == gt.mesh.vertex_count() => stretch.add(&gt.mesh.positions),
                _ => ground_truth_stretch = None,
            }
        }
        for method in &mut methods {
            let mesh = method.posed(capture, frame, pose)?;
            let name = &method.name;
            // A NaN vertex makes every metric NaN: refused, never reported.
            if let Some(v) = mesh.positions.iter().position(|p| !p.is_finite()) {
                anyhow::bail!(
                    "{name}: frame {frame}: vertex {v} is posed to {}; no metrics are written (damaged networks or weights, or a pose out of range)",
                    mesh.positions[v]
                );
            }
            let samples = sample_surface(&mesh, SAMPLES_PER_SQUARE_METRE, 1_000_000 + frame as u64);
            let metrics = compare(&mesh, &samples, &gt.query, &gt.samples)?;
            let (vertex_error, clothing_vertex_error) = method.scoring.add(&mesh.positions, &gt.mesh.positions);
            per_frame.push(FrameResult { frame, method: name.clone(), metrics, vertex_error, clothing_vertex_error });
            surface_distances.push((
                name.clone(),
                frame,
                gt.query.distances(&mesh.positions).into_iter().map(|d| 100.0 * d).collect(),
            ));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let pose_dependence = match fitted {
        Some(_) => BTreeMap::new(),
        None => methods
            .iter()
            .filter_map(|m| match m.skinning {
                Skinning::Run(run) => Some((m.name.clone(), pose_dependence(run, &poses))),
                _ => None,
            })
            .collect(),
    };
    let edge_stretch = methods.iter().filter_map(|m| Some((m.name.clone(), m.scoring.stretch.finish()?))).collect();
    let clothing_edge_stretch =
        methods.iter().filter_map(|m| Some((m.name.clone(), m.scoring.clothing_stretch.as_ref()?.finish()?))).collect();
    let ground_truth_edge_stretch = ground_truth_stretch.and_then(|stretch| stretch.finish());
    Ok(Evaluation {
        frames,
        first_run: methods[1].name.clone(),
        methods: methods.into_iter().map(|m| m.name).collect(),
        per_frame,
        surface_distances,
        pose_dependence,
        edge_stretch,
        clothing_edge_stretch,
        ground_truth_edge_stretch,
    })
}

/// The parsing label (DATASET.md) whose edges get a stretch of their own.
pub const CLOTHING: &str = "clothing";

/// The method name of the baseline row: the template posed with the initial weights.
pub const INITIAL: &str = "initial";

impl Evaluation {
    /// `other`'s rows (the same test frames) after this evaluation's.
    pub fn append(&mut self, other: Evaluation) {
        self.methods.extend(other.methods);
        self.per_frame.extend(other.per_frame);
        self.surface_distances.extend(other.surface_distances);
        self.pose_dependence.extend(other.pose_dependence);
        self.edge_stretch.extend(other.edge_stretch);
        self.clothing_edge_stretch.extend(other.clothing_edge_stretch);
    }

    /// The mean vertex error (cm) of `method` over the test frames, when every frame has one.
    pub fn mean_vertex_error(&self, method: &str) -> Option<f64> {
        self.mean_of(method, |r| r.vertex_error)
    }

    /// The mean clothing vertex error (cm) of `method`, when every frame has one.
    pub fn mean_clothing_vertex_error(&self, method: &str) -> Option<f64> {
        self.mean_of(method, |r| r.clothing_vertex_error)
    }

    fn mean_of(&self, method: &str, value: impl Fn(&FrameResult) -> Option<f64>) -> Option<f64> {
        let values: Option<Vec<f64>> = self.per_frame.iter().filter(|r| r.method == method).map(value).collect();
        values.filter(|e| !e.is_empty()).map(|e| e.iter().sum::<f64>() / e.len() as f64)
    }

    pub fn mean(&self, method: &str) -> SurfaceMetrics {
        let rows: Vec<SurfaceMetrics> =
            self.per_frame.iter().filter(|r| r.method == method).map(|r| r.metrics).collect();
        SurfaceMetrics::mean(&rows)
    }
}
