//! Scan supervision, the upper bound of image supervision: ground-truth surfaces of the
//! training frames (`gt/<frame>.ply`) pull the posed template directly, both ways, as SNARF
//! and SCANimate train from scans.
//!
//! `L_scan = 1/N sum_i |v_i - c(v_i)|^2 + 1/M sum_q |v_n(q) - q|^2`, in cm^2, with `c(v)` the
//! closest point of the scan's surface to a posed vertex (an Embree point query), `q` the
//! scan's vertices and `v_n(q)` the posed vertex nearest to `q`. Gradients are exact for fixed
//! closest points, which change only as the surface moves. Pairs whose normals disagree
//! (cosine below 0.5) are left out of both sums, as in ICP: where limbs touch or pass through
//! each other, the closest point often lies on the wrong limb.

use std::collections::HashMap;

use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;
use rayon::prelude::*;
use vinecs::TriMesh;
use vinecs::closest_point::SurfaceQuery;
use vinecs_datasets::Capture;
use vinecs_models::burn;

/// Metres to centimetres: the loss is of order one for centimetre errors.
const CENTIMETRES: f32 = 100.0;

/// Correspondences whose normals disagree by more than this (cosine) are dropped, so that
/// a limb touching or passing through another is not pulled onto the other's surface.
const NORMAL_AGREEMENT: f32 = 0.5;

/// One training frame's scan.
pub struct Scan {
    query: SurfaceQuery,
    points: Vec<Vec3>,
    point_normals: Vec<Vec3>,
    face_normals: Vec<Vec3>,
}

/// The scans of the training frames.
pub struct Scans {
    by_frame: HashMap<u32, Scan>,
}

impl Scans {
    /// Reads `gt/<frame>` of every frame in `frames`; a frame without one is an error.
    pub fn load(capture: &Capture, frames: &[u32]) -> anyhow::Result<Scans> {
        let loaded: Vec<anyhow::Result<(u32, Scan)>> = frames
            .par_iter()
            .map(|&frame| {
                let mesh = capture.gt(frame)?.ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}.ply (or .obj): --supervision scans needs a ground-truth surface for every training frame, and training frame {frame} has none (make-dataset writes them with --gt-frames train or all)",
                        capture.root.join("gt").join(format!("{frame:06}")).display()
                    )
                })?;
                anyhow::ensure!(!mesh.faces.is_empty(), "{}: the scan of frame {frame} has no triangles", capture.root.join("gt").display());
                let face_normals = mesh.face_normals_unnormalized().into_iter().map(|n| n.normalize_or_zero()).collect();
                let point_normals = mesh.vertex_normals_of(&mesh.positions);
                Ok((frame, Scan { query: SurfaceQuery::new(&mesh)?, points: mesh.positions.clone(), point_normals, face_normals }))
            })
            .collect();
        Ok(Scans { by_frame: loaded.into_iter().collect::<anyhow::Result<_>>()? })
    }

    pub fn len(&self) -> usize {
        self.by_frame.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_frame.is_empty()
    }
}

/// `L_scan` of posed meshes `[B, N, 3]` of `frames` against their scans, averaged over frames;
/// `template` gives the posed meshes' triangles (for their normals).
pub fn scan_loss(
    posed: Tensor<3>,
    frames: &[u32],
    scans: &Scans,
    template: &TriMesh,
    device: &Device,
) -> anyhow::Result<Tensor<1>> {
    let [b, n, _] = posed.dims();
    let values = posed
        .clone()
        .detach()
        .into_data()
        .try_into_vec::<f32>()
        .map_err(|e| anyhow::anyhow!("reading the posed meshes: {e:?}"))?;
    let mut closest = Vec::with_capacity(b * n * 3);
    let mut vertex_weights = Vec::with_capacity(b * n);
    let mut nearest: Vec<i64> = Vec::new();
    let mut scan_points: Vec<f32> = Vec::new();
    let mut point_weights: Vec<f32> = Vec::new();
    for (k, frame) in frames.iter().enumerate() {
        let scan =
            scans.by_frame.get(frame).ok_or_else(|| anyhow::anyhow!("no scan loaded for training frame {frame}"))?;
        let vertices: Vec<Vec3> = values[k * n * 3..][..n * 3].chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
        let normals = template.vertex_normals_of(&vertices);
        let hits: Vec<(Vec3, bool)> = vertices
            .par_iter()
            .zip(&normals)
            .map(|(&v, normal)| {
                let hit = scan.query.closest(v);
                (hit.point, scan.face_normals[hit.triangle as usize].dot(*normal) >= NORMAL_AGREEMENT)
            })
            .collect();
        let used = hits.iter().filter(|h| h.1).count().max(1);
        for (point, agrees) in &hits {
            closest.extend(point.to_array());
            vertex_weights.push(if *agrees { 1.0 / (used * b) as f32 } else { 0.0 });
        }
        let mut tree: kiddo::KdTree<f32, 3> = kiddo::KdTree::with_capacity(n);
        for (i, v) in vertices.iter().enumerate() {
            tree.add(&v.to_array(), i as u64);
        }
        let pairs: Vec<(usize, bool)> = scan
            .points
            .iter()
            .zip(&scan.point_normals)
            .map(|(q, normal)| {
                let i = tree.nearest_one::<kiddo::SquaredEuclidean>(&q.to_array()).item as usize;
                (i, normals[i].dot(*normal) >= NORMAL_AGREEMENT)
            })
            .collect();
        let used = pairs.iter().filter(|p| p.1).count().max(1);
        for ((i, agrees), q) in pairs.iter().zip(&scan.points) {
            if *agrees {
                nearest.push((k * n + i) as i64);
                scan_points.extend(q.to_array());
                point_weights.push(1.0 / (used * b) as f32);
            }
        }
    }
    let closest = Tensor::<3>::from_data(TensorData::new(closest, [b, n, 3]), device);
    let to_surface = (posed.clone() - closest) * CENTIMETRES;
    let vertex_weights = Tensor::<3>::from_data(TensorData::new(vertex_weights, [b, n, 1]), device);
    let model_to_scan = ((to_surface.clone() * to_surface).sum_dim(2) * vertex_weights).sum();
    let m = nearest.len();
    if m == 0 {
        return Ok(model_to_scan);
    }
    let picked =
        posed.reshape([b * n, 3]).select(0, Tensor::<1, Int>::from_data(TensorData::new(nearest, [m]), device));
    let to_model = (picked - Tensor::<2>::from_data(TensorData::new(scan_points, [m, 3]), device)) * CENTIMETRES;
    let scan_to_model = ((to_model.clone() * to_model).sum_dim(1).reshape([m])
        * Tensor::<1>::from_data(TensorData::new(point_weights, [m]), device))
    .sum();
    Ok(model_to_scan + scan_to_model)
}
