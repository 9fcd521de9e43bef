//! Stage 2: the hull's signed distance refined from the images, on an explicit grid (DVGO /
//! Voxurf style: node values, trilinear interpolation, no network), rendered with NeuS's
//! volume rendering (`neus.rs`) and a learned sharpness `s`.
//!
//! Each iteration draws rays through pixels of the dilated silhouettes, finds where the ray
//! first crosses the current zero level (or comes closest to it), and samples only a narrow
//! band around that point. The loss is L1 colour on foreground pixels, binary cross-entropy
//! of the accumulated opacity against the mask, and the eikonal and smoothness terms of
//! `regularizers.rs`; everything has hand-written gradients (per-op autodiff overhead
//! dominates at this size), and Adam updates the nodes near the surface. Coarse to fine:
//! each level resamples the previous one onto a finer grid, and the grid away from the band
//! is re-distanced every few hundred iterations so that ray marching stays reliable.

use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::grid::{Corners, GridShape, resample, sample};
use crate::neus;
use crate::regularizers::{eikonal, smoothness};
use crate::views::View;
use crate::visual_hull::{hull_grid, redistance};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RefineOptions {
    /// Grid resolution (nodes along the box's longest side) and iterations of each level;
    /// [`crate::ReconstructOptions::levels`] sets them from its resolution and iterations.
    #[serde(skip)]
    pub levels: Vec<(u32, usize)>,
    pub rays_per_iteration: usize,
    /// Sections sampled along each ray, across `2 * band` nodes around its crossing.
    pub samples_per_ray: usize,
    /// Half width of the sampled band, in nodes.
    pub band: f32,
    /// Silhouettes are dilated by this many pixels to choose the rays, so that surfaces
    /// the hull leaves outside the masks can be pulled in.
    pub dilate_pixels: f32,
    pub colour_weight: f32,
    pub mask_weight: f32,
    pub eikonal_weight: f32,
    pub smoothness_weight: f32,
    /// Adam step of the signed distance, in node spacings (decays to a tenth per level).
    pub sdf_step: f32,
    pub colour_step: f32,
    pub rebuild_every: usize,
    /// The refined surface may leave the visual hull by at most this many nodes: with
    /// correct masks the hull contains the subject, so nothing outside it is ever right.
    pub hull_slack: f32,
    pub seed: u64,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            levels: vec![(64, 300), (128, 600)],
            rays_per_iteration: 4096,
            samples_per_ray: 32,
            band: 8.0,
            dilate_pixels: 8.0,
            colour_weight: 1.0,
            mask_weight: 1.0,
            eikonal_weight: 0.1,
            smoothness_weight: 0.04,
            sdf_step: 0.1,
            colour_step: 0.02,
            rebuild_every: 200,
            hull_slack: 0.5,
            seed: 0,
        }
    }
}

impl RefineOptions {
    /// Every field in a range that makes sense, named as in an options file (`refine.<field>`).
    pub fn validate(&self) -> Result<(), String> {
        let counts = [
            ("rays_per_iteration", self.rays_per_iteration, 1, 1 << 20),
            ("samples_per_ray", self.samples_per_ray, 1, 1024),
            ("rebuild_every", self.rebuild_every, 1, usize::MAX),
        ];
        for (field, value, lo, hi) in counts {
            if !(lo..=hi).contains(&value) {
                let upper = if hi == usize::MAX { "".to_string() } else { format!(" to {hi}") };
                return Err(format!("field `refine.{field}`: {value}, expected {lo}{upper}"));
            }
        }
        let numbers = [
            ("band", self.band, 0.5, 64.0, false),
            ("dilate_pixels", self.dilate_pixels, 0.0, 256.0, true),
            ("colour_weight", self.colour_weight, 0.0, 1e6, true),
            ("mask_weight", self.mask_weight, 0.0, 1e6, true),
            ("eikonal_weight", self.eikonal_weight, 0.0, 1e6, true),
            ("smoothness_weight", self.smoothness_weight, 0.0, 1e6, true),
            ("sdf_step", self.sdf_step, 0.0, 10.0, false),
            ("colour_step", self.colour_step, 0.0, 10.0, false),
            ("hull_slack", self.hull_slack, 0.0, 64.0, true),
        ];
        for (field, value, lo, hi, zero_allowed) in numbers {
            let above = if zero_allowed { value >= lo } else { value > lo };
            if !(above && value <= hi) {
                let open = if zero_allowed { "[" } else { "(" };
                return Err(format!("field `refine.{field}`: {value}, expected a number in {open}{lo}, {hi}]"));
            }
        }
        Ok(())
    }
}

/// The refined field: signed distance and colour on one grid.
pub struct Field {
    pub shape: GridShape,
    pub sdf: Vec<f32>,
    /// RGB per node, interleaved (`3 * node + channel`).
    pub colour: Vec<f32>,
    /// The learned NeuS sharpness (1 / standard deviation of the surface density).
    pub s: f32,
}

impl Field {
    /// Trilinear colour at the corners.
    pub fn colour_at(&self, corners: &Corners) -> Vec3 {
        (0..8)
            .map(|j| {
                let i = 3 * corners.index[j];
                Vec3::new(self.colour[i], self.colour[i + 1], self.colour[i + 2]) * corners.weight[j]
            })
            .sum()
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LevelReport {
    pub resolution: u32,
    pub iterations: usize,
    pub seconds: f64,
    /// Means over the level's last tenth of iterations.
    pub colour_loss: f32,
    pub mask_loss: f32,
    pub eikonal_loss: f32,
    pub s: f32,
}

struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    step: i32,
}

impl Adam {
    fn new(len: usize) -> Adam {
        Adam { m: vec![0.0; len], v: vec![0.0; len], step: 0 }
    }

    fn update(&mut self, params: &mut [f32], grad: &[f32], nodes: &[usize], lr: f32, channels: usize) {
        let (b1, b2) = (0.9f32, 0.99f32);
        let c1 = 1.0 - b1.powi(self.step);
        let c2 = 1.0 - b2.powi(self.step);
        for &n in nodes {
            for k in n * channels..(n + 1) * channels {
                self.m[k] = b1 * self.m[k] + (1.0 - b1) * grad[k];
                self.v[k] = b2 * self.v[k] + (1.0 - b2) * grad[k] * grad[k];
                params[k] -= lr * (self.m[k] / c1) / ((self.v[k] / c2).sqrt() + 1e-12);
            }
        }
    }
}

/// What one ray adds to the gradients.
#[derive(Default)]
struct RayResult {
    sdf: Vec<(u32, f32)>,
    colour: Vec<(u32, Vec3)>,
    s: f32,
    colour_loss: f32,
    mask_loss: f32,
}

/// Ray parameter range inside the grid's box, if any.
fn box_range(shape: &GridShape, origin: Vec3, dir: Vec3) -> Option<(f32, f32)> {
    let inv = dir.recip();
    let (a, b) = ((shape.min - origin) * inv, (shape.max() - origin) * inv);
    let (t0, t1) = (a.min(b).max_element().max(0.0), a.max(b).min_element());
    (t1 > t0).then_some((t0, t1))
}

/// Where the ray first enters the zero level, or where it comes closest to it.
fn find_crossing(sdf: &[f32], shape: &GridShape, origin: Vec3, dir: Vec3, t0: f32, t1: f32) -> (f32, f32) {
    let step = shape.spacing;
    let mut t_prev = t0;
    let mut f_prev = sample(sdf, &shape.corners(origin + dir * t0));
    let (mut best_t, mut best_f) = (t0, f_prev);
    let mut t = t0 + step;
    while t <= t1 {
        let f = sample(sdf, &shape.corners(origin + dir * t));
        if f_prev > 0.0 && f <= 0.0 {
            return (t_prev + step * f_prev / (f_prev - f), 0.0);
        }
        if f < best_f {
            (best_t, best_f) = (t, f);
        }
        (t_prev, f_prev) = (t, f);
        t += step;
    }
    (best_t, best_f)
}

struct RayContext<'a> {
    views: &'a [View],
    field: &'a Field,
    options: &'a RefineOptions,
}

impl RayContext<'_> {
    fn trace(&self, view: usize, pixel: Vec2, jitter: f32) -> RayResult {
        let (field, shape, o) = (self.field, &self.field.shape, self.options);
        let v = &self.views[view];
        let (x, y) = ((pixel.x as usize).min(v.width - 1), (pixel.y as usize).min(v.height - 1));
        let target_mask = if v.mask_at(x, y) { 1.0 } else { 0.0 };
        let (origin, dir) = v.camera.pixel_ray(pixel);
        let Some((t0, t1)) = box_range(shape, origin, dir) else { return RayResult::default() };
        let (centre, closest) = find_crossing(&field.sdf, shape, origin, dir, t0, t1);
        let half = o.band * shape.spacing;
        if target_mask == 0.0 && closest > 2.0 * half {
            return RayResult::default(); // far from any surface: already transparent
        }
        let k = o.samples_per_ray;
        let dt = 2.0 * half / k as f32;
        let start = centre - half + jitter * dt;
        let points: Vec<Corners> = (0..=k).map(|i| shape.corners(origin + dir * (start + dt * i as f32))).collect();
        let mids: Vec<Corners> =
            (0..k).map(|i| shape.corners(origin + dir * (start + dt * (i as f32 + 0.5)))).collect();
        let f: Vec<f32> = points.iter().map(|c| sample(&field.sdf, c)).collect();
        let c: Vec<Vec3> = mids.iter().map(|m| field.colour_at(m)).collect();
        let rendered = neus::render(&f, &c, field.s);
        let rgb = Vec3::from_array(v.rgb[y * v.width + x]);
        let opacity = rendered.opacity.clamp(1e-4, 1.0 - 1e-4);
        let mask_loss = -(target_mask * opacity.ln() + (1.0 - target_mask) * (1.0 - opacity).ln());
        let d_opacity = o.mask_weight * (opacity - target_mask) / (opacity * (1.0 - opacity));
        let (colour_loss, d_colour) = if target_mask > 0.0 {
            let diff = rendered.colour - rgb;
            (diff.abs().element_sum() / 3.0, o.colour_weight * diff.signum() / 3.0)
        } else {
            (0.0, Vec3::ZERO)
        };
        let g = neus::backward(&f, &c, field.s, &rendered, d_colour, d_opacity);
        let mut result = RayResult { s: g.s, colour_loss, mask_loss, ..Default::default() };
        for (corners, &d) in points.iter().zip(&g.sdf) {
            if d != 0.0 {
                (0..8).for_each(|j| result.sdf.push((corners.index[j] as u32, d * corners.weight[j])));
            }
        }
        for (corners, d) in mids.iter().zip(&g.colour) {
            if *d != Vec3::ZERO {
                (0..8).for_each(|j| result.colour.push((corners.index[j] as u32, *d * corners.weight[j])));
            }
        }
        result
    }
}

/// Pixels each view may draw a ray through: the silhouette dilated by `dilate` pixels.
fn candidate_pixels(views: &[View], dilate: f32) -> Vec<Vec<u32>> {
    views
        .iter()
        .map(|v| (0..v.signed_distance.len() as u32).filter(|&i| v.signed_distance[i as usize] < dilate).collect())
        .collect()
}

fn band_nodes(sdf: &[f32], shape: &GridShape, width: f32) -> Vec<usize> {
    let limit = width * shape.spacing;
    (0..sdf.len()).filter(|&i| sdf[i].abs() < limit).collect()
}

/// Refines `hull` (a signed distance on `hull_shape`) against the views.
pub fn refine(
    views: &[View],
    hull: &[f32],
    hull_shape: &GridShape,
    hull_tolerance: usize,
    options: &RefineOptions,
    progress: &indicatif::ProgressBar,
) -> (Field, Vec<LevelReport>) {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let candidates = candidate_pixels(views, options.dilate_pixels);
    let total: usize = candidates.iter().map(|c| c.len()).sum();
    let mut field = Field {
        shape: *hull_shape,
        sdf: hull.to_vec(),
        colour: vec![0.5; 3 * hull.len()],
        s: 1.0 / hull_shape.spacing,
    };
    let mut reports = Vec::new();
    let mut log_s_adam = (0.0f32, 0.0f32);
    for &(resolution, iterations) in &options.levels {
        let started = std::time::Instant::now();
        let shape = hull_shape.with_resolution(resolution);
        let hull_here = hull_grid(views, &shape, hull_tolerance);
        let limit: Vec<f32> = hull_here.iter().map(|&d| d - options.hull_slack * shape.spacing).collect();
        let resampled = resample(&field.sdf, &field.shape, &shape);
        let sdf = redistance(&resampled.iter().zip(&limit).map(|(&d, &l)| d.max(l)).collect::<Vec<_>>(), &shape, 1.5);
        let colour = (0..shape.len())
            .into_par_iter()
            .flat_map_iter(|i| field.colour_at(&field.shape.corners(shape.node(i))).to_array())
            .collect();
        // s at least as sharp as the previous level's, at most a twentieth of a node.
        field = Field { shape, sdf, colour, s: field.s.max(1.0 / shape.spacing) };
        let mut band = band_nodes(&field.sdf, &shape, 2.0 * options.band + 2.0);
        let mut sdf_adam = Adam::new(shape.len());
        let mut colour_adam = Adam::new(3 * shape.len());
        let mut sdf_grad = vec![0.0f32; shape.len()];
        let mut colour_grad = vec![0.0f32; 3 * shape.len()];
        let (mut sum_colour, mut sum_mask, mut sum_eik, mut counted) = (0.0f32, 0.0f32, 0.0f32, 0usize);
        for it in 0..iterations {
            if it > 0 && it % options.rebuild_every == 0 {
                field.sdf = redistance(&field.sdf, &shape, 2.0);
                band = band_nodes(&field.sdf, &shape, 2.0 * options.band + 2.0);
            }
            let rays: Vec<(usize, Vec2, f32)> = (0..options.rays_per_iteration)
                .map(|_| {
                    let mut pick = rng.random_range(0..total);
                    let mut view = 0;
                    while pick >= candidates[view].len() {
                        pick -= candidates[view].len();
                        view += 1;
                    }
                    let i = candidates[view][pick] as usize;
                    let w = views[view].width;
                    let pixel = Vec2::new((i % w) as f32 + rng.random::<f32>(), (i / w) as f32 + rng.random::<f32>());
                    (view, pixel, rng.random::<f32>())
                })
                .collect();
            let context = RayContext { views, field: &field, options };
            let results: Vec<RayResult> = rays.par_iter().map(|&(v, p, j)| context.trace(v, p, j)).collect();
            sdf_grad.iter_mut().for_each(|g| *g = 0.0);
            colour_grad.iter_mut().for_each(|g| *g = 0.0);
            let scale = 1.0 / rays.len() as f32;
            let (mut d_s, mut colour_loss, mut mask_loss) = (0.0f32, 0.0f32, 0.0f32);
            for r in &results {
                r.sdf.iter().for_each(|&(i, d)| sdf_grad[i as usize] += d * scale);
                for &(i, d) in &r.colour {
                    let i = 3 * i as usize;
                    colour_grad[i] += d.x * scale;
                    colour_grad[i + 1] += d.y * scale;
                    colour_grad[i + 2] += d.z * scale;
                }
                d_s += r.s * scale;
                colour_loss += r.colour_loss * scale;
                mask_loss += r.mask_loss * scale;
            }
            let regularised: Vec<usize> = if band.len() > 32_768 {
                (0..32_768).map(|_| band[rng.random_range(0..band.len())]).collect()
            } else {
                band.clone()
            };
            let eik = eikonal(&field.sdf, &shape, &regularised, options.eikonal_weight, &mut sdf_grad);
            smoothness(&field.sdf, &shape, &regularised, options.smoothness_weight, &mut sdf_grad);

            let progress_in_level = it as f32 / iterations.max(1) as f32;
            let decay = 0.1f32.powf(progress_in_level);
            sdf_adam.step += 1;
            colour_adam.step += 1;
            sdf_adam.update(&mut field.sdf, &sdf_grad, &band, options.sdf_step * shape.spacing * decay, 1);
            band.iter().for_each(|&n| field.sdf[n] = field.sdf[n].max(limit[n]));
            colour_adam.update(&mut field.colour, &colour_grad, &band, options.colour_step * decay, 3);
            // ln s by Adam too: d/d(ln s) = s * d/ds.
            let g = d_s * field.s;
            log_s_adam = (0.9 * log_s_adam.0 + 0.1 * g, 0.99 * log_s_adam.1 + 0.01 * g * g);
            let ln_s = field.s.ln() - 0.01 * log_s_adam.0 / (log_s_adam.1.sqrt() + 1e-12);
            field.s = ln_s.exp().clamp(0.5 / shape.spacing, 20.0 / shape.spacing);

            if it >= iterations - iterations / 10 - 1 {
                (sum_colour, sum_mask, sum_eik, counted) =
                    (sum_colour + colour_loss, sum_mask + mask_loss, sum_eik + eik, counted + 1);
            }
            progress.inc(1);
            if it % 20 == 0 {
                progress.set_message(format!(
                    "{resolution}^3: colour {colour_loss:.4}, mask {mask_loss:.4}, eikonal {eik:.4}, 1/s {:.2} nodes",
                    1.0 / (field.s * shape.spacing)
                ));
            }
        }
        field.sdf = redistance(&field.sdf, &shape, 2.0);
        let n = counted.max(1) as f32;
        let report = LevelReport {
            resolution,
            iterations,
            seconds: started.elapsed().as_secs_f64(),
            colour_loss: sum_colour / n,
            mask_loss: sum_mask / n,
            eikonal_loss: sum_eik / n,
            s: field.s,
        };
        tracing::info!(
            "refine {resolution}^3: {iterations} iterations in {:.1} s, colour L1 {:.4}, mask BCE {:.4}, eikonal {:.4}",
            report.seconds,
            report.colour_loss,
            report.mask_loss,
            report.eikonal_loss
        );
        reports.push(report);
    }
    (field, reports)
}
