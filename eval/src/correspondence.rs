//! Vertex error: where a capture's ground-truth meshes have its template's vertices in the
//! template's order (a generated capture's do), the posed template can be compared vertex by
//! vertex, which also sees what surface distances cannot: a vertex sliding along the surface
//! (texture swimming in an engine) costs Chamfer nothing.

use std::collections::HashMap;

use glam::Vec3;

/// The run's template vertex that each capture template vertex became (the prepared template
/// welds seams, so several capture vertices can share one).
#[derive(Clone)]
pub struct Correspondence {
    prepared_index: Vec<usize>,
}

impl Correspondence {
    /// `None` when some capture template vertex is not at a vertex of the prepared template
    /// (a decimated template, or a run prepared from another template).
    pub fn between(capture_template: &[Vec3], prepared: &[Vec3]) -> Option<Correspondence> {
        let key = |p: &Vec3| p.to_array().map(f32::to_bits);
        let index: HashMap<[u32; 3], usize> = prepared.iter().enumerate().map(|(i, p)| (key(p), i)).collect();
        let prepared_index = capture_template.iter().map(|p| index.get(&key(p)).copied()).collect::<Option<_>>()?;
        Some(Correspondence { prepared_index })
    }

    /// Mean distance (cm) between each capture template vertex posed through the prepared
    /// template (`posed`, the prepared vertices) and the same vertex of a ground-truth mesh;
    /// `None` when the mesh has another vertex count (a scan, not a posed template).
    pub fn vertex_error_cm(&self, posed: &[Vec3], ground_truth: &[Vec3]) -> Option<f64> {
        self.vertex_error_cm_within(posed, ground_truth, None)
    }

    /// The same over the capture vertices whose prepared vertex is in `subset` (every vertex
    /// with `None`); `None` also when no vertex is.
    pub fn vertex_error_cm_within(
        &self,
        posed: &[Vec3],
        ground_truth: &[Vec3],
        subset: Option<&[bool]>,
    ) -> Option<f64> {
        if ground_truth.len() != self.prepared_index.len() {
            return None;
        }
        let (sum, count) = self
            .prepared_index
            .iter()
            .zip(ground_truth)
            .filter(|&(&i, _)| subset.is_none_or(|s| s[i]))
            .fold((0.0, 0usize), |(sum, count), (&i, g)| (sum + f64::from(posed[i].distance(*g)), count + 1));
        (count > 0).then(|| 100.0 * sum / count as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welded_vertices_are_followed_and_decimated_ones_refused() {
        let capture = [Vec3::ZERO, Vec3::X, Vec3::X, Vec3::Y];
        // Welded (the two copies of X became one vertex) and reordered.
        let prepared = [Vec3::Y, Vec3::X, Vec3::ZERO];
        let correspondence = Correspondence::between(&capture, &prepared).unwrap();
        let posed: Vec<Vec3> = prepared.iter().map(|p| *p + Vec3::Z * 0.01).collect();
        let truth: Vec<Vec3> = capture.to_vec();
        let error = correspondence.vertex_error_cm(&posed, &truth).unwrap();
        assert!((error - 1.0).abs() < 1e-5, "{error}");
        assert_eq!(correspondence.vertex_error_cm(&posed, &truth[..3]), None);
        // Over the prepared vertex X alone (the two capture copies of it), moved twice as far.
        let mut moved = posed.clone();
        moved[1] += Vec3::Z * 0.01;
        let within = correspondence.vertex_error_cm_within(&moved, &truth, Some(&[false, true, false])).unwrap();
        assert!((within - 2.0).abs() < 1e-5, "{within}");
        assert_eq!(correspondence.vertex_error_cm_within(&moved, &truth, Some(&[false; 3])), None);
        // A decimated template lost Y.
        assert!(Correspondence::between(&capture, &[Vec3::ZERO, Vec3::X]).is_none());
    }
}
