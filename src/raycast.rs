//! Ray casting against a triangle mesh with Embree 3.
//!
//! The `embree` crate's safe `CommittedScene` borrows its device for its whole life and so
//! cannot live in a struct; this small owned wrapper over `embree::sys` can, and is shared
//! across threads (queries on a committed scene are thread-safe in Embree).

use std::ffi::CString;

use embree::sys;
use glam::Vec3;
use rayon::prelude::*;

use crate::mesh::TriMesh;

/// Relative self-hit offset: rays start and stop this fraction of the mesh's bounding-box
/// diagonal away from the surface they leave or reach. Without it about half of the
/// vertex-to-bone segments of a test mesh report themselves blocked.
pub const SELF_HIT_OFFSET: f32 = 1e-4;

#[derive(Debug, thiserror::Error)]
pub enum RaycastError {
    #[error("Embree could not create a device (config '{0}')")]
    Device(String),
    #[error("Embree failed while building the scene: error code {0}")]
    Build(u32),
    #[error("the mesh has no triangles to cast rays against")]
    Empty,
}

/// Closest intersection of a ray: distance along the (unnormalised) direction, triangle and
/// Embree's barycentrics (`p = (1 - u - v) p0 + u p1 + v p2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub t: f32,
    pub triangle: u32,
    pub u: f32,
    pub v: f32,
}

/// An Embree device with the committed scene of one triangle mesh, released together.
/// Shared by ray casting ([`RayScene`]) and point queries ([`crate::closest_point`]).
pub(crate) struct EmbreeScene {
    pub(crate) device: sys::RTCDevice,
    pub(crate) scene: sys::RTCScene,
}

// SAFETY: the device and committed scene are only read after construction; Embree documents
// queries on a committed scene as thread-safe.
unsafe impl Send for EmbreeScene {}
unsafe impl Sync for EmbreeScene {}

impl EmbreeScene {
    /// Builds a BVH over `mesh` on a device made with `config` (such as `"threads=1"`), with
    /// an optional point-query callback on the geometry.
    pub(crate) fn new(
        mesh: &TriMesh,
        config: &str,
        point_query: sys::RTCPointQueryFunction,
    ) -> Result<EmbreeScene, RaycastError> {
        if mesh.faces.is_empty() {
            return Err(RaycastError::Empty);
        }
        let c_config = CString::new(config).map_err(|_| RaycastError::Device(config.to_string()))?;
        // SAFETY: plain Embree C API calls; buffers are sized from the mesh before copying.
        unsafe {
            let device = sys::rtcNewDevice(c_config.as_ptr());
            if device.is_null() {
                return Err(RaycastError::Device(config.to_string()));
            }
            let scene = sys::rtcNewScene(device);
            // Owned from here on, so that every early return releases both handles.
            let owned = EmbreeScene { device, scene };
            let geometry = sys::rtcNewGeometry(device, sys::RTCGeometryType::TRIANGLE);
            let vertices = sys::rtcSetNewGeometryBuffer(
                geometry,
                sys::RTCBufferType::VERTEX,
                0,
                sys::RTCFormat::FLOAT3,
                12,
                mesh.positions.len(),
            ) as *mut f32;
            let indices = sys::rtcSetNewGeometryBuffer(
                geometry,
                sys::RTCBufferType::INDEX,
                0,
                sys::RTCFormat::UINT3,
                12,
                mesh.faces.len(),
            ) as *mut u32;
            if vertices.is_null() || indices.is_null() {
                let code = sys::rtcGetDeviceError(device) as u32;
                sys::rtcReleaseGeometry(geometry);
                return Err(RaycastError::Build(code));
            }
            std::ptr::copy_nonoverlapping(mesh.positions.as_ptr() as *const f32, vertices, 3 * mesh.positions.len());
            std::ptr::copy_nonoverlapping(mesh.faces.as_ptr() as *const u32, indices, 3 * mesh.faces.len());
            if point_query.is_some() {
                sys::rtcSetGeometryPointQueryFunction(geometry, point_query);
            }
            sys::rtcCommitGeometry(geometry);
            sys::rtcAttachGeometry(scene, geometry);
            sys::rtcReleaseGeometry(geometry);
            sys::rtcSetSceneBuildQuality(scene, sys::RTCBuildQuality::HIGH);
            sys::rtcCommitScene(scene);
            let code = sys::rtcGetDeviceError(device) as u32;
            if code != 0 {
                return Err(RaycastError::Build(code));
            }
            Ok(owned)
        }
    }
}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: both handles were created in `new` and are released once.
        unsafe {
            sys::rtcReleaseScene(self.scene);
            sys::rtcReleaseDevice(self.device);
        }
    }
}

pub struct RayScene {
    embree: EmbreeScene,
    offset: f32,
}

impl RayScene {
    /// Builds a BVH over `mesh` with Embree's default threading.
    pub fn new(mesh: &TriMesh) -> Result<RayScene, RaycastError> {
        Self::with_config(mesh, "")
    }

    /// Builds a BVH with an Embree device config string such as `"threads=1"`.
    pub fn with_config(mesh: &TriMesh, config: &str) -> Result<RayScene, RaycastError> {
        Ok(RayScene {
            embree: EmbreeScene::new(mesh, config, None)?,
            offset: SELF_HIT_OFFSET * mesh.diagonal().max(1e-6),
        })
    }

    /// Absolute self-hit offset for this mesh.
    pub fn offset(&self) -> f32 {
        self.offset
    }

    fn ray(origin: Vec3, direction: Vec3, tnear: f32, tfar: f32) -> sys::RTCRay {
        sys::RTCRay {
            org_x: origin.x,
            org_y: origin.y,
            org_z: origin.z,
            tnear,
            dir_x: direction.x,
            dir_y: direction.y,
            dir_z: direction.z,
            time: 0.0,
            tfar,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// For each segment `(a, b)`: is the mesh hit strictly between its end points? Both ends
    /// are pulled in by the self-hit offset, so segments that start or end on the surface
    /// do not block themselves. Batched (rtcOccluded1M) and parallel.
    pub fn segments_blocked(&self, segments: &[(Vec3, Vec3)]) -> Vec<bool> {
        const BATCH: usize = 256;
        segments
            .par_chunks(BATCH)
            .flat_map_iter(|chunk| {
                let mut rays: Vec<sys::RTCRay> = chunk
                    .iter()
                    .map(|&(a, b)| {
                        let d = b - a;
                        let length = d.length().max(1e-30);
                        let eps = (self.offset / length).min(0.5);
                        Self::ray(a, d, eps, 1.0 - eps)
                    })
                    .collect();
                let mut context = embree::IntersectContext::incoherent();
                // SAFETY: `rays` is a contiguous slice of RTCRay with the given stride.
                unsafe {
                    sys::rtcOccluded1M(
                        self.embree.scene,
                        &mut context,
                        rays.as_mut_ptr(),
                        rays.len() as u32,
                        std::mem::size_of::<sys::RTCRay>(),
                    );
                }
                // Embree sets tfar to -inf for blocked rays.
                rays.into_iter().map(|r| r.tfar == f32::NEG_INFINITY).collect::<Vec<_>>()
            })
            .collect()
    }

    /// Closest hit of each ray `(origin, direction)` in `(tnear, tfar)` (in units of the
    /// direction's length).
    pub fn closest_hits(&self, rays: &[(Vec3, Vec3)], tnear: f32, tfar: f32) -> Vec<Option<RayHit>> {
        let mut out = vec![None; rays.len()];
        self.closest_hits_into(rays, tnear, tfar, &mut out);
        out
    }

    /// [`RayScene::closest_hits`] into an existing buffer of the same length.
    pub fn closest_hits_into(&self, rays: &[(Vec3, Vec3)], tnear: f32, tfar: f32, out: &mut [Option<RayHit>]) {
        const BATCH: usize = 256;
        assert_eq!(rays.len(), out.len());
        rays.par_chunks(BATCH).zip(out.par_chunks_mut(BATCH)).for_each(|(chunk, out)| {
            let mut hits: Vec<sys::RTCRayHit> = chunk
                .iter()
                .map(|&(o, d)| sys::RTCRayHit {
                    ray: Self::ray(o, d, tnear, tfar),
                    hit: sys::RTCHit {
                        Ng_x: 0.0,
                        Ng_y: 0.0,
                        Ng_z: 0.0,
                        u: 0.0,
                        v: 0.0,
                        primID: u32::MAX,
                        geomID: u32::MAX,
                        instID: [u32::MAX],
                    },
                })
                .collect();
            let mut context = embree::IntersectContext::coherent();
            // SAFETY: `hits` is a contiguous slice of RTCRayHit with the given stride.
            unsafe {
                sys::rtcIntersect1M(
                    self.embree.scene,
                    &mut context,
                    hits.as_mut_ptr(),
                    hits.len() as u32,
                    std::mem::size_of::<sys::RTCRayHit>(),
                );
            }
            for (o, h) in out.iter_mut().zip(&hits) {
                *o = (h.hit.geomID != u32::MAX).then_some(RayHit {
                    t: h.ray.tfar,
                    triangle: h.hit.primID,
                    u: h.hit.u,
                    v: h.hit.v,
                });
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::octahedron;

    #[test]
    fn segments_through_the_octahedron_are_blocked() {
        let scene = RayScene::new(&octahedron()).unwrap();
        let through = (Vec3::new(-2.0, 0.1, 0.1), Vec3::new(2.0, 0.1, 0.1));
        let beside = (Vec3::new(-2.0, 2.0, 0.0), Vec3::new(2.0, 2.0, 0.0));
        // From a vertex out to the side: starts on the surface and must not block itself.
        let leaving = (Vec3::X, Vec3::new(3.0, 0.0, 0.0));
        // From the centre to a vertex: ends on the surface.
        let arriving = (Vec3::ZERO, Vec3::Z);
        assert_eq!(scene.segments_blocked(&[through, beside, leaving, arriving]), vec![true, false, false, false]);
    }

    #[test]
    fn closest_hit_reports_distance_and_triangle() {
        let mesh = octahedron();
        let scene = RayScene::new(&mesh).unwrap();
        let hits = scene.closest_hits(
            &[(Vec3::new(0.2, 0.2, 5.0), -Vec3::Z), (Vec3::new(5.0, 5.0, 5.0), Vec3::Z)],
            0.0,
            f32::INFINITY,
        );
        let hit = hits[0].unwrap();
        // Upper face x + y + z = 1 at (0.2, 0.2): z = 0.6, so t = 4.4.
        assert!((hit.t - 4.4).abs() < 1e-5, "{hit:?}");
        assert_eq!(mesh.faces[hit.triangle as usize], [0, 2, 4]);
        assert!(hits[1].is_none());
    }
}
