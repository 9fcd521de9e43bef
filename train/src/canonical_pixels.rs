//! The albedo stage's pixels of the canonical frame, computed once.
//!
//! With `albedo_frames = "canonical"` the albedo stage sees the canonical frame alone, with
//! its geometry and ShadowNet frozen: every covered foreground pixel's canonical point,
//! shading and captured colour are the same at every iteration. Posing, rasterising,
//! interpolating and shading that frame again each iteration was a third of the stage's time
//! (`benches/albedo_stage.rs`). They are computed here once per training camera; an iteration
//! draws its pixels from them exactly as [`BatchLosses::losses`] draws them (the same positions in
//! the same ascending lists) and evaluates AlbedoNet alone, so the stage computes the same
//! loss (`train/tests/training.rs` checks it against `crate::trainer::Trainer::posed_losses`).

use burn::tensor::{Device, Tensor, TensorData};
use vinecs_models::burn;

use crate::batch_losses::{BatchLosses, read};
use crate::batch_sampler::BatchSampler;
use crate::model::{CharacterModel, Network};
use crate::sampling::distinct;
use crate::stage::Stage;

/// Eq. 4's constant inputs at the canonical frame's pixels, per training camera (in the order
/// of [`BatchSampler::cameras`]).
pub struct CanonicalPixels {
    cameras: Vec<CameraPixels>,
    device: Device,
}

/// One camera's covered foreground pixels, in ascending pixel order.
struct CameraPixels {
    /// Canonical points `[P * 3]`.
    points: Vec<f32>,
    /// The frozen ShadowNet's shading `[P]`; None for the variant without it.
    shading: Option<Vec<f32>>,
    /// Captured sRGB `[P * 3]`.
    colours: Vec<f32>,
}

impl CameraPixels {
    fn len(&self) -> usize {
        self.colours.len() / 3
    }
}

impl CanonicalPixels {
    /// The canonical frame posed by `model` with the albedo stage's frozen networks, in every
    /// training camera of `trainer`, one camera at a time (a large capture's shading inputs
    /// for every pixel of every camera at once would not fit).
    pub fn new(batch: &BatchLosses, sampler: &BatchSampler, model: &CharacterModel) -> anyhow::Result<CanonicalPixels> {
        let model = model.training_only(Network::Albedo);
        let frames = [&sampler.canonical];
        let posing = batch.posing(&model, Stage::Albedo, &frames, None);
        let mut cameras = Vec::with_capacity(sampler.cameras.len());
        for camera in &sampler.cameras {
            let viewed = batch.view(&posing.batch, &frames, &[camera])?;
            let pixels = batch.rendered_pixels(&posing.batch, &viewed, |count| (0..count).collect())?;
            cameras.push(match pixels {
                Some(p) => {
                    let shading = model.shading_at(p.points.clone(), p.poses, p.normals, p.directions);
                    CameraPixels {
                        points: read(p.points)?,
                        shading: shading.map(read).transpose()?,
                        colours: read(p.captured)?,
                    }
                }
                None => CameraPixels { points: Vec::new(), shading: None, colours: Vec::new() },
            });
        }
        Ok(CanonicalPixels { cameras, device: batch.device.clone() })
    }

    /// Eq. 5 at `count` pixels drawn from `rng` in each of `views` (indices into the training
    /// cameras), with `model`'s AlbedoNet; an untracked zero when the views cover no pixel.
    pub fn rendering_loss(
        &self,
        model: &CharacterModel,
        views: &[usize],
        rng: &mut impl rand::Rng,
        count: usize,
    ) -> anyhow::Result<Tensor<1>> {
        let mut points = Vec::new();
        let mut shading = Vec::new();
        let mut colours = Vec::new();
        for &view in views {
            let camera = self.cameras.get(view).ok_or_else(|| anyhow::anyhow!("no training camera {view}"))?;
            for i in distinct(rng, camera.len(), count) {
                points.extend_from_slice(&camera.points[i * 3..][..3]);
                colours.extend_from_slice(&camera.colours[i * 3..][..3]);
                if let Some(s) = &camera.shading {
                    shading.push(s[i]);
                }
            }
        }
        let m = colours.len() / 3;
        if m == 0 {
            return Ok(Tensor::zeros([1], &self.device));
        }
        let tensor = |values: Vec<f32>, columns: usize| {
            Tensor::<2>::from_data(TensorData::new(values, [m, columns]), &self.device)
        };
        let albedo = model.albedo_at(tensor(points, 3));
        let rendered = match shading.len() == m {
            true => albedo * tensor(shading, 1),
            false => albedo,
        };
        Ok(crate::losses::rendering_loss(rendered, tensor(colours, 3)))
    }
}
