//! Multi-resolution evaluation: the capture's template re-decimated (or subdivided, then
//! decimated) to another vertex count, its initial weights carried over from the run's
//! template at the closest surface point (barycentric), and the run's skinning queried at
//! the new vertices without retraining.

use serde::{Deserialize, Serialize};
use vinecs_datasets::Capture;
use vinecs_train::data::frame_pose;
use vinecs_train::model::{QueryPoints, Skinning};

use vinecs_train::loaded_run::{LoadedRun, template_at};

use crate::evaluate::ground_truth;
use crate::metrics::{SAMPLES_PER_SQUARE_METRE, SurfaceMetrics, compare, sample_surface};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ResolutionResult {
    /// Vertex count relative to the run's template.
    pub factor: f32,
    pub vertices: usize,
    pub initial: SurfaceMetrics,
    pub run: SurfaceMetrics,
}

/// Metrics of the run's skinning at `factor` times its template's vertex count, over all test
/// frames; `None` for per-vertex models (the `static` variant), which have no value between
/// their vertices.
pub fn evaluate_resolution(
    capture: &Capture,
    run: &LoadedRun,
    factor: f32,
) -> anyhow::Result<Option<ResolutionResult>> {
    if matches!(run.model.skinning, Skinning::Static(_)) {
        return Ok(None);
    }
    let target = ((run.character.template.vertex_count() as f32 * factor).round() as usize).max(100);
    let mesh = template_at(capture, target)?;
    let weights = run.initial_weights_at(&mesh.positions)?;
    let points = QueryPoints::new(
        &mesh.positions,
        &weights,
        run.character.joints,
        &run.model.spec.skin_net.encoding,
        &run.device,
    );
    let (mut initial, mut ours) = (Vec::new(), Vec::new());
    for &frame in &capture.subject.test {
        let gt = ground_truth(capture, frame)?;
        let pose = frame_pose(capture, frame, capture.pose(frame).expect("test frames have poses"));
        let by_initial =
            mesh.with_positions(vinecs::lbs::linear_blend_skinning(&mesh.positions, &weights, &pose.affines));
        let by_run = mesh.with_positions(run.pose_points(&points, &pose));
        for (posed, out) in [(by_initial, &mut initial), (by_run, &mut ours)] {
            let samples = sample_surface(&posed, SAMPLES_PER_SQUARE_METRE, 1_000_000 + frame as u64);
            out.push(compare(&posed, &samples, &gt.query, &gt.samples)?);
        }
    }
    Ok(Some(ResolutionResult {
        factor,
        vertices: mesh.vertex_count(),
        initial: SurfaceMetrics::mean(&initial),
        run: SurfaceMetrics::mean(&ours),
    }))
}
