//! Exact closest points on a triangle mesh through Embree's BVH point queries
//! (`rtcPointQuery`): Embree prunes the BVH by the query radius, our callback computes the
//! exact point-triangle distance and shrinks the radius to the best found so far.

use std::ffi::c_void;

use embree::sys;
use glam::Vec3;
use rayon::prelude::*;

use crate::mesh::TriMesh;
use crate::raycast::{EmbreeScene, RaycastError};

pub struct SurfaceQuery {
    embree: EmbreeScene,
    positions: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
}

/// The closest surface point to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    pub point: Vec3,
    pub distance: f32,
    pub triangle: u32,
}

struct QueryState<'a> {
    query: &'a SurfaceQuery,
    best: Option<ClosestPoint>,
}

/// Closest point of triangle `(a, b, c)` to `p` (Ericson, Real-Time Collision Detection,
/// 5.1.5): the Voronoi region of `p` decides between a vertex, an edge and the interior.
/// Written here because it runs inside Embree's callback, where no library call fits.
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

unsafe extern "C" fn point_query_callback(args: *mut sys::RTCPointQueryFunctionArguments) -> bool {
    // SAFETY: Embree passes the user pointer given to rtcPointQuery (a live QueryState) and
    // a valid query; primID indexes the geometry's triangles.
    unsafe {
        let args = &mut *args;
        let state = &mut *(args.userPtr as *mut QueryState);
        let query = &mut *args.query;
        let p = Vec3::new(query.x, query.y, query.z);
        let face = state.query.faces[args.primID as usize];
        let [a, b, c] = face.map(|i| state.query.positions[i as usize]);
        let q = closest_point_on_triangle(p, a, b, c);
        let d = p.distance(q);
        if d < query.radius {
            query.radius = d;
            state.best = Some(ClosestPoint { point: q, distance: d, triangle: args.primID });
            return true;
        }
        false
    }
}

impl SurfaceQuery {
    pub fn new(mesh: &TriMesh) -> Result<SurfaceQuery, RaycastError> {
        Ok(SurfaceQuery {
            embree: EmbreeScene::new(mesh, "", Some(point_query_callback))?,
            positions: mesh.positions.clone(),
            faces: mesh.faces.clone(),
        })
    }

    /// The closest surface point to `p`.
    pub fn closest(&self, p: Vec3) -> ClosestPoint {
        let mut state = QueryState { query: self, best: None };
        let mut query = sys::RTCPointQuery { x: p.x, y: p.y, z: p.z, time: 0.0, radius: f32::INFINITY };
        // rtcInitPointQueryContext is an inline function of the C header: no instance, identity.
        let identity = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let mut context = sys::RTCPointQueryContext {
            world2inst: [identity],
            inst2world: [identity],
            instID: [u32::MAX],
            instStackSize: 0,
        };
        // SAFETY: the scene is committed; the state outlives the call and is only touched by
        // this query's callbacks.
        unsafe {
            sys::rtcPointQuery(
                self.embree.scene,
                &mut query,
                &mut context,
                None,
                &mut state as *mut QueryState as *mut c_void,
            );
        }
        // Embree visits no triangle for a non-finite query point, nor in a scene whose
        // triangles are all degenerate (it drops them): search every triangle instead, so a
        // caller gets a NaN distance for a NaN point rather than a panic.
        state.best.unwrap_or_else(|| self.closest_by_search(p))
    }

    fn closest_by_search(&self, p: Vec3) -> ClosestPoint {
        let mut best = ClosestPoint { point: Vec3::NAN, distance: f32::NAN, triangle: u32::MAX };
        for (t, face) in self.faces.iter().enumerate() {
            let [a, b, c] = face.map(|i| self.positions[i as usize]);
            let q = closest_point_on_triangle(p, a, b, c);
            let d = p.distance(q);
            if d < best.distance || best.distance.is_nan() && d.is_finite() {
                best = ClosestPoint { point: q, distance: d, triangle: t as u32 };
            }
        }
        best
    }

    /// Distances from every point to the surface, in parallel.
    pub fn distances(&self, points: &[Vec3]) -> Vec<f32> {
        points.par_iter().map(|&p| self.closest(p).distance).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_query_point_gets_a_nan_distance_not_a_panic() {
        let query = SurfaceQuery::new(&crate::mesh::tests::octahedron()).unwrap();
        assert!(query.closest(Vec3::new(f32::NAN, 0.0, 0.0)).distance.is_nan());
        assert!(query.distances(&[Vec3::ZERO, Vec3::splat(f32::NAN)])[1].is_nan());
        assert!(query.closest(Vec3::new(2.0, 0.0, 0.0)).distance.is_finite());
    }

    #[test]
    fn matches_brute_force_on_an_octahedron() {
        let mesh = crate::mesh::tests::octahedron().subdivided();
        let query = SurfaceQuery::new(&mesh).unwrap();
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            (state >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
        };
        for _ in 0..500 {
            let p = Vec3::new(next(), next(), next());
            let brute = mesh
                .faces
                .iter()
                .map(|f| {
                    p.distance(closest_point_on_triangle(
                        p,
                        mesh.positions[f[0] as usize],
                        mesh.positions[f[1] as usize],
                        mesh.positions[f[2] as usize],
                    ))
                })
                .fold(f32::INFINITY, f32::min);
            let fast = query.closest(p).distance;
            assert!((brute - fast).abs() < 1e-6, "{p}: {brute} vs {fast}");
        }
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        assert_eq!(closest_point_on_triangle(Vec3::new(-1.0, -1.0, 0.0), a, b, c), a);
        assert_eq!(closest_point_on_triangle(Vec3::new(0.25, 0.25, 3.0), a, b, c), Vec3::new(0.25, 0.25, 0.0));
        assert!(
            (closest_point_on_triangle(Vec3::new(1.0, 1.0, 0.0), a, b, c) - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6
        );
        assert!(
            (closest_point_on_triangle(Vec3::new(0.5, -2.0, 1.0), a, b, c) - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-6
        );
    }
}
