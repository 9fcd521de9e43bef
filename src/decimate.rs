//! Welding and decimation of templates (meshoptimizer's edge-collapse simplifier).
//!
//! meshoptimizer collapses edges onto existing vertices, so every output vertex is an input
//! vertex and per-vertex attributes (colours, weights, labels) carry over by index.

use glam::Vec3;

use crate::mesh::TriMesh;

/// A mesh derived from another, with the input vertex behind every output vertex.
#[derive(Clone, Debug)]
pub struct Derived {
    pub mesh: TriMesh,
    /// `source[i]` is the input vertex that output vertex `i` comes from.
    pub source: Vec<u32>,
}

/// Merges vertices at bit-identical positions (texture and normal seams of real files) so that
/// the surface is connected across seams; drops faces that collapse. Colours are averaged.
pub fn weld(mesh: &TriMesh) -> Derived {
    let (count, remap) = meshopt::generate_vertex_remap(&mesh.positions, None);
    let mut source = vec![u32::MAX; count];
    for (old, &new) in remap.iter().enumerate() {
        if source[new as usize] == u32::MAX {
            source[new as usize] = old as u32;
        }
    }
    let positions: Vec<Vec3> = source.iter().map(|&s| mesh.positions[s as usize]).collect();
    let faces: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .map(|f| f.map(|i| remap[i as usize]))
        .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
        .collect();
    let colors = mesh.colors.as_ref().map(|c| {
        let mut sum = vec![(Vec3::ZERO, 0u32); count];
        for (old, &new) in remap.iter().enumerate() {
            sum[new as usize].0 += c[old];
            sum[new as usize].1 += 1;
        }
        sum.iter().map(|(s, n)| *s / *n as f32).collect()
    });
    let mut welded = TriMesh { positions, faces, colors, normals: None };
    if mesh.normals.is_some() {
        welded.compute_normals();
    }
    Derived { mesh: welded, source }
}

/// Keeps only the vertices that faces use, in order.
fn compact(mesh: &TriMesh, faces: &[[u32; 3]]) -> Derived {
    let mut map = vec![u32::MAX; mesh.vertex_count()];
    let mut source = Vec::new();
    for f in faces {
        for &i in f {
            if map[i as usize] == u32::MAX {
                map[i as usize] = source.len() as u32;
                source.push(i);
            }
        }
    }
    source.sort_unstable();
    for (new, &old) in source.iter().enumerate() {
        map[old as usize] = new as u32;
    }
    let out = TriMesh {
        positions: source.iter().map(|&s| mesh.positions[s as usize]).collect(),
        faces: faces.iter().map(|f| f.map(|i| map[i as usize])).collect(),
        colors: mesh.colors.as_ref().map(|c| source.iter().map(|&s| c[s as usize]).collect()),
        normals: None,
    };
    Derived { mesh: out, source }
}

/// Decimates `mesh` to at most `target_vertices` vertices (as close as the simplifier allows,
/// within a few percent). Returns the mesh unchanged (compacted) when it is already small.
pub fn decimate(mesh: &TriMesh, target_vertices: usize) -> Derived {
    let indices: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let adapter =
        meshopt::VertexDataAdapter::new(meshopt::typed_to_bytes(&mesh.positions), std::mem::size_of::<Vec3>(), 0)
            .expect("Vec3 positions");
    let used = |faces: &[[u32; 3]]| compact(mesh, faces).mesh.vertex_count();
    let all: Vec<[u32; 3]> = mesh.faces.clone();
    if used(&all) <= target_vertices {
        return compact(mesh, &all);
    }
    // The simplifier targets an index count; search it for the vertex count we want.
    let mut target_indices = (2 * target_vertices * 3).min(indices.len());
    let mut best: Option<Vec<[u32; 3]>> = None;
    for _ in 0..8 {
        let simplified =
            meshopt::simplify(&indices, &adapter, target_indices, 1.0, meshopt::SimplifyOptions::None, None);
        let faces: Vec<[u32; 3]> = simplified.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
        let count = used(&faces);
        if count <= target_vertices {
            let done = count as f32 >= 0.97 * target_vertices as f32;
            best = Some(faces);
            if done {
                break;
            }
        }
        let scaled = (target_indices as f64 * target_vertices as f64 / count.max(1) as f64
            * if count > target_vertices { 0.98 } else { 1.0 }) as usize;
        target_indices = (scaled / 3 * 3).clamp(3, indices.len());
    }
    let faces = best.unwrap_or_else(|| {
        let simplified =
            meshopt::simplify(&indices, &adapter, target_indices / 2, 1.0, meshopt::SimplifyOptions::None, None);
        simplified.chunks(3).map(|t| [t[0], t[1], t[2]]).collect()
    });
    compact(mesh, &faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodesic::tests::icosphere;

    #[test]
    fn decimation_hits_the_target_and_keeps_the_shape() {
        let mut sphere = icosphere(4); // 2562 vertices
        sphere.colors = Some(sphere.positions.iter().map(|p| *p * 0.5 + 0.5).collect());
        let d = decimate(&sphere, 1000);
        let n = d.mesh.vertex_count();
        assert!((950..=1000).contains(&n), "{n}");
        d.mesh.validate().unwrap();
        for (i, &s) in d.source.iter().enumerate() {
            assert_eq!(d.mesh.positions[i], sphere.positions[s as usize]);
            assert_eq!(d.mesh.colors.as_ref().unwrap()[i], sphere.colors.as_ref().unwrap()[s as usize]);
        }
        let area = d.mesh.surface_area();
        assert!((area - sphere.surface_area()).abs() / sphere.surface_area() < 0.02, "{area}");
    }

    #[test]
    fn weld_joins_seams() {
        let mut sphere = icosphere(1);
        // Duplicate vertex 0 for the faces that use it, as a texture seam would.
        sphere.positions.push(sphere.positions[0]);
        let dup = sphere.positions.len() as u32 - 1;
        for f in sphere.faces.iter_mut().take(2) {
            for i in f.iter_mut() {
                if *i == 0 {
                    *i = dup;
                }
            }
        }
        let welded = weld(&sphere);
        assert_eq!(welded.mesh.vertex_count(), sphere.vertex_count() - 1);
        assert_eq!(crate::topology::connected_components(&welded.mesh).1, 1);
    }
}
