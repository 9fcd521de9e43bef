//! Uniform and cotangent Laplacians as sparse matrices (faer), positive semi-definite
//! convention: `(L x)_i = sum_j w_ij (x_i - x_j)`.

use faer::sparse::{SparseColMat, Triplet};
use glam::Vec3;

use crate::mesh::TriMesh;
use crate::topology;

pub type SparseMatrix = SparseColMat<usize, f64>;

fn assemble(n: usize, edge_weights: impl Iterator<Item = (usize, usize, f64)>) -> SparseMatrix {
    let mut triplets = Vec::new();
    let mut diagonal = vec![0.0; n];
    for (a, b, w) in edge_weights {
        triplets.push(Triplet::new(a, b, -w));
        triplets.push(Triplet::new(b, a, -w));
        diagonal[a] += w;
        diagonal[b] += w;
    }
    triplets.extend(diagonal.iter().enumerate().map(|(i, &d)| Triplet::new(i, i, d)));
    // Duplicate (row, col) entries are summed by faer.
    SparseColMat::try_new_from_triplets(n, n, &triplets).expect("Laplacian indices are in range")
}

/// Graph Laplacian with unit edge weights.
pub fn uniform_laplacian(mesh: &TriMesh) -> SparseMatrix {
    let edges = topology::edges(mesh);
    assemble(mesh.vertex_count(), edges.into_iter().map(|(a, b)| (a as usize, b as usize, 1.0)))
}

/// Half-cotangents of every triangle angle, credited to the opposite edge: `(i, j, cot / 2)`.
fn half_cotangents(mesh: &TriMesh) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
    mesh.faces.iter().flat_map(|f| {
        let p = f.map(|i| mesh.positions[i as usize].as_dvec3());
        (0..3).map(move |k| {
            let (i, j, o) = (k, (k + 1) % 3, (k + 2) % 3);
            let (u, v) = (p[i] - p[o], p[j] - p[o]);
            let cot = u.dot(v) / u.cross(v).length().max(1e-300);
            (f[i] as usize, f[j] as usize, 0.5 * cot)
        })
    })
}

/// Cotangent Laplacian: `w_ij = (cot alpha_ij + cot beta_ij) / 2` over the angles opposite
/// edge ij. Each triangle adds half the cotangent of each of its angles to the opposite edge.
pub fn cotangent_laplacian(mesh: &TriMesh) -> SparseMatrix {
    assemble(mesh.vertex_count(), half_cotangents(mesh))
}

/// Largest cotangent kept by [`cotangent_laplacian_clamped`]: a near-degenerate triangle
/// would otherwise dominate its rows and ruin the conditioning.
const MAX_COTANGENT: f64 = 1e3;

/// The cotangent Laplacian with every angle's cotangent clamped to `[0, MAX_COTANGENT]`:
/// obtuse angles no longer produce negative edge weights, so the matrix is positive
/// semi-definite and diagonally dominant on any mesh (Cholesky-safe), at the price of exactness
/// on linear functions near obtuse triangles.
pub fn cotangent_laplacian_clamped(mesh: &TriMesh) -> SparseMatrix {
    assemble(mesh.vertex_count(), half_cotangents(mesh).map(|(i, j, w)| (i, j, w.clamp(0.0, 0.5 * MAX_COTANGENT))))
}

/// Barycentric lumped mass: a third of the area of every triangle around a vertex.
pub fn lumped_mass(mesh: &TriMesh) -> Vec<f64> {
    let mut mass = vec![0.0; mesh.vertex_count()];
    for (f, area) in mesh.faces.iter().zip(mesh.face_areas()) {
        for &i in f {
            mass[i as usize] += area as f64 / 3.0;
        }
    }
    mass
}

/// A sparse Cholesky factorisation, factored once and reused for many right-hand sides.
pub struct SpdSolver {
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
    n: usize,
}

#[derive(Debug, thiserror::Error)]
#[error("sparse Cholesky factorisation failed ({0}); the matrix is not symmetric positive definite")]
pub struct FactorError(String);

impl SpdSolver {
    pub fn new(matrix: &SparseMatrix) -> Result<SpdSolver, FactorError> {
        let llt = matrix.sp_cholesky(faer::Side::Lower).map_err(|e| FactorError(format!("{e:?}")))?;
        Ok(SpdSolver { llt, n: matrix.nrows() })
    }

    /// Solves for each column of `rhs` (`n x k`, column-major as `columns[k][i]`) in place.
    pub fn solve_columns(&self, columns: &mut [Vec<f64>]) {
        use faer::prelude::Solve;
        if columns.is_empty() {
            return;
        }
        let mut rhs = faer::Mat::<f64>::from_fn(self.n, columns.len(), |i, j| columns[j][i]);
        self.llt.solve_in_place(rhs.as_mut());
        for (j, column) in columns.iter_mut().enumerate() {
            for (i, x) in column.iter_mut().enumerate() {
                *x = rhs[(i, j)];
            }
        }
    }
}

/// `A + diag(d)` for a sparse matrix.
pub fn add_diagonal(matrix: &SparseMatrix, diagonal: &[f64]) -> SparseMatrix {
    let mut triplets = Vec::with_capacity(matrix.compute_nnz() + diagonal.len());
    let (cols, rows, values) = (matrix.col_ptr(), matrix.row_idx(), matrix.val());
    for col in 0..matrix.ncols() {
        for k in cols[col]..cols[col + 1] {
            triplets.push(Triplet::new(rows[k], col, values[k]));
        }
    }
    triplets.extend(diagonal.iter().enumerate().map(|(i, &d)| Triplet::new(i, i, d)));
    SparseColMat::try_new_from_triplets(matrix.nrows(), matrix.ncols(), &triplets).expect("same shape")
}

/// `L x` for per-vertex 3-vectors.
pub fn apply(laplacian: &SparseMatrix, x: &[Vec3]) -> Vec<Vec3> {
    let mut out = vec![Vec3::ZERO; x.len()];
    let (cols, rows, values) = (laplacian.col_ptr(), laplacian.row_idx(), laplacian.val());
    for col in 0..laplacian.ncols() {
        for k in cols[col]..cols[col + 1] {
            out[rows[k]] += x[col] * values[k] as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::octahedron;

    /// A 5 x 5 vertex grid in the plane z = 0, slightly irregular.
    fn grid() -> TriMesh {
        let mut positions = Vec::new();
        for y in 0..5 {
            for x in 0..5 {
                let jitter = ((x * 7 + y * 3) % 5) as f32 * 0.03;
                positions.push(Vec3::new(x as f32 + jitter, y as f32 - jitter, 0.0));
            }
        }
        let mut faces = Vec::new();
        for y in 0..4u32 {
            for x in 0..4u32 {
                let i = y * 5 + x;
                faces.push([i, i + 1, i + 6]);
                faces.push([i, i + 6, i + 5]);
            }
        }
        TriMesh::new(positions, faces)
    }

    #[test]
    fn cotangent_laplacian_annihilates_linear_functions_inside() {
        let mesh = grid();
        let l = cotangent_laplacian(&mesh);
        let f: Vec<Vec3> = mesh.positions.iter().map(|p| Vec3::splat(2.0 * p.x - 0.5 * p.y + 1.0)).collect();
        let lf = apply(&l, &f);
        for y in 1..4 {
            for x in 1..4 {
                assert!(lf[y * 5 + x].length() < 1e-4, "interior vertex {x},{y}: {}", lf[y * 5 + x]);
            }
        }
    }

    #[test]
    fn rows_sum_to_zero_and_uniform_diagonal_is_degree() {
        let mesh = octahedron();
        for l in [uniform_laplacian(&mesh), cotangent_laplacian(&mesh), cotangent_laplacian_clamped(&mesh)] {
            let ones = vec![Vec3::ONE; mesh.vertex_count()];
            assert!(apply(&l, &ones).iter().all(|v| v.length() < 1e-6));
        }
        let l = uniform_laplacian(&mesh);
        let mut e0 = vec![Vec3::ZERO; 6];
        e0[0] = Vec3::ONE;
        assert!((apply(&l, &e0)[0].x - 4.0).abs() < 1e-6);
        let mass: f64 = lumped_mass(&mesh).iter().sum();
        assert!((mass - mesh.surface_area() as f64).abs() < 1e-5);
    }
}
