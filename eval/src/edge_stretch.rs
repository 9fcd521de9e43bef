//! How far posing stretches a mesh's edges against their canonical lengths. Skinning that
//! tears a garment (neighbouring skirt vertices sent to different legs) shows as edges several
//! times their rest length, which the surface distances hardly see: the torn strip lies close to
//! some surface. The statistics are over every edge of every test frame.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use vinecs::TriMesh;
use vinecs::topology::edges;

/// Canonical edges shorter than this (metres) carry no ratio (decimation leaves none; a
/// capture's own template may).
const MIN_EDGE_LENGTH: f32 = 1e-7;

/// Percentile and maximum of the posed / canonical edge-length ratio (1 = unstretched).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeStretch {
    pub p99: f64,
    pub max: f64,
}

/// Collects the ratios of one mesh over several posed frames.
#[derive(Clone, Debug)]
pub struct EdgeStretchAccumulator {
    /// Each measured edge with its canonical length.
    edges: Vec<((u32, u32), f32)>,
    ratios: Vec<f32>,
}

impl EdgeStretchAccumulator {
    /// Over every edge of `canonical`.
    pub fn new(canonical: &TriMesh) -> EdgeStretchAccumulator {
        EdgeStretchAccumulator::within(canonical, None)
    }

    /// Over the edges of `canonical` whose both ends are in `vertices` (every edge with `None`).
    pub fn within(canonical: &TriMesh, vertices: Option<&[bool]>) -> EdgeStretchAccumulator {
        let inside = |v: u32| vertices.is_none_or(|set| set[v as usize]);
        let edges = edges(canonical)
            .into_iter()
            .filter(|&(a, b)| inside(a) && inside(b))
            .map(|(a, b)| ((a, b), canonical.positions[a as usize].distance(canonical.positions[b as usize])))
            .filter(|&(_, rest)| rest >= MIN_EDGE_LENGTH)
            .collect();
        EdgeStretchAccumulator { edges, ratios: Vec::new() }
    }

    /// Adds the ratios of `posed` (the canonical mesh's vertices in a frame's pose).
    pub fn add(&mut self, posed: &[Vec3]) {
        for &((a, b), rest) in &self.edges {
            self.ratios.push(posed[a as usize].distance(posed[b as usize]) / rest);
        }
    }

    /// `None` before any frame (or for a mesh without edges).
    pub fn finish(&self) -> Option<EdgeStretch> {
        if self.ratios.is_empty() {
            return None;
        }
        let mut sorted = self.ratios.clone();
        sorted.sort_unstable_by(f32::total_cmp);
        // Nearest rank: the smallest ratio that at least 99% of the ratios do not exceed.
        let rank = ((0.99 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
        Some(EdgeStretch { p99: sorted[rank - 1] as f64, max: sorted[sorted.len() - 1] as f64 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratios_follow_the_posed_edges() {
        // An octahedron: 6 vertices, 12 edges of length sqrt(2).
        let positions = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
        let faces = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        let mesh = TriMesh::new(positions, faces);
        let mut stretch = EdgeStretchAccumulator::new(&mesh);
        assert_eq!(stretch.finish(), None);
        // A rigid motion stretches nothing.
        let moved: Vec<Vec3> = mesh.positions.iter().map(|p| glam::Quat::from_rotation_z(0.7) * *p + Vec3::X).collect();
        stretch.add(&moved);
        let rigid = stretch.finish().unwrap();
        assert!((rigid.p99 - 1.0).abs() < 1e-5 && (rigid.max - 1.0).abs() < 1e-5, "{rigid:?}");
        // Pulling one vertex away stretches only its edges, to their new lengths.
        let mut torn = mesh.positions.clone();
        torn[0] *= 4.0;
        stretch.add(&torn);
        let both = stretch.finish().unwrap();
        let expected = torn[0].distance(torn[2]) / mesh.positions[0].distance(mesh.positions[2]);
        assert!((both.max - expected as f64).abs() < 1e-5, "{both:?} against {expected}");
        // 4 of the 24 ratios exceed 1: the 99th percentile is the largest.
        assert_eq!(both.p99, both.max);
        // Within the vertices other than the pulled one nothing stretches.
        let mut others = EdgeStretchAccumulator::within(&mesh, Some(&[false, true, true, true, true, true]));
        others.add(&torn);
        assert_eq!(others.finish().unwrap().max, 1.0);
        assert_eq!(EdgeStretchAccumulator::within(&mesh, Some(&[false; 6])).finish(), None);
    }
}
