//! Motion-dependent offsets of loose garments: a skirt's hem swings with the motion, not with
//! the pose, so no skinning follows it. As DDC's per-vertex offset network (Habermann et al.,
//! Real-time Deep Dynamic Characters, 2021), a network maps a canonical point and the motion
//! of the last three frames (`vinecs_kinematics::motion_features`, with the normalised pose
//! of the frame itself) to a canonical offset of the point, applied before skinning:
//! `v(t) = LBS(x + o(gamma(x), theta_t, m_t), W(x, theta_t))`. The last layer starts at zero,
//! so a character starts as its skinning alone.
//!
//! Two forms. `per point`: one MLP of the point's features and the frame's, evaluated at every
//! point for every frame. `basis` of rank K: `o_a(x) = sum_k B_{a k}(x) c_{a k}(theta, m)` for
//! each axis `a`, K offsets per point from an MLP of the point alone and their coefficients
//! from an MLP of the frame alone, so that a runtime computes the basis once per point set and
//! a frame costs `3 K` multiply-adds per point (a garment's swing has few modes, as the
//! corrective morph targets a GLB carries have).

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::PositionalEncoding;
use super::mlp::Mlp;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MotionOffsetNetConfig {
    pub encoding: PositionalEncoding,
    /// Length of the normalised pose, `3 J`.
    pub pose_dims: usize,
    /// Per value of the motion features (`6 J + 8`), the factor that brings it to unit size:
    /// one per group (`vinecs_kinematics::motion_groups`), the inverse of the group's root
    /// mean square over the training frames.
    pub motion_scale: Vec<f32>,
    pub hidden: usize,
    pub depth: usize,
    /// Output scale in metres (the network's raw output is multiplied by it).
    pub scale: f32,
    /// Whether the network sees the normalised pose besides the motion.
    pub pose_input: bool,
    /// Whether a still motion has no offsets: `o(x, theta, m) = f(x, theta, m) - f(x, theta, 0)`.
    pub zero_when_still: bool,
    /// Where the offsets apply (absent from earlier specs: canonical).
    #[serde(default)]
    pub space: OffsetSpace,
    /// 0: the per-point form; K > 0: the basis form of rank K (absent from earlier specs: 0).
    #[serde(default)]
    pub basis_rank: usize,
}

/// Where a motion offset moves a point.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum OffsetSpace {
    /// In the canonical frame, before skinning: the offset turns with the point's joints.
    #[default]
    Canonical,
    /// In the root's posed frame, after skinning: the offset turns with the whole body only.
    Posed,
}

/// The per-point form: `body(relu(point_in(gamma(x)) + pose_in(theta) + motion_in(m)))`. The
/// basis form: basis `body(relu(point_in(gamma(x))))` `[N, 3K]` and coefficients
/// `coefficients(relu(pose_in(theta) + motion_in(m)))` `[B, 3K]` (axis-major: column `a K +
/// k` is axis `a`'s `k`-th basis offset).
#[derive(Module, Debug)]
pub struct MotionOffsetNet {
    point_in: Linear,
    pose_in: Option<Linear>,
    motion_in: Linear,
    body: Mlp,
    coefficients: Option<Mlp>,
    scale: f32,
    zero_when_still: bool,
}

/// The part of a [`MotionOffsetNet`] that sees the points alone ([`MotionOffsetNet::point_half`]):
/// `encoded points [N, E] -> point features [N, H]` (per-point form: the first layer's point
/// half; basis form: the basis, `H = 3K`).
#[derive(Module, Debug)]
pub struct MotionOffsetPointHalf {
    point_in: Linear,
    basis: Option<Mlp>,
}

impl MotionOffsetPointHalf {
    pub fn forward(&self, points: Tensor<2>) -> Tensor<2> {
        point_features(&self.point_in, self.basis.as_ref(), points)
    }

    /// `H`, the width of the point features.
    pub fn width(&self) -> usize {
        match &self.basis {
            Some(basis) => basis.output_width(),
            None => self.point_in.weight.dims()[1],
        }
    }
}

/// The point features of either form: the first layer's point half, and in the basis form the
/// basis on it.
fn point_features(point_in: &Linear, basis: Option<&Mlp>, points: Tensor<2>) -> Tensor<2> {
    let features = point_in.forward(points);
    match basis {
        Some(basis) => basis.forward(relu(features)),
        None => features,
    }
}

impl MotionOffsetNetConfig {
    /// The scales of [`Self::motion_scale`] for `joints` joints from the motion features of
    /// the training frames (each `6 J + 8` values): per group the inverse root mean square,
    /// or 1 for a group that never moves.
    pub fn motion_scale_of(joints: usize, motions: &[&[f32]]) -> Vec<f32> {
        let mut scale = Vec::new();
        let mut start = 0;
        for len in vinecs_kinematics::motion_groups(joints) {
            let (sum, count) = motions.iter().fold((0.0f64, 0usize), |(s, c), m| {
                (s + m[start..start + len].iter().map(|&v| (v as f64).powi(2)).sum::<f64>(), c + len)
            });
            let rms = if count > 0 { (sum / count as f64).sqrt() } else { 0.0 };
            let factor = if rms > 1e-6 { (1.0 / rms) as f32 } else { 1.0 };
            scale.extend(std::iter::repeat_n(factor, len));
            start += len;
        }
        scale
    }

    pub fn motion_dims(&self) -> usize {
        self.motion_scale.len()
    }

    pub fn init(&self, device: &Device) -> MotionOffsetNet {
        let (h, layers) = (self.hidden, self.depth.saturating_sub(1));
        let basis = self.basis_rank > 0;
        let outputs = 3 * self.basis_rank;
        MotionOffsetNet {
            point_in: LinearConfig::new(self.encoding.dims(), h).init(device),
            pose_in: self.pose_input.then(|| LinearConfig::new(self.pose_dims, h).with_bias(false).init(device)),
            // In the basis form the frame's first layer has a bias of its own (the point
            // layer's is not added to it).
            motion_in: LinearConfig::new(self.motion_dims(), h).with_bias(basis).init(device),
            // The basis starts random and its coefficients at zero, so the offsets start at
            // zero and both halves get gradients.
            body: match basis {
                true => Mlp::new(h, h, layers, outputs, device),
                false => Mlp::new(h, h, layers, 3, device).with_constant_output(0.0),
            },
            coefficients: basis.then(|| Mlp::new(h, h, layers, outputs, device).with_constant_output(0.0)),
            scale: self.scale,
            zero_when_still: self.zero_when_still,
        }
    }

    /// Motion features `[B, M]` brought to unit size (the network's input).
    pub fn scaled_motion(&self, motion: Tensor<2>) -> Tensor<2> {
        let m = self.motion_dims();
        let scale = Tensor::<2>::from_data(TensorData::new(self.motion_scale.clone(), [1, m]), &motion.device());
        motion * scale
    }
}

impl MotionOffsetNet {
    /// Canonical offsets `[B, N, 3]` (metres) for encoded points `[N, E]`, normalised poses
    /// `[B, 3J]` and scaled motion features `[B, M]`.
    pub fn forward(&self, points: Tensor<2>, poses: Tensor<2>, motion: Tensor<2>) -> Tensor<3> {
        let [b, _] = poses.dims();
        if let Some(coefficients) = &self.coefficients {
            let basis = point_features(&self.point_in, Some(&self.body), points);
            let [n, outputs] = basis.dims();
            let pose = self.pose_in.as_ref().map(|layer| layer.forward(poses));
            let c = basis_coefficients(coefficients, &self.motion_in, pose, motion, self.zero_when_still);
            let k = outputs / 3;
            let products = basis.unsqueeze_dim::<3>(0) * c.reshape([b, 1, outputs]);
            return products.reshape([b, n, 3, k]).sum_dim(3).reshape([b, n, 3]) * self.scale;
        }
        let hidden_points = self.point_in.forward(points).unsqueeze_dim::<3>(0);
        let h = hidden_points.dims()[2];
        let pose = self.pose_in.as_ref().map(|layer| layer.forward(poses));
        let of_frame = |frame: Tensor<2>| {
            let frame = match &pose {
                Some(pose) => frame + pose.clone(),
                None => frame,
            };
            self.body.forward(relu(hidden_points.clone() + frame.reshape([b, 1, h])))
        };
        let moving = of_frame(self.motion_in.forward(motion));
        let offsets = match self.zero_when_still {
            true => moving - of_frame(Tensor::zeros([b, h], &hidden_points.device())),
            false => moving,
        };
        offsets * self.scale
    }

    /// The point features `[N, H]` for encoded points `[N, E]` ([`MotionOffsetPointHalf`]):
    /// they depend on neither pose nor motion, so a runtime computes them once per point set.
    pub fn point_features(&self, points: Tensor<2>) -> Tensor<2> {
        point_features(&self.point_in, self.coefficients.as_ref().map(|_| &self.body), points)
    }

    /// The module of [`MotionOffsetNet::point_features`] (what the point graph of an export
    /// holds).
    pub fn point_half(&self) -> MotionOffsetPointHalf {
        MotionOffsetPointHalf {
            point_in: self.point_in.clone(),
            basis: self.coefficients.as_ref().map(|_| self.body.clone()),
        }
    }

    /// Everything after the point features for one frame, as a module of its own (what the
    /// per-frame graph of an export holds), with `config`'s motion scale folded into the
    /// motion layer, so that it takes the motion features as `vinecs_kinematics` computes them.
    pub fn frame_half(&self, config: &MotionOffsetNetConfig) -> MotionOffsetFrameHalf {
        let weight = self.motion_in.weight.val();
        let [m, _] = weight.dims();
        let device = weight.device();
        let scale = Tensor::<2>::from_data(TensorData::new(config.motion_scale.clone(), [m, 1]), &device);
        let motion_in =
            Linear { weight: burn::module::Param::from_tensor(weight * scale), bias: self.motion_in.bias.clone() };
        // The basis form's sum over each axis's K products, `[3K, 3]`: a matrix product the
        // exporters lower, where a reshape of the point axis would lose its dynamic size.
        let sum = self.coefficients.as_ref().map(|coefficients| {
            let outputs = coefficients.output_width();
            let k = outputs / 3;
            let values: Vec<f32> = (0..outputs).flat_map(|row| (0..3).map(move |a| f32::from(row / k == a))).collect();
            let weight = Tensor::<2>::from_data(TensorData::new(values, [outputs, 3]), &device);
            Linear { weight: burn::module::Param::from_tensor(weight), bias: None }
        });
        MotionOffsetFrameHalf {
            pose_in: self.pose_in.clone(),
            motion_in,
            body: self.coefficients.clone().unwrap_or_else(|| self.body.clone()),
            sum,
            scale: self.scale,
            zero_when_still: self.zero_when_still,
        }
    }
}

/// [`MotionOffsetNet`] for one frame from the points' [`MotionOffsetNet::point_features`]
/// ([`MotionOffsetNet::frame_half`]), in ops ONNX exporters lower (the point axis is never
/// reshaped, so it stays dynamic).
#[derive(Module, Debug)]
pub struct MotionOffsetFrameHalf {
    pose_in: Option<Linear>,
    motion_in: Linear,
    /// Per-point form: the body on the point's and the frame's features; basis form: the
    /// coefficients' MLP.
    body: Mlp,
    /// Basis form: the sum of each axis's products ([`MotionOffsetNet::frame_half`]).
    sum: Option<Linear>,
    scale: f32,
    zero_when_still: bool,
}

impl MotionOffsetFrameHalf {
    /// Offsets `[N, 3]` (metres) for point features `[N, H]`, one normalised pose `[1, 3J]` and
    /// the frame's motion features `[1, 6J + 8]` (unscaled).
    pub fn forward(&self, features: Tensor<2>, pose: Tensor<2>, motion: Tensor<2>) -> Tensor<2> {
        let pose = self.pose_in.as_ref().map(|layer| layer.forward(pose));
        if let Some(sum) = &self.sum {
            let c = basis_coefficients(&self.body, &self.motion_in, pose, motion, self.zero_when_still);
            return sum.forward(features * c) * self.scale;
        }
        let of_frame = |frame: Option<Tensor<2>>| {
            let x = match (frame, &pose) {
                (Some(frame), Some(pose)) => features.clone() + frame + pose.clone(),
                (Some(frame), None) => features.clone() + frame,
                (None, Some(pose)) => features.clone() + pose.clone(),
                (None, None) => features.clone(),
            };
            self.body.forward(relu(x))
        };
        let moving = of_frame(Some(self.motion_in.forward(motion)));
        let offsets = match self.zero_when_still {
            true => moving - of_frame(None),
            false => moving,
        };
        offsets * self.scale
    }
}

/// The basis form's coefficients `[B, 3K]`: `coefficients(relu(motion_in(m) + pose))` for the
/// pose's hidden features `pose` `[B, H]` (none without a pose input), less those of a still
/// motion with `zero_when_still`. One function for training and the exported frame half.
fn basis_coefficients(
    coefficients: &Mlp,
    motion_in: &Linear,
    pose: Option<Tensor<2>>,
    motion: Tensor<2>,
    zero_when_still: bool,
) -> Tensor<2> {
    let of_frame = |motion: Tensor<2>| {
        let frame = motion_in.forward(motion);
        let frame = match &pose {
            Some(pose) => frame + pose.clone(),
            None => frame,
        };
        coefficients.forward(relu(frame))
    };
    // The motion times zero, not a constant: an exported graph stays a function of its inputs.
    let still = zero_when_still.then(|| motion.clone().mul_scalar(0.0));
    let moving = of_frame(motion);
    match still {
        Some(still) => moving - of_frame(still),
        None => moving,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_group_is_scaled_to_unit_size_and_a_still_one_left_alone() {
        // One joint: groups of 3, 3, 3, 3, 2 values.
        let a: Vec<f32> = [vec![2.0; 3], vec![0.0; 3], vec![0.5; 3], vec![0.0; 3], vec![0.1, -0.1]].concat();
        let b: Vec<f32> = [vec![-2.0; 3], vec![0.0; 3], vec![0.5; 3], vec![0.0; 3], vec![0.1, 0.1]].concat();
        let scale = MotionOffsetNetConfig::motion_scale_of(1, &[&a, &b]);
        assert_eq!(scale.len(), 14);
        for (k, expected) in [(0, 0.5), (3, 1.0), (6, 2.0), (9, 1.0), (12, 10.0)] {
            assert!((scale[k] - expected).abs() < 1e-4, "value {k}: {}", scale[k]);
        }
    }

    /// A small per-point network for two joints (pose 6 values, motion 20), seeing the pose.
    fn two_joints() -> MotionOffsetNetConfig {
        MotionOffsetNetConfig {
            encoding: PositionalEncoding::for_bounds([-1.0; 3], [1.0; 3], 2),
            pose_dims: 6,
            motion_scale: vec![1.0; 20],
            hidden: 16,
            depth: 2,
            scale: 0.1,
            pose_input: true,
            zero_when_still: false,
            space: OffsetSpace::Canonical,
            basis_rank: 0,
        }
    }

    #[test]
    fn offsets_start_at_zero_for_any_motion() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        for basis_rank in [0, 4] {
            let config = MotionOffsetNetConfig { basis_rank, ..two_joints() };
            let net = config.init(&device);
            let points = config.encoding.encode(&[[0.1, 0.2, 0.3], [0.5, -0.5, 0.0]], &device);
            let offsets = net.forward(points, Tensor::ones([3, 6], &device), Tensor::ones([3, 20], &device));
            assert_eq!(offsets.dims(), [3, 2, 3]);
            assert!(offsets.abs().max().into_scalar::<f32>() == 0.0, "rank {basis_rank}");
        }
    }

    #[test]
    fn the_basis_form_sums_each_axis_s_basis_offsets_times_their_coefficients() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        let k = 3;
        let config = MotionOffsetNetConfig { hidden: 8, scale: 0.5, basis_rank: k, ..two_joints() };
        let mut net = config.init(&device);
        let coefficients = net.coefficients.as_mut().unwrap().layers.last_mut().unwrap();
        coefficients.weight = burn::module::Param::from_tensor(coefficients.weight.val().ones_like() * 0.2);
        let points = config.encoding.encode(&[[0.1, 0.2, 0.3], [0.5, -0.5, 0.0]], &device);
        let pose = Tensor::<2>::from_data(TensorData::new(vec![0.3, -0.1, 0.2, 0.0, 0.4, -0.3], [1, 6]), &device);
        let motion: Vec<f32> = (0..20).map(|i| (i as f32 * 0.3).cos()).collect();
        let motion = Tensor::<2>::from_data(TensorData::new(motion, [1, 20]), &device);
        let offsets: Vec<f32> =
            net.forward(points.clone(), pose.clone(), motion.clone()).into_data().try_into_vec::<f32>().unwrap();
        let basis: Vec<f32> = net.point_features(points).into_data().try_into_vec::<f32>().unwrap();
        let frame = net.motion_in.forward(motion) + net.pose_in.as_ref().unwrap().forward(pose);
        let c: Vec<f32> =
            net.coefficients.as_ref().unwrap().forward(relu(frame)).into_data().try_into_vec::<f32>().unwrap();
        assert!(c.iter().any(|v| v.abs() > 1e-3));
        for point in 0..2 {
            for axis in 0..3 {
                let expected: f32 =
                    (0..k).map(|j| basis[point * 3 * k + axis * k + j] * c[axis * k + j]).sum::<f32>() * 0.5;
                let got = offsets[point * 3 + axis];
                assert!((got - expected).abs() < 1e-6, "point {point} axis {axis}: {got} against {expected}");
            }
        }
    }

    #[test]
    fn the_frame_half_on_point_features_gives_the_network_s_offsets() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        let forms = [(true, true), (true, false), (false, true), (false, false)];
        for ((pose_input, zero_when_still), basis_rank) in forms.into_iter().flat_map(|f| [(f, 0), (f, 4)]) {
            let config = MotionOffsetNetConfig {
                motion_scale: (0..20).map(|k| 0.5 + 0.1 * k as f32).collect(),
                depth: 3,
                pose_input,
                zero_when_still,
                basis_rank,
                ..two_joints()
            };
            device.seed(7);
            let mut net = config.init(&device);
            // Last layers away from zero (the offsets' and, in the basis form, the basis's), so
            // that the offsets are not trivially equal.
            let lasts = [Some(&mut net.body), net.coefficients.as_mut()];
            for last in lasts.into_iter().flatten().map(|mlp| mlp.layers.last_mut().unwrap()) {
                let dims = last.weight.dims();
                let values: Vec<f32> = (0..dims[0] * dims[1]).map(|i| 0.5 * (i as f32 * 0.37).sin()).collect();
                last.weight =
                    burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(values, dims), &device));
            }
            let points = config.encoding.encode(&[[0.1, 0.2, 0.3], [0.5, -0.5, 0.0], [-0.2, 0.9, 0.4]], &device);
            let pose = Tensor::<2>::from_data(TensorData::new(vec![0.3, -0.1, 0.2, 0.0, 0.4, -0.3], [1, 6]), &device);
            let motion: Vec<f32> = (0..20).map(|k| (k as f32 * 0.7).sin()).collect();
            let motion = Tensor::<2>::from_data(TensorData::new(motion, [1, 20]), &device);
            let whole = net.forward(points.clone(), pose.clone(), config.scaled_motion(motion.clone())).reshape([3, 3]);
            let half = net.frame_half(&config).forward(net.point_features(points), pose, motion);
            let difference = (whole.clone() - half).abs().max().into_scalar::<f32>();
            let form = format!("pose input {pose_input}, zero when still {zero_when_still}, rank {basis_rank}");
            let largest = whole.abs().max().into_scalar::<f32>();
            assert!(largest > 1e-3, "{form}: largest offset {largest}");
            assert!(difference < 1e-6, "{form}: {difference}");
        }
    }
}
