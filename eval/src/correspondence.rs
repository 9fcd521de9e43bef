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
        if ground_truth.len() != self.prepared_index.len() || self.prepared_index.is_empty() {
            return None;
        }
        let sum: f64 =
            self.prepared_index.iter().zip(ground_truth).map(|(&i, g)| f64::from(posed[i].distance(*g))).sum();
        Some(100.0 * sum / ground_truth.len() as f64)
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
        // A decimated template lost Y.
        assert!(Correspondence::between(&capture, &[Vec3::ZERO, Vec3::X]).is_none());
    }
}
