//! The albedo stage's pixels of the canonical frame, computed once.
//!
//! With `albedo_frames = "canonical"` the albedo stage sees the canonical frame alone, with
//! its geometry and ShadowNet frozen: every covered foreground pixel's canonical point,
//! shading and captured colour are the same at every iteration. Posing, rasterising,
//! interpolating and shading that frame again each iteration was a third of the stage's time
//! (`benches/albedo_stage.rs`). They are computed here once per training camera; an iteration
//! draws its pixels from them exactly as [`Trainer::losses`] draws them (the same positions in
//! the same ascending lists) and evaluates AlbedoNet alone, so the stage computes the same
//! loss (tested against the uncached path).

use burn::tensor::{Device, Tensor, TensorData};
use vinecs_models::burn;

use crate::model::{CharacterModel, Network};
use crate::sampling::distinct;
use crate::stage::Stage;
use crate::trainer::{Trainer, read};

/// Eq. 4's constant inputs at the canonical frame's pixels, per training camera (in the order
/// of [`Trainer::cameras`]).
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
    pub fn new(trainer: &Trainer, model: &CharacterModel) -> anyhow::Result<CanonicalPixels> {
        let model = model.training_only(Network::Albedo);
        let frames = [&trainer.canonical];
        let posing = trainer.posing(&model, Stage::Albedo, &frames, None);
        let mut cameras = Vec::with_capacity(trainer.cameras.len());
        for camera in &trainer.cameras {
            let viewed = trainer.view(&posing.batch, &frames, &[camera])?;
            let pixels = trainer.rendered_pixels(&posing.batch, &viewed, |count| (0..count).collect())?;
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
        Ok(CanonicalPixels { cameras, device: trainer.device.clone() })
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

#[cfg(test)]
mod tests {
    use super::Tensor;
    use vinecs_datasets::Capture;
    use vinecs_datasets::default_capture::cesium_man;
    use vinecs_datasets::generator::{GeneratorOptions, generate};
    use vinecs_models::ComputeDevice;

    use crate::config::{StageConfig, TrainConfig};
    use crate::model::CharacterModel;
    use crate::optimizer::{new_optimizer, step_module};
    use crate::run::{TrainOptions, run_training};
    use crate::run_dir::RunDir;
    use crate::stage::Stage;
    use crate::trainer::Trainer;

    /// The cached albedo stage computes the loss of posing, rasterising and shading the
    /// canonical frame each iteration, and the same step.
    #[test]
    fn the_cached_albedo_stage_computes_the_loss_and_step_of_the_uncached_one() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("capture");
        let options = GeneratorOptions {
            views: 4,
            resolution: 96,
            train_frames: 4,
            test_frames: 1,
            ..GeneratorOptions::default()
        };
        generate(&cesium_man().unwrap(), &options, &data, false).unwrap();
        let one = || StageConfig::new(1, 1e-3);
        let config = TrainConfig {
            vertices: 800,
            views_per_iteration: 3,
            pixels_per_view: 300,
            skinning: one(),
            albedo: one(),
            shadow: one(),
            refinement: StageConfig::new(0, 1e-3),
            ..TrainConfig::default()
        };
        let out = dir.path().join("run");
        let device = ComputeDevice::default_compiled();
        run_training(&TrainOptions { device, cache_bytes: 1 << 26, ..TrainOptions::new(&data, &out, config) }).unwrap();

        let capture = Capture::open(&data).unwrap();
        crate::run::with_run_trainer(&RunDir::new(&out), &capture, 1 << 26, |trainer, model| {
            agree_cached_and_uncached(&trainer, &model);
            Ok(())
        })
        .unwrap();
    }

    fn agree_cached_and_uncached(trainer: &Trainer, model: &CharacterModel) {
        let probe_points = trainer.points.positions.clone();
        for iteration in 0..3 {
            let (cached, cached_record) = trainer.iteration_losses(model, Stage::Albedo, iteration).unwrap();
            let mut draws = trainer.draws(Stage::Albedo, iteration);
            let views: Vec<_> = draws.views.iter().map(|&i| &trainer.cameras[i]).collect();
            let (uncached, record) =
                trainer.losses(model, Stage::Albedo, &draws.frames, &views, &mut draws.rng, None).unwrap();
            assert!(record.total > 0.0 && cached_record.total.is_finite());
            assert!(
                (cached_record.total - record.total).abs() <= 1e-6 * record.total,
                "iteration {iteration}: cached {} against {}",
                cached_record.total,
                record.total
            );
            // One step from each loss moves AlbedoNet alike.
            let stepped = |total: Tensor<1>| {
                let mut grads = total.backward();
                let (albedo, stats) = step_module(&mut new_optimizer(), 1e-2, model.albedo.clone(), &mut grads);
                assert!(stats.update_ratio > 0.0);
                let moved = CharacterModel { albedo, ..model.clone() };
                moved.albedo_at(probe_points.clone()).into_data().try_into_vec::<f32>().unwrap()
            };
            let (a, b) = (stepped(cached), stepped(uncached));
            let largest = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(largest < 1e-5, "iteration {iteration}: the stepped albedos differ by {largest}");
        }
    }
}
