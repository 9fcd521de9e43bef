//! Mesh connectivity: one-ring neighbourhoods, edges and connected components.

use crate::mesh::TriMesh;

/// Sorted, de-duplicated neighbour lists of every vertex.
pub fn one_ring(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut rings = vec![Vec::new(); mesh.vertex_count()];
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            rings[a as usize].push(b);
            rings[b as usize].push(a);
        }
    }
    for ring in &mut rings {
        ring.sort_unstable();
        ring.dedup();
    }
    rings
}

/// Undirected edges `(a, b)` with `a < b`, each once.
pub fn edges(mesh: &TriMesh) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = mesh
        .faces
        .iter()
        .flat_map(|f| (0..3).map(move |k| (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]))))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// Connected components over shared vertices: a component id per vertex (0..count, largest
/// component first) and the number of components. Vertices in no face are their own component.
pub fn connected_components(mesh: &TriMesh) -> (Vec<u32>, usize) {
    let n = mesh.vertex_count();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for f in &mesh.faces {
        let root = find(&mut parent, f[0]);
        for &v in &f[1..] {
            let other = find(&mut parent, v);
            if other != root {
                parent[other as usize] = root;
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|v| find(&mut parent, v)).collect();
    let mut sizes = std::collections::HashMap::new();
    for &r in &roots {
        *sizes.entry(r).or_insert(0usize) += 1;
    }
    let mut order: Vec<(u32, usize)> = sizes.into_iter().collect();
    order.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let id: std::collections::HashMap<u32, u32> = order.iter().enumerate().map(|(i, (r, _))| (*r, i as u32)).collect();
    (roots.iter().map(|r| id[r]).collect(), order.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::octahedron;
    use glam::Vec3;

    #[test]
    fn octahedron_rings_have_four_neighbours() {
        let mesh = octahedron();
        assert!(one_ring(&mesh).iter().all(|r| r.len() == 4));
        assert_eq!(edges(&mesh).len(), 12);
    }

    #[test]
    fn two_separate_pieces_are_two_components() {
        let mut mesh = octahedron();
        let offset = mesh.positions.len() as u32;
        mesh.positions.extend([Vec3::ZERO, Vec3::X, Vec3::Y]);
        mesh.faces.push([offset, offset + 1, offset + 2]);
        let (ids, count) = connected_components(&mesh);
        assert_eq!(count, 2);
        assert!(ids[..6].iter().all(|&c| c == 0) && ids[6..].iter().all(|&c| c == 1));
    }
}
