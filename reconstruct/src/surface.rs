//! Stage 3: the zero level set of a signed distance grid as a closed triangle mesh
//! (naive surface nets, `fast-surface-nets`), its largest connected component, without
//! degenerate triangles, oriented outwards.

use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
use glam::Vec3;
use ndshape::{RuntimeShape, Shape};
use vinecs::TriMesh;

use crate::grid::GridShape;

#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    #[error("the signed distance has no zero level set inside its grid ({what})")]
    NoSurface { what: &'static str },
}

/// The mesh of `sdf < 0`. The grid is padded by one outside node so that the surface closes
/// where the subject reaches the grid's faces.
pub fn extract_surface(sdf: &[f32], shape: &GridShape, what: &'static str) -> Result<TriMesh, SurfaceError> {
    let d = shape.dims;
    let padded = [d.x + 2, d.y + 2, d.z + 2];
    let nets_shape = RuntimeShape::<u32, 3>::new(padded);
    let mut values = vec![shape.spacing; nets_shape.size() as usize];
    for z in 0..d.z {
        for y in 0..d.y {
            for x in 0..d.x {
                values[nets_shape.linearize([x + 1, y + 1, z + 1]) as usize] = sdf[shape.index(x, y, z)];
            }
        }
    }
    let mut buffer = SurfaceNetsBuffer::default();
    surface_nets(&values, &nets_shape, [0; 3], [padded[0] - 1, padded[1] - 1, padded[2] - 1], &mut buffer);
    if buffer.indices.is_empty() {
        return Err(SurfaceError::NoSurface { what });
    }
    let origin = shape.min - Vec3::splat(shape.spacing);
    let positions: Vec<Vec3> = buffer.positions.iter().map(|p| origin + shape.spacing * Vec3::from_array(*p)).collect();
    let faces: Vec<[u32; 3]> = buffer.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let mesh = without_degenerate(&TriMesh::new(positions, faces));
    let mut mesh = largest_component(&mesh);
    if signed_volume(&mesh) < 0.0 {
        mesh.faces.iter_mut().for_each(|f| f.swap(1, 2));
    }
    mesh.compute_normals();
    Ok(mesh)
}

fn signed_volume(mesh: &TriMesh) -> f32 {
    (0..mesh.faces.len())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

/// Drops triangles with a repeated vertex or (numerically) no area: surface nets emits
/// them where a quad's diagonal collapses.
fn without_degenerate(mesh: &TriMesh) -> TriMesh {
    let scale = mesh.diagonal().max(1e-6);
    let faces = (0..mesh.faces.len())
        .filter(|&f| {
            let [a, b, c] = mesh.faces[f];
            let [pa, pb, pc] = mesh.triangle(f);
            a != b && b != c && a != c && (pb - pa).cross(pc - pa).length() > 1e-10 * scale * scale
        })
        .map(|f| mesh.faces[f])
        .collect();
    TriMesh::new(mesh.positions.clone(), faces)
}

fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        parent[v as usize] = parent[parent[v as usize] as usize];
        v = parent[v as usize];
    }
    v
}

/// The connected component (through shared vertices) with the most triangles, its
/// vertices renumbered; floating specks of a carved grid go.
pub fn largest_component(mesh: &TriMesh) -> TriMesh {
    let n = mesh.vertex_count();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for f in &mesh.faces {
        let (a, b, c) = (find(&mut parent, f[0]), find(&mut parent, f[1]), find(&mut parent, f[2]));
        parent[b as usize] = a;
        let c = find(&mut parent, c);
        parent[c as usize] = a;
    }
    let mut count = vec![0usize; n];
    let roots: Vec<u32> = mesh.faces.iter().map(|f| find(&mut parent, f[0])).collect();
    roots.iter().for_each(|&r| count[r as usize] += 1);
    let best = (0..n).max_by_key(|&r| count[r]).unwrap_or(0) as u32;
    let dropped = mesh.faces.len() - count.get(best as usize).copied().unwrap_or(0);
    if dropped > 0 {
        tracing::info!("surface: kept the largest component, dropped {dropped} triangles of smaller ones");
    }
    let mut remap = vec![u32::MAX; n];
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    for (f, &root) in mesh.faces.iter().zip(&roots) {
        if root != best {
            continue;
        }
        faces.push(f.map(|v| {
            if remap[v as usize] == u32::MAX {
                remap[v as usize] = positions.len() as u32;
                positions.push(mesh.positions[v as usize]);
            }
            remap[v as usize]
        }));
    }
    TriMesh::new(positions, faces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sphere_comes_out_closed_outward_and_at_the_right_radius() {
        let shape = GridShape::covering(Vec3::splat(-1.0), Vec3::splat(1.0), 33);
        let mut sdf: Vec<f32> = (0..shape.len()).map(|i| shape.node(i).length() - 0.6).collect();
        // A speck far from the sphere must be dropped.
        let speck = shape.index(1, 1, 1);
        sdf[speck] = -0.01;
        let mesh = extract_surface(&sdf, &shape, "test").unwrap();
        let radii: Vec<f32> = mesh.positions.iter().map(|p| p.length()).collect();
        assert!(radii.iter().all(|r| (r - 0.6).abs() < 0.03), "radius off");
        assert!(signed_volume(&mesh) > 0.0);
        let volume = 4.0 / 3.0 * std::f32::consts::PI * 0.6f32.powi(3);
        assert!((signed_volume(&mesh) - volume).abs() < 0.05 * volume);
        let mut uses = std::collections::HashMap::new();
        for f in &mesh.faces {
            for k in 0..3 {
                let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
                *uses.entry((a, b)).or_insert(0) += 1;
            }
        }
        assert!(uses.values().all(|&u| u == 2), "open or non-manifold surface");
    }
}
