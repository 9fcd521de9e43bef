//! How much a run's learned weights change with the pose: a run whose weights are the same in
//! every test frame is, whatever its network, static skinning. Chamfer alone cannot tell a
//! pose-dependent field from a well-fitted static one, so `eval` reports this beside it.

use vinecs_train::data::FramePose;

use vinecs_train::loaded_run::LoadedRun;

/// [`weight_spread`] of the run's weights at its template vertices over `frames`.
pub fn pose_dependence(run: &LoadedRun, frames: &[FramePose]) -> f64 {
    let per_frame: Vec<Vec<f32>> = frames.iter().map(|pose| run.weights(pose)).collect();
    weight_spread(&per_frame, run.character.template.vertex_count())
}

/// Mean over frames and `vertices` of the total-variation distance
/// `1/2 sum_j |W_j(x, theta_f) - mean_f W_j(x, theta_f)|` between a vertex's weights in a
/// frame and their mean over the frames: the fraction of a vertex's weight that moves with
/// the pose, 0 for static weights, at most 1. `per_frame` holds `[N, J]` per frame.
pub fn weight_spread(per_frame: &[Vec<f32>], vertices: usize) -> f64 {
    let Some(first) = per_frame.first() else { return 0.0 };
    let frames = per_frame.len() as f64;
    let mut mean = vec![0.0f64; first.len()];
    for weights in per_frame {
        for (m, &w) in mean.iter_mut().zip(weights) {
            *m += w as f64 / frames;
        }
    }
    let total: f64 = per_frame.iter().flat_map(|w| w.iter().zip(&mean).map(|(&w, &m)| (w as f64 - m).abs())).sum();
    0.5 * total / (frames * vertices.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::weight_spread;

    #[test]
    fn static_weights_spread_zero_and_a_vertex_swapping_joints_moves_half_its_weight() {
        let rest = vec![1.0, 0.0, 0.5, 0.5];
        assert_eq!(weight_spread(&[rest.clone(), rest.clone(), rest.clone()], 2), 0.0);
        // Vertex 0 goes from joint 0 to joint 1 and back: half its weight is away from the
        // mean [0.5, 0.5] in every frame; vertex 1 does not move.
        let swapped = vec![0.0, 1.0, 0.5, 0.5];
        let spread = weight_spread(&[rest, swapped], 2);
        assert!((spread - 0.25).abs() < 1e-12, "{spread}");
    }
}
