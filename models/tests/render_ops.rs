//! `rasterize`, `interpolate` and the silhouette loss: gradients against central finite
//! differences on every compiled device, ndarray against wgpu, and recovery of a mis-posed
//! or displaced CesiumMan from its own masks and images.

use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use glam::{Affine3A, Vec3};
use vinecs::Camera;
use vinecs::distance_transform::SilhouetteDistances;
use vinecs::rasterizer::{rasterize_views, triangle_at};
use vinecs::skeleton::Pose;
use vinecs_datasets::Character;
use vinecs_datasets::generator::{self, render, rig};
use vinecs_models::ComputeDevice;
use vinecs_models::ops::{
    SilhouetteTarget, SilhouetteTargets, Topology, interpolate, lbs, rasterize, silhouette, silhouette_loss,
};
use vinecs_models::projection::CameraTensors;

const NEAR: f32 = 0.1;
const FAR: f32 = 20.0;

fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

fn devices() -> Vec<(ComputeDevice, Device)> {
    ComputeDevice::compiled().into_iter().map(|d| (d, d.burn_device().unwrap())).collect()
}

/// A wavy 5 x 5 grid of vertices in clip space of two views (w between 1 and 2.5), 32 faces.
fn grid_scene() -> (Vec<f32>, Arc<Topology>, usize, usize) {
    let (size, width, height) = (5usize, 40usize, 36usize);
    let mut faces = Vec::new();
    for y in 0..size - 1 {
        for x in 0..size - 1 {
            let i = (y * size + x) as u32;
            faces.push([i, i + 1, i + size as u32]);
            faces.push([i + 1, i + size as u32 + 1, i + size as u32]);
        }
    }
    let mut clip = Vec::new();
    for view in 0..2 {
        for y in 0..size {
            for x in 0..size {
                let w = 1.0 + 0.3 * x as f32 + 0.07 * y as f32 + 0.2 * view as f32;
                let px = 3.0 + 8.2 * x as f32 + 1.3 * (y as f32 * 1.7).sin() + view as f32;
                let py = 2.0 + 7.9 * y as f32 + 1.1 * (x as f32 * 2.3).cos();
                clip.extend_from_slice(&[px * w, py * w, 0.1 * (x + y) as f32 * w - 0.5 * w, w]);
            }
        }
    }
    (clip, Topology::new(faces), width, height)
}

fn pseudo_random(count: usize, seed: u32) -> Vec<f32> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn interpolate_gradients_match_finite_differences() {
    let (clip_values, topology, width, height) = grid_scene();
    let n = clip_values.len() / 8;
    for (name, device) in devices() {
        for shared in [true, false] {
            let attribute_shape: Vec<usize> = if shared { vec![n, 3] } else { vec![2, n, 3] };
            let attribute_values = pseudo_random(attribute_shape.iter().product(), 7);
            let weights = Tensor::<4>::from_data(
                TensorData::new(pseudo_random(2 * height * width * 3, 11), [2, height, width, 3]),
                &device,
            );
            let raster = rasterize(
                Tensor::<3>::from_data(TensorData::new(clip_values.clone(), [2, n, 4]), &device),
                &topology,
                height,
                width,
            );
            let covered = to_vec(raster.clone()).chunks(4).filter(|p| p[3] > 0.0).count();
            assert!(covered > 1500, "{name}: only {covered} pixels covered");
            let loss_of = |attributes: &[f32], clip: &[f32], autodiff: bool| {
                let dev = if autodiff { device.clone().autodiff() } else { device.clone() };
                let a = Tensor::<3>::from_data(
                    TensorData::new(attributes.to_vec(), if shared { vec![1, n, 3] } else { vec![2, n, 3] }),
                    &dev,
                );
                let c = Tensor::<3>::from_data(TensorData::new(clip.to_vec(), [2, n, 4]), &dev);
                let (a, c) = if autodiff { (a.require_grad(), c.require_grad()) } else { (a, c) };
                let r = Tensor::<4>::from_data(raster.clone().into_data(), &dev);
                let image = if shared {
                    interpolate(a.clone().reshape([n, 3]), c.clone(), r, &topology)
                } else {
                    interpolate(a.clone(), c.clone(), r, &topology)
                };
                let loss = (image * Tensor::<4>::from_data(weights.clone().into_data(), &dev)).sum();
                (loss, a, c)
            };
            let (loss, a, c) = loss_of(&attribute_values, &clip_values, true);
            let grads = loss.backward();
            let grad_a = to_vec(a.grad(&grads).unwrap());
            let grad_c = to_vec(c.grad(&grads).unwrap());
            let value =
                |attributes: &[f32], clip: &[f32]| loss_of(attributes, clip, false).0.into_scalar::<f32>() as f64;
            for k in (0..attribute_values.len()).step_by(7) {
                let (mut plus, mut minus) = (attribute_values.clone(), attribute_values.clone());
                plus[k] += 0.1;
                minus[k] -= 0.1;
                let fd = (value(&plus, &clip_values) - value(&minus, &clip_values)) / 0.2;
                assert!(
                    (fd - grad_a[k] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                    "{name} shared={shared}: attribute {k}: fd {fd} vs {}",
                    grad_a[k]
                );
            }
            let mut checked = 0;
            for k in (0..clip_values.len()).filter(|k| k % 4 != 2).step_by(3) {
                let eps = 0.02 * clip_values[k - k % 4 + 3];
                let (mut plus, mut minus) = (clip_values.clone(), clip_values.clone());
                plus[k] += eps;
                minus[k] -= eps;
                let fd = (value(&attribute_values, &plus) - value(&attribute_values, &minus)) / (2.0 * eps as f64);
                assert!(
                    (fd - grad_c[k] as f64).abs() < 2e-2 * (1.0 + fd.abs()),
                    "{name} shared={shared}: clip {k}: fd {fd} vs {}",
                    grad_c[k]
                );
                checked += (fd.abs() > 1e-2) as usize;
            }
            assert!(checked > 10, "{name}: too few clip coordinates with a gradient ({checked})");
        }
    }
}

/// CesiumMan, 8 views around it at `resolution` pixels.
fn cesium_scene(resolution: u32) -> (Character, Vec<Camera>, Arc<Topology>) {
    let character = vinecs_datasets::default_capture::cesium_man().unwrap();
    let (lo, hi) = character.mesh.bounds();
    let centre = (lo + hi) / 2.0;
    let cameras = rig::two_rings(8, resolution, centre, (hi - lo).length() / 2.0 * 1.1, generator::UP);
    let topology = Topology::new(character.mesh.faces.clone());
    (character, cameras, topology)
}

fn clip_of(points: &[Vec3], cameras: &[Camera]) -> Vec<f32> {
    cameras.iter().flat_map(|cam| points.iter().flat_map(|&p| cam.clip(p, NEAR, FAR))).collect()
}

fn targets_of(points: &[Vec3], cameras: &[Camera], topology: &Topology) -> (Arc<SilhouetteTargets>, Vec<Vec<bool>>) {
    let clip = clip_of(points, cameras);
    let (w, h) = (cameras[0].width as usize, cameras[0].height as usize);
    let as4: Vec<[f32; 4]> = clip.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    let raster = rasterize_views(&as4, points.len(), &topology.faces, w, h);
    let masks: Vec<Vec<bool>> =
        raster.chunks(w * h).map(|view| view.iter().map(|p| triangle_at(p).is_some()).collect()).collect();
    let views = masks.iter().map(|m| Arc::new(SilhouetteTarget::new(&SilhouetteDistances::new(m, w, h)))).collect();
    (Arc::new(SilhouetteTargets { views, radius: 0.05 * h as f32, data_to_model_weight: 1.0, robust: 0.0 }), masks)
}

fn mean_iou(points: &[Vec3], cameras: &[Camera], topology: &Topology, masks: &[Vec<bool>]) -> f32 {
    let (_, model) = targets_of(points, cameras, topology);
    let iou: f32 = model
        .iter()
        .zip(masks)
        .map(|(a, b)| {
            let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
            let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
            inter as f32 / union.max(1) as f32
        })
        .sum();
    iou / masks.len() as f32
}

#[test]
fn silhouette_gradient_matches_finite_differences() {
    let (character, cameras, _) = cesium_scene(96);
    let cameras = &cameras[..3];
    // Welded, as templates are: the file's seam duplicates would tie in the nearest-vertex
    // search of the data-to-model term, a kink that finite differences cannot check.
    let welded = vinecs::decimate::weld(&character.mesh);
    let topology = Topology::new(welded.mesh.faces.clone());
    let weld = |points: Vec<Vec3>| -> Vec<Vec3> { welded.source.iter().map(|&i| points[i as usize]).collect() };
    let mut pose = Pose::rest(character.skeleton.len());
    let (squared, _) = targets_of(&weld(generator::pose_character(&character, &pose)), cameras, &topology);
    pose.root_translation = Vec3::new(0.03, -0.02, 0.015);
    let points = weld(generator::pose_character(&character, &pose));
    let clip = clip_of(&points, cameras);
    let n = points.len();
    let (w, h) = (cameras[0].width as usize, cameras[0].height as usize);
    let as4: Vec<[f32; 4]> = clip.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    let raster: Vec<f32> = rasterize_views(&as4, n, &topology.faces, w, h).into_iter().flatten().collect();
    let dims = [cameras.len(), n, 4];
    // The squared residuals of DDC, and the Huber function at 1 pixel, which most residuals of
    // this 3 cm shift exceed.
    for robust in [0.0, 1.0] {
        let targets = Arc::new(SilhouetteTargets { robust, ..(*squared).clone() });
        check_silhouette_gradient(&clip, &dims, &raster, &topology, &targets, cameras.len(), (w, h));
    }
}

/// The silhouette loss's gradient at `clip` against central finite differences, and the op on
/// every device against the host computation.
fn check_silhouette_gradient(
    clip: &[f32],
    dims: &[usize; 3],
    raster: &[f32],
    topology: &Arc<Topology>,
    targets: &Arc<SilhouetteTargets>,
    views: usize,
    (w, h): (usize, usize),
) {
    let (loss, grad) = silhouette::loss_and_gradient(clip, dims, raster, topology, targets);
    assert!(loss > 0.0);
    // Partial derivatives of outline vertices' x, y and w. The loss is only piecewise smooth:
    // kinks where an edge point's nearest outline vertex changes or a vertex crosses between
    // pixel cells of the distance field, jumps where rho flips. So each coordinate is tried at
    // a few step sizes; it counts as smooth at a step where the one-sided differences agree,
    // and there the analytic partial must match. Most (60%) must be smooth at one of the steps.
    let at = |c: &[f32]| silhouette::loss_and_gradient(c, dims, raster, topology, targets).0;
    let base = at(clip);
    let active: Vec<usize> = (0..clip.len()).filter(|&k| k % 4 != 2 && grad[k] != 0.0).collect();
    assert!(active.len() > 100, "only {} coordinates with a gradient", active.len());
    // Partials far below the largest are resolved only to f32 steps of the coordinates.
    let floor = 1e-3 * active.iter().map(|&k| grad[k].abs() as f64).fold(0.0, f64::max);
    let (mut smooth, mut sampled) = (0, 0);
    for &k in active.iter().step_by(active.len() / 60) {
        sampled += 1;
        let analytic = grad[k] as f64;
        for relative in [1e-4f32, 3e-5, 1e-5] {
            let step = relative * clip[k - k % 4 + 3];
            let (mut plus, mut minus) = (clip.to_vec(), clip.to_vec());
            plus[k] += step;
            minus[k] -= step;
            let right = (at(&plus) - base) / (plus[k] - clip[k]) as f64;
            let left = (base - at(&minus)) / (clip[k] - minus[k]) as f64;
            if (right - left).abs() <= 1e-2 * right.abs().max(left.abs()) + floor {
                smooth += 1;
                let fd = (right + left) / 2.0;
                assert!(
                    (fd - analytic).abs() < 2e-2 * fd.abs().max(analytic.abs()) + floor,
                    "clip {k}: fd {fd} vs analytic {analytic}"
                );
                break;
            }
        }
    }
    assert!(smooth * 10 >= sampled * 6, "only {smooth} of {sampled} sampled coordinates are locally smooth");
    println!("robust {}: {smooth} of {sampled} sampled coordinates smooth, all matching", targets.robust);
    // The op on every device gives the same loss and, under autodiff, the same gradient.
    for (name, device) in devices() {
        let dev = device.autodiff();
        let c = Tensor::<3>::from_data(TensorData::new(clip.to_vec(), *dims), &dev).require_grad();
        let r = Tensor::<4>::from_data(TensorData::new(raster.to_vec(), [views, h, w, 4]), &dev);
        let l = silhouette_loss(c.clone(), r, topology, targets);
        let value = to_vec(l.clone())[0];
        assert!((value as f64 - loss).abs() < 1e-6 * loss.max(1.0), "{name}: {value} vs {loss}");
        let g = to_vec(c.grad(&(l * 2.0).sum().backward()).unwrap());
        for (a, b) in g.iter().zip(&grad) {
            assert!((a - 2.0 * b).abs() < 1e-6 + 1e-4 * b.abs(), "{name}: {a} vs 2 x {b}");
        }
    }
}

#[test]
fn rasterize_and_interpolate_agree_across_devices() {
    let (character, cameras, topology) = cesium_scene(128);
    let points = generator::pose_character(&character, &character.sample_clip(0, 30.0, 1, 0.4)[0]);
    let clip = clip_of(&points, &cameras);
    let n = points.len();
    let colours: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    let outputs: Vec<(Vec<f32>, Vec<f32>)> = devices()
        .into_iter()
        .map(|(_, device)| {
            let c = Tensor::<3>::from_data(TensorData::new(clip.clone(), [8, n, 4]), &device);
            let r = rasterize(c.clone(), &topology, 128, 128);
            let image = interpolate(
                Tensor::<2>::from_data(TensorData::new(colours.clone(), [n, 3]), &device),
                c,
                r.clone(),
                &topology,
            );
            (to_vec(r), to_vec(image))
        })
        .collect();
    let (reference_raster, reference_image) = &outputs[0];
    let covered = reference_raster.chunks(4).filter(|p| p[3] > 0.0).count();
    assert!(covered > 8 * 128 * 128 / 20, "only {covered} pixels covered");
    if outputs.len() < 2 {
        eprintln!("SKIPPED: only {} is compiled in, so there is no second device to compare with", devices()[0].0);
        return;
    }
    for (raster, image) in &outputs[1..] {
        // A pixel centre on an edge shared by two triangles may go to either (floating-point
        // ties), so a few ids may differ; their values are compared where the ids agree.
        let equal = raster.chunks(4).zip(reference_raster.chunks(4)).filter(|(a, b)| a[3] == b[3]).count();
        println!("triangle ids equal on {equal} of {} pixels ({covered} covered)", 8 * 128 * 128);
        assert!(equal as f32 >= 0.999 * (8 * 128 * 128) as f32, "triangle ids equal on {equal} pixels");
        for (a, b) in raster.chunks(4).zip(reference_raster.chunks(4)).filter(|(a, b)| a[3] == b[3]) {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-4, "raster {a:?} vs {b:?}");
            }
        }
        for (a, b) in image.iter().zip(reference_image) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }
}

/// `G(theta)` for the joints as `[1, J, 3, 4]` row-major values.
fn transforms_of(character: &Character, pose: &Pose) -> Vec<f32> {
    let rest = Pose::rest(character.skeleton.len());
    character
        .skeleton
        .skinning_transforms(&rest, pose)
        .iter()
        .flat_map(|t: &Affine3A| {
            let m = t.matrix3;
            let c = t.translation;
            [
                m.x_axis.x, m.y_axis.x, m.z_axis.x, c.x, m.x_axis.y, m.y_axis.y, m.z_axis.y, c.y, m.x_axis.z,
                m.y_axis.z, m.z_axis.z, c.z,
            ]
        })
        .collect()
}

/// The parameters being optimised: root translation and the rotations of `joints`.
fn apply(base: &Pose, joints: &[usize], theta: &[f32]) -> Pose {
    let mut pose = base.clone();
    pose.root_translation += Vec3::new(theta[0], theta[1], theta[2]);
    for (k, &j) in joints.iter().enumerate() {
        pose.rotations[j] += Vec3::new(theta[3 + 3 * k], theta[4 + 3 * k], theta[5 + 3 * k]);
    }
    pose
}

#[test]
fn silhouette_loss_alone_recovers_a_misposed_character() {
    let (character, cameras, topology) = cesium_scene(128);
    let j = character.skeleton.len();
    let n = character.mesh.vertex_count();
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    let target_pose = character.sample_clip(0, 30.0, 1, 0.6)[0].clone();
    let (targets, masks) = targets_of(&generator::pose_character(&character, &target_pose), &cameras, &topology);
    // The three non-root joints that move the most vertices.
    let mut dominated = vec![0usize; j];
    for row in character.weights.chunks(j) {
        dominated[(0..j).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap()] += 1;
    }
    let mut joints: Vec<usize> = (1..j).collect();
    joints.sort_by_key(|&k| std::cmp::Reverse(dominated[k]));
    joints.truncate(3);
    let offset = [0.12, -0.08, 0.06, 0.35, -0.2, 0.1, -0.25, 0.3, 0.2, 0.3, 0.25, -0.3];
    let mut theta: Vec<f32> = offset.to_vec();
    let start = mean_iou(
        &generator::pose_character(&character, &apply(&target_pose, &joints, &theta)),
        &cameras,
        &topology,
        &masks,
    );
    let vertices = Tensor::<2>::from_data(
        TensorData::new(character.mesh.positions.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>(), [n, 3]),
        &device,
    );
    let weights = Tensor::<3>::from_data(TensorData::new(character.weights.clone(), [1, n, j]), &device);
    let cams: Vec<&Camera> = cameras.iter().collect();
    let camera_tensors = CameraTensors::new(&cams, NEAR, FAR, &device);
    // Adam on theta; d loss / d theta = <d loss / d G, d G / d theta>, the latter by central
    // differences of the forward kinematics.
    let (mut m, mut v) = (vec![0f32; theta.len()], vec![0f32; theta.len()]);
    let rates: Vec<f32> = (0..theta.len()).map(|k| if k < 3 { 0.004 } else { 0.015 }).collect();
    for step in 1..=250 {
        let pose = apply(&target_pose, &joints, &theta);
        let g = Tensor::<4>::from_data(TensorData::new(transforms_of(&character, &pose), [1, j, 3, 4]), &device)
            .require_grad();
        let clip = camera_tensors.clip(lbs(vertices.clone(), weights.clone(), g.clone()));
        let raster = rasterize(clip.clone(), &topology, 128, 128);
        let loss = silhouette_loss(clip, raster, &topology, &targets);
        let grad_g = to_vec(g.grad(&loss.backward()).unwrap());
        for k in 0..theta.len() {
            let h = 1e-3;
            let (mut plus, mut minus) = (theta.clone(), theta.clone());
            plus[k] += h;
            minus[k] -= h;
            let (tp, tm) = (
                transforms_of(&character, &apply(&target_pose, &joints, &plus)),
                transforms_of(&character, &apply(&target_pose, &joints, &minus)),
            );
            let d: f32 = grad_g.iter().zip(tp.iter().zip(&tm)).map(|(g, (p, q))| g * (p - q) / (2.0 * h)).sum();
            m[k] = 0.9 * m[k] + 0.1 * d;
            v[k] = 0.999 * v[k] + 0.001 * d * d;
            let (mh, vh) = (m[k] / (1.0 - 0.9f32.powi(step)), v[k] / (1.0 - 0.999f32.powi(step)));
            theta[k] -= rates[k] * mh / (vh.sqrt() + 1e-12);
        }
    }
    let end = mean_iou(
        &generator::pose_character(&character, &apply(&target_pose, &joints, &theta)),
        &cameras,
        &topology,
        &masks,
    );
    println!("mean IoU over 8 views: {start:.3} -> {end:.3}; theta {theta:?}");
    assert!(start < 0.7, "the mis-pose is too small: IoU {start}");
    assert!(end > 0.95, "IoU {start} -> {end}");
}

#[test]
fn rendering_loss_alone_recovers_a_translation() {
    let (character, cameras, topology) = cesium_scene(128);
    let n = character.mesh.vertex_count();
    let device = ComputeDevice::default_compiled().burn_device().unwrap().autodiff();
    let pose = character.sample_clip(0, 30.0, 1, 0.3)[0].clone();
    let points = generator::pose_character(&character, &pose);
    let normals = character.mesh.vertex_normals_of(&points);
    let appearance = render::Appearance::new(&character);
    let lighting = render::Lighting { to_light: Vec3::Z, ambient: 1.0, background: [0, 0, 0] };
    let images: Vec<f32> = cameras
        .iter()
        .flat_map(|cam| render::render_view(&appearance, &points, &normals, cam, &lighting, (NEAR, FAR)).rgb.into_raw())
        .map(|c| c as f32 / 255.0)
        .collect();
    let target = Tensor::<4>::from_data(TensorData::new(images, [8, 128, 128, 3]), &device);
    let colours: Vec<f32> = appearance.vertex_albedo().iter().flat_map(|c| c.to_array()).collect();
    let colours = Tensor::<2>::from_data(TensorData::new(colours, [n, 3]), &device);
    let posed = Tensor::<3>::from_data(
        TensorData::new(points.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>(), [1, n, 3]),
        &device,
    );
    let cams: Vec<&Camera> = cameras.iter().collect();
    let camera_tensors = CameraTensors::new(&cams, NEAR, FAR, &device);
    let truth = [0.0f32; 3];
    let mut shift = [0.025f32, -0.02, 0.015];
    let start = shift;
    let (mut m, mut v) = ([0f32; 3], [0f32; 3]);
    for step in 1..=150 {
        let t = Tensor::<3>::from_data(TensorData::new(shift.to_vec(), [1, 1, 3]), &device).require_grad();
        let clip = camera_tensors.clip(posed.clone() + t.clone());
        let raster = rasterize(clip.clone(), &topology, 128, 128);
        let covered = raster.clone().narrow(3, 3, 1).greater_elem(0.0).float();
        let image = interpolate(colours.clone(), clip, raster, &topology);
        let loss = ((image - target.clone()).abs() * covered.clone()).sum() / covered.sum().add_scalar(1.0);
        let d = to_vec(t.grad(&loss.backward()).unwrap());
        for k in 0..3 {
            m[k] = 0.9 * m[k] + 0.1 * d[k];
            v[k] = 0.999 * v[k] + 0.001 * d[k] * d[k];
            let (mh, vh) = (m[k] / (1.0 - 0.9f32.powi(step)), v[k] / (1.0 - 0.999f32.powi(step)));
            shift[k] -= 0.001 * mh / (vh.sqrt() + 1e-12);
        }
    }
    let error =
        |s: [f32; 3]| ((s[0] - truth[0]).powi(2) + (s[1] - truth[1]).powi(2) + (s[2] - truth[2]).powi(2)).sqrt();
    println!("translation error {:.4} m -> {:.4} m ({shift:?})", error(start), error(shift));
    assert!(error(shift) < 1e-3, "translation error {} -> {} m, not under 1 mm", error(start), error(shift));
}
