//! Indexed triangle meshes with optional per-vertex colours and normals.

use glam::Vec3;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    /// Per-vertex colours in [0, 1] (sRGB, as in the capture's PNGs).
    pub colors: Option<Vec<Vec3>>,
    /// Per-vertex unit normals.
    pub normals: Option<Vec<Vec3>>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    #[error("face {face} refers to vertex {index}, but the mesh has {count} vertices")]
    IndexOutOfRange { face: usize, index: u32, count: usize },
    #[error("vertex {0} has a non-finite coordinate")]
    NonFinite(usize),
    #[error("{what} has {got} entries, expected one per vertex ({expected})")]
    AttributeLength { what: &'static str, got: usize, expected: usize },
    #[error("the mesh has no triangles")]
    Empty,
}

impl TriMesh {
    pub fn new(positions: Vec<Vec3>, faces: Vec<[u32; 3]>) -> TriMesh {
        TriMesh { positions, faces, colors: None, normals: None }
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Checks indices, finiteness and attribute lengths.
    pub fn validate(&self) -> Result<(), MeshError> {
        if self.faces.is_empty() {
            return Err(MeshError::Empty);
        }
        let count = self.positions.len();
        for (face, f) in self.faces.iter().enumerate() {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= count) {
                return Err(MeshError::IndexOutOfRange { face, index, count });
            }
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite(i));
        }
        for (what, len) in
            [("colors", self.colors.as_ref().map(Vec::len)), ("normals", self.normals.as_ref().map(Vec::len))]
        {
            if let Some(got) = len.filter(|&n| n != count) {
                return Err(MeshError::AttributeLength { what, got, expected: count });
            }
        }
        Ok(())
    }

    pub fn triangle(&self, face: usize) -> [Vec3; 3] {
        self.faces[face].map(|i| self.positions[i as usize])
    }

    /// Twice-area-weighted face normals (unnormalised cross products).
    pub fn face_normals_unnormalized(&self) -> Vec<Vec3> {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                (b - a).cross(c - a)
            })
            .collect()
    }

    pub fn face_areas(&self) -> Vec<f32> {
        self.face_normals_unnormalized().iter().map(|n| 0.5 * n.length()).collect()
    }

    pub fn surface_area(&self) -> f32 {
        self.face_areas().iter().sum()
    }

    /// Area-weighted vertex normals of `positions` over this mesh's faces (so a posed copy
    /// of the vertices can reuse the topology).
    pub fn vertex_normals_of(&self, positions: &[Vec3]) -> Vec<Vec3> {
        let mut normals = vec![Vec3::ZERO; positions.len()];
        for f in &self.faces {
            let [a, b, c] = f.map(|i| positions[i as usize]);
            let n = (b - a).cross(c - a);
            for &i in f {
                normals[i as usize] += n;
            }
        }
        normals.iter().map(|n| n.normalize_or_zero()).collect()
    }

    pub fn compute_normals(&mut self) {
        self.normals = Some(self.vertex_normals_of(&self.positions));
    }

    /// Axis-aligned bounding box (min, max).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds_of(&self.positions)
    }

    /// Length of the bounding-box diagonal: the scale that ray offsets are relative to.
    pub fn diagonal(&self) -> f32 {
        let (lo, hi) = self.bounds();
        (hi - lo).length()
    }

    /// Splits every triangle into four at its edge midpoints (the surface is unchanged; the
    /// first vertices stay the original ones; colours are averaged onto the midpoints).
    pub fn subdivided(&self) -> TriMesh {
        let mut positions = self.positions.clone();
        let mut colors = self.colors.clone();
        let mut midpoint = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>, colors: &mut Option<Vec<Vec3>>| -> u32 {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]) / 2.0);
                if let Some(c) = colors {
                    c.push((c[a as usize] + c[b as usize]) / 2.0);
                }
                positions.len() as u32 - 1
            })
        };
        let faces = self
            .faces
            .iter()
            .flat_map(|&[a, b, c]| {
                let ab = mid(a, b, &mut positions, &mut colors);
                let bc = mid(b, c, &mut positions, &mut colors);
                let ca = mid(c, a, &mut positions, &mut colors);
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
        TriMesh { positions, faces, colors, normals: None }
    }

    /// The same topology with other vertex positions and no attributes.
    pub fn with_positions(&self, positions: Vec<Vec3>) -> TriMesh {
        assert_eq!(positions.len(), self.positions.len());
        TriMesh { positions, faces: self.faces.clone(), colors: None, normals: None }
    }
}

pub fn bounds_of(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), &p| (lo.min(p), hi.max(p)))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A closed, outward-facing octahedron with 6 vertices and 8 faces.
    pub fn octahedron() -> TriMesh {
        let positions = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
        let faces = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        TriMesh::new(positions, faces)
    }

    #[test]
    fn octahedron_normals_point_outwards() {
        let mesh = octahedron();
        for (p, n) in mesh.positions.iter().zip(mesh.vertex_normals_of(&mesh.positions)) {
            assert!((n - *p).length() < 1e-5);
        }
        assert!((mesh.surface_area() - 8.0 * 3f32.sqrt() / 2.0).abs() < 1e-5);
    }

    #[test]
    fn validate_reports_bad_indices() {
        let mut mesh = octahedron();
        mesh.faces[3][1] = 9;
        assert_eq!(mesh.validate(), Err(MeshError::IndexOutOfRange { face: 3, index: 9, count: 6 }));
    }
}
