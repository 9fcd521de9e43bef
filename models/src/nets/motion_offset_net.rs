//! Motion-dependent offsets of loose garments: a skirt's hem swings with the motion, not with
//! the pose, so no skinning follows it. As DDC's per-vertex offset network (Habermann et al.,
//! Real-time Deep Dynamic Characters, 2021), a network maps a canonical point and the motion
//! of the last three frames (`vinecs_kinematics::motion_features`, with the normalised pose
//! of the frame itself) to a canonical offset of the point, applied before skinning:
//! `v(t) = LBS(x + o(gamma(x), theta_t, m_t), W(x, theta_t))`. The last layer starts at zero,
//! so a character starts as its skinning alone.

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

#[derive(Module, Debug)]
pub struct MotionOffsetNet {
    point_in: Linear,
    pose_in: Option<Linear>,
    motion_in: Linear,
    body: Mlp,
    scale: f32,
    zero_when_still: bool,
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
        MotionOffsetNet {
            point_in: LinearConfig::new(self.encoding.dims(), self.hidden).init(device),
            pose_in: self
                .pose_input
                .then(|| LinearConfig::new(self.pose_dims, self.hidden).with_bias(false).init(device)),
            motion_in: LinearConfig::new(self.motion_dims(), self.hidden).with_bias(false).init(device),
            body: Mlp::new(self.hidden, self.hidden, self.depth.saturating_sub(1), 3, device).with_constant_output(0.0),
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

    /// The point half of the first layer, `[N, H]` for encoded points `[N, E]`: it depends on
    /// neither pose nor motion, so a runtime computes it once per point set.
    pub fn point_features(&self, points: Tensor<2>) -> Tensor<2> {
        self.point_in.forward(points)
    }

    /// The layer of [`MotionOffsetNet::point_features`].
    pub fn point_layer(&self) -> &Linear {
        &self.point_in
    }

    /// Everything after the point features for one frame, as a module of its own (what the
    /// per-frame graph of an export holds), with `config`'s motion scale folded into the
    /// motion layer, so that it takes the motion features as `vinecs_kinematics` computes them.
    pub fn frame_half(&self, config: &MotionOffsetNetConfig) -> MotionOffsetFrameHalf {
        let weight = self.motion_in.weight.val();
        let [m, _] = weight.dims();
        let scale = Tensor::<2>::from_data(TensorData::new(config.motion_scale.clone(), [m, 1]), &weight.device());
        MotionOffsetFrameHalf {
            pose_in: self.pose_in.clone(),
            motion_in: Linear { weight: burn::module::Param::from_tensor(weight * scale), bias: None },
            body: self.body.clone(),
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
    body: Mlp,
    scale: f32,
    zero_when_still: bool,
}

impl MotionOffsetFrameHalf {
    /// Offsets `[N, 3]` (metres) for point features `[N, H]`, one normalised pose `[1, 3J]` and
    /// the frame's motion features `[1, 6J + 8]` (unscaled).
    pub fn forward(&self, features: Tensor<2>, pose: Tensor<2>, motion: Tensor<2>) -> Tensor<2> {
        let pose = self.pose_in.as_ref().map(|layer| layer.forward(pose));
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

    #[test]
    fn offsets_start_at_zero_for_any_motion() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        let config = MotionOffsetNetConfig {
            encoding: PositionalEncoding::for_bounds([-1.0; 3], [1.0; 3], 2),
            pose_dims: 6,
            motion_scale: vec![1.0; 20],
            hidden: 16,
            depth: 2,
            scale: 0.1,
            pose_input: true,
            zero_when_still: false,
            space: OffsetSpace::Canonical,
        };
        let net = config.init(&device);
        let points = config.encoding.encode(&[[0.1, 0.2, 0.3], [0.5, -0.5, 0.0]], &device);
        let offsets = net.forward(points, Tensor::ones([3, 6], &device), Tensor::ones([3, 20], &device));
        assert_eq!(offsets.dims(), [3, 2, 3]);
        assert!(offsets.abs().max().into_scalar::<f32>() == 0.0);
    }

    #[test]
    fn the_frame_half_on_point_features_gives_the_network_s_offsets() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        for (pose_input, zero_when_still) in [(true, true), (true, false), (false, true), (false, false)] {
            let config = MotionOffsetNetConfig {
                encoding: PositionalEncoding::for_bounds([-1.0; 3], [1.0; 3], 2),
                pose_dims: 6,
                motion_scale: (0..20).map(|k| 0.5 + 0.1 * k as f32).collect(),
                hidden: 16,
                depth: 3,
                scale: 0.1,
                pose_input,
                zero_when_still,
                space: OffsetSpace::Canonical,
            };
            let mut net = config.init(&device);
            // A last layer away from zero, so that the offsets are not trivially equal.
            let last = net.body.layers.last_mut().unwrap();
            last.weight = burn::module::Param::from_tensor(last.weight.val().ones_like() * 0.3);
            let points = config.encoding.encode(&[[0.1, 0.2, 0.3], [0.5, -0.5, 0.0], [-0.2, 0.9, 0.4]], &device);
            let pose = Tensor::<2>::from_data(TensorData::new(vec![0.3, -0.1, 0.2, 0.0, 0.4, -0.3], [1, 6]), &device);
            let motion: Vec<f32> = (0..20).map(|k| (k as f32 * 0.7).sin()).collect();
            let motion = Tensor::<2>::from_data(TensorData::new(motion, [1, 20]), &device);
            let whole = net.forward(points.clone(), pose.clone(), config.scaled_motion(motion.clone())).reshape([3, 3]);
            let half = net.frame_half(&config).forward(net.point_features(points), pose, motion);
            let difference = (whole.clone() - half).abs().max().into_scalar::<f32>();
            assert!(whole.abs().max().into_scalar::<f32>() > 1e-3, "{pose_input} {zero_when_still}");
            assert!(difference < 1e-6, "{pose_input} {zero_when_still}: {difference}");
        }
    }
}
