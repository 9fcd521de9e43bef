//! Geodesic distances by the heat method (Crane, Weischedel and Wardetzky 2013, "Geodesics
//! in Heat"): diffuse heat from the source set for a short time `t = h^2`, normalise its
//! gradient per face, and recover the distance whose gradient best matches it by a Poisson
//! solve. Both systems are factored once ([`HeatGeodesics::new`]) and reused for every
//! source set, e.g. one per joint for the skinning regulariser (Eq. 7, 8).

use glam::DVec3;

use crate::laplacian::{FactorError, SparseMatrix, SpdSolver, add_diagonal, cotangent_laplacian, lumped_mass};
use crate::mesh::TriMesh;
use crate::topology::connected_components;

/// Relative regularisation `eps * M` that makes the Poisson system definite; the distance is
/// shifted afterwards, so the constant this fixes does not matter.
const POISSON_REGULARISATION: f64 = 1e-8;

pub struct HeatGeodesics {
    positions: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    heat: SpdSolver,
    poisson: SpdSolver,
    component: Vec<u32>,
}

impl HeatGeodesics {
    /// Factors `M + t L` and `L + eps M` for `mesh`, with `t` the squared mean edge length.
    pub fn new(mesh: &TriMesh) -> Result<HeatGeodesics, FactorError> {
        let laplacian: SparseMatrix = cotangent_laplacian(mesh);
        let mass = lumped_mass(mesh);
        let edges = crate::topology::edges(mesh);
        let h = edges
            .iter()
            .map(|&(a, b)| (mesh.positions[a as usize] - mesh.positions[b as usize]).length() as f64)
            .sum::<f64>()
            / edges.len().max(1) as f64;
        let t = h * h;
        let scaled = SparseMatrix::try_new_from_triplets(
            laplacian.nrows(),
            laplacian.ncols(),
            &triplets(&laplacian)
                .into_iter()
                .map(|(i, j, v)| faer::sparse::Triplet::new(i, j, v * t))
                .collect::<Vec<_>>(),
        )
        .expect("same shape");
        let heat = SpdSolver::new(&add_diagonal(&scaled, &mass))?;
        let mean_mass = mass.iter().sum::<f64>() / mass.len() as f64;
        let poisson = SpdSolver::new(&add_diagonal(&laplacian, &vec![POISSON_REGULARISATION * mean_mass; mass.len()]))?;
        let (component, _) = connected_components(mesh);
        Ok(HeatGeodesics {
            positions: mesh.positions.iter().map(|p| p.as_dvec3()).collect(),
            faces: mesh.faces.clone(),
            heat,
            poisson,
            component,
        })
    }

    /// Distance from every vertex to the nearest vertex of each source set (one result per
    /// set). Vertices in components that contain no source get `f32::INFINITY`; an empty set
    /// gives infinity everywhere.
    pub fn distances(&self, sources: &[Vec<u32>]) -> Vec<Vec<f32>> {
        let n = self.positions.len();
        let mut heat: Vec<Vec<f64>> = sources
            .iter()
            .map(|set| {
                let mut u0 = vec![0.0; n];
                for &s in set {
                    u0[s as usize] = 1.0;
                }
                u0
            })
            .collect();
        self.heat.solve_columns(&mut heat);
        let mut potentials: Vec<Vec<f64>> = heat.iter().map(|u| self.divergence_of_normalised_gradient(u)).collect();
        self.poisson.solve_columns(&mut potentials);
        potentials
            .iter()
            .zip(sources)
            .map(|(phi, set)| {
                // phi solves L phi = div X with X = -grad u / |grad u|, i.e. phi increases away
                // from the sources; shift so each component's source minimum is zero.
                let mut offset = std::collections::HashMap::new();
                for &s in set {
                    let c = self.component[s as usize];
                    let e = offset.entry(c).or_insert(f64::INFINITY);
                    *e = f64::min(*e, phi[s as usize]);
                }
                let mut d: Vec<f32> = (0..n)
                    .map(|v| match offset.get(&self.component[v]) {
                        Some(&o) => (phi[v] - o).max(0.0) as f32,
                        None => f32::INFINITY,
                    })
                    .collect();
                // Inside a large source set the heat is nearly flat and its normalised gradient
                // meaningless; members are at distance zero by definition.
                for &s in set {
                    d[s as usize] = 0.0;
                }
                d
            })
            .collect()
    }

    /// Integrated divergence at each vertex of `X = -grad u / |grad u|` (per face):
    /// `1/2 sum_faces [cot theta_1 (e_1 . X) + cot theta_2 (e_2 . X)]`. Sign chosen so that the
    /// Poisson solve with our positive semi-definite `L` gives distances that grow outwards.
    fn divergence_of_normalised_gradient(&self, u: &[f64]) -> Vec<f64> {
        let mut div = vec![0.0; u.len()];
        for f in &self.faces {
            let p = f.map(|i| self.positions[i as usize]);
            let normal = (p[1] - p[0]).cross(p[2] - p[0]);
            let double_area = normal.length();
            if double_area < 1e-300 {
                continue;
            }
            let n = normal / double_area;
            // grad u = 1/(2A) sum_i u_i (N x e_i), e_i the edge opposite vertex i (ccw).
            let mut grad = DVec3::ZERO;
            for k in 0..3 {
                let e = p[(k + 2) % 3] - p[(k + 1) % 3];
                grad += u[f[k] as usize] * n.cross(e);
            }
            let length = grad.length();
            if length < 1e-300 {
                continue;
            }
            let x = -grad / length;
            for k in 0..3 {
                let (i, j, o) = (k, (k + 1) % 3, (k + 2) % 3);
                let (e1, e2) = (p[j] - p[i], p[o] - p[i]);
                let cot = |a: DVec3, b: DVec3| a.dot(b) / a.cross(b).length().max(1e-300);
                // Angles at j (opposite e2) and at o (opposite e1).
                let cot_o = cot(p[i] - p[o], p[j] - p[o]);
                let cot_j = cot(p[i] - p[j], p[o] - p[j]);
                div[f[i] as usize] += 0.5 * (cot_o * e1.dot(x) + cot_j * e2.dot(x));
            }
        }
        // With L = -Delta (positive semi-definite), L phi = -div gives grad phi ~ -X.
        div.iter_mut().for_each(|d| *d = -*d);
        div
    }
}

fn triplets(m: &SparseMatrix) -> Vec<(usize, usize, f64)> {
    let (cols, rows, values) = (m.col_ptr(), m.row_idx(), m.val());
    (0..m.ncols()).flat_map(|c| (cols[c]..cols[c + 1]).map(move |k| (rows[k], c, values[k]))).collect()
}

/// Shortest paths along edges from a source set (Dijkstra): an upper bound of the geodesic
/// distance, used to check the heat method.
pub fn edge_distances(mesh: &TriMesh, sources: &[u32]) -> Vec<f32> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let rings = crate::topology::one_ring(mesh);
    let mut dist = vec![f64::INFINITY; mesh.vertex_count()];
    let mut heap = BinaryHeap::new();
    for &s in sources {
        dist[s as usize] = 0.0;
        heap.push(Reverse((ordered(0.0), s)));
    }
    while let Some(Reverse((d, v))) = heap.pop() {
        let d = d.0;
        if d > dist[v as usize] {
            continue;
        }
        for &w in &rings[v as usize] {
            let nd = d + (mesh.positions[v as usize] - mesh.positions[w as usize]).length() as f64;
            if nd < dist[w as usize] {
                dist[w as usize] = nd;
                heap.push(Reverse((ordered(nd), w)));
            }
        }
    }
    dist.iter().map(|&d| d as f32).collect()
}

/// A distance ordered by `f64::total_cmp`, so that it can key a binary heap.
#[derive(Clone, Copy, PartialEq)]
struct Ordered(f64);
impl Eq for Ordered {}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
fn ordered(x: f64) -> Ordered {
    Ordered(x)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use glam::Vec3;

    /// Icosphere of radius 1: an icosahedron subdivided `levels` times.
    pub fn icosphere(levels: usize) -> TriMesh {
        let t = (1.0 + 5f32.sqrt()) / 2.0;
        let positions: Vec<Vec3> = [
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ]
        .iter()
        .map(|p| Vec3::from_array(*p).normalize())
        .collect();
        let faces: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        let mut mesh = TriMesh::new(positions, faces);
        for _ in 0..levels {
            mesh = mesh.subdivided();
            mesh.positions.iter_mut().for_each(|p| *p = p.normalize());
        }
        mesh
    }

    #[test]
    fn sphere_distances_match_great_circles() {
        let mesh = icosphere(4);
        let geodesics = HeatGeodesics::new(&mesh).unwrap();
        let d = &geodesics.distances(&[vec![0]])[0];
        let source = mesh.positions[0];
        let (mut sum, mut count) = (0.0f64, 0usize);
        for (v, p) in mesh.positions.iter().enumerate() {
            let exact = source.dot(*p).clamp(-1.0, 1.0).acos();
            // Relative error is meaningless next to the source; skip the first ring or so.
            if exact > 0.2 {
                sum += ((d[v] - exact) / exact).abs() as f64;
                count += 1;
            }
        }
        let mean = sum / count as f64;
        println!("sphere: mean relative error {:.3}% over {count} vertices", 100.0 * mean);
        assert!(mean < 0.02, "{mean}");
    }

    #[test]
    fn unreached_components_are_infinite() {
        let mut mesh = icosphere(1);
        let offset = mesh.positions.len() as u32;
        let far: Vec<Vec3> = mesh.positions.iter().map(|p| *p + Vec3::X * 5.0).collect();
        let more: Vec<[u32; 3]> = mesh.faces.iter().map(|f| f.map(|i| i + offset)).collect();
        mesh.positions.extend(far);
        mesh.faces.extend(more);
        let d = &HeatGeodesics::new(&mesh).unwrap().distances(&[vec![0], vec![]]);
        assert!(d[0][..offset as usize].iter().all(|x| x.is_finite()));
        assert!(d[0][offset as usize..].iter().all(|x| x.is_infinite()));
        assert!(d[1].iter().all(|x| x.is_infinite()));
    }
}
