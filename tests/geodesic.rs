//! Heat-method geodesics on CesiumMan against shortest paths along edges (Dijkstra), which
//! bound the true geodesic distance from above. On this coarse mesh edge paths zig-zag and
//! overestimate by several percent, so the heat method is also checked against a Steiner-graph
//! bound that is far tighter.

use std::collections::HashMap;

use vinecs::TriMesh;
use vinecs::decimate::weld;
use vinecs::geodesic::{HeatGeodesics, edge_distances};
use vinecs_datasets::default_capture::cesium_man;

/// Shortest paths over a Steiner graph: `k` extra points on every edge, and straight segments
/// between any two points of the same triangle (which lie on the surface). A much tighter upper
/// bound than edge paths, converging to the geodesic as `k` grows.
fn steiner_distances(mesh: &TriMesh, sources: &[u32], k: u32) -> Vec<f32> {
    let mut points: Vec<glam::Vec3> = mesh.positions.clone();
    let mut on_edge: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    let mut adjacency: Vec<Vec<(u32, f32)>> = Vec::new();
    let mut face_points = Vec::with_capacity(mesh.faces.len());
    for f in &mesh.faces {
        let mut ids: Vec<u32> = f.to_vec();
        for e in 0..3 {
            let (a, b) = (f[e].min(f[(e + 1) % 3]), f[e].max(f[(e + 1) % 3]));
            let list = on_edge.entry((a, b)).or_insert_with(|| {
                (1..=k)
                    .map(|i| {
                        let t = i as f32 / (k + 1) as f32;
                        points.push(mesh.positions[a as usize].lerp(mesh.positions[b as usize], t));
                        points.len() as u32 - 1
                    })
                    .collect()
            });
            ids.extend(list.iter());
        }
        face_points.push(ids);
    }
    adjacency.resize(points.len(), Vec::new());
    for ids in &face_points {
        for (i, &a) in ids.iter().enumerate() {
            for &b in &ids[i + 1..] {
                let d = (points[a as usize] - points[b as usize]).length();
                adjacency[a as usize].push((b, d));
                adjacency[b as usize].push((a, d));
            }
        }
    }
    let mut dist = vec![f32::INFINITY; points.len()];
    let mut heap = std::collections::BinaryHeap::new();
    for &s in sources {
        dist[s as usize] = 0.0;
        heap.push(std::cmp::Reverse((0u32, s)));
    }
    // Distances are non-negative, so their f32 bits order like the values.
    while let Some(std::cmp::Reverse((bits, v))) = heap.pop() {
        let d = f32::from_bits(bits);
        if d > dist[v as usize] {
            continue;
        }
        for &(w, len) in &adjacency[v as usize] {
            let nd = d + len;
            if nd < dist[w as usize] {
                dist[w as usize] = nd;
                heap.push(std::cmp::Reverse((nd.to_bits(), w)));
            }
        }
    }
    dist.truncate(mesh.vertex_count());
    dist
}

#[test]
fn heat_geodesics_track_edge_paths_on_cesium_man() {
    let mesh = weld(&cesium_man().unwrap().mesh).mesh;
    let geodesics = HeatGeodesics::new(&mesh).unwrap();
    let sources: Vec<Vec<u32>> = vec![vec![0], vec![1000], vec![2000, 2001, 2002]];
    let heat = geodesics.distances(&sources);
    for (set, h) in sources.iter().zip(&heat) {
        let coarse = edge_distances(&mesh, set);
        let tight = steiner_distances(&mesh, set, 3);
        let max = coarse.iter().copied().filter(|d| d.is_finite()).fold(0.0, f32::max);
        let (mut to_tight, mut to_coarse, mut count, mut above) = (0.0f64, 0.0f64, 0usize, 0usize);
        for v in 0..mesh.vertex_count() {
            assert_eq!(h[v].is_finite(), coarse[v].is_finite(), "reachability must agree");
            if coarse[v].is_finite() && coarse[v] > 0.1 * max {
                to_tight += ((h[v] - tight[v]) / tight[v]).abs() as f64;
                to_coarse += ((h[v] - coarse[v]) / coarse[v]).abs() as f64;
                count += 1;
                above += (h[v] > coarse[v] * 1.02) as usize;
            }
        }
        let (to_tight, to_coarse) = (to_tight / count as f64, to_coarse / count as f64);
        println!(
            "sources {set:?}: mean relative difference to Dijkstra on the mesh {:.2}%, over a Steiner graph (3 points per edge) {:.2}%; {above} of {count} vertices more than 2% above the coarse bound",
            100.0 * to_coarse,
            100.0 * to_tight
        );
        assert!(to_tight < 0.05, "{to_tight}");
        assert!(above * 20 < count, "heat distances should rarely exceed the upper bound: {above} of {count}");
    }
}
