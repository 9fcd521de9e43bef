//! NeRF's positional encoding of canonical points, `gamma(x) = (x, sin(2^k pi x), cos(2^k pi x))`
//! for `k < L`, on points first mapped into `[-1, 1]^3` by the template's bounding box.

use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// The box that maps the canonical template into `[-1, 1]^3`, and the frequency count.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PositionalEncoding {
    pub centre: [f32; 3],
    /// Half the largest side of the bounding box (one scale for all axes keeps it isotropic).
    pub half_extent: f32,
    pub frequencies: usize,
}

/// Most frequencies an encoding may have: 2^19 pi is already far below f32's resolution of a
/// coordinate in the unit box, so more only cost (and a damaged file's 10^9 would allocate).
pub const MAX_FREQUENCIES: usize = 20;

impl PositionalEncoding {
    /// The encoding of points inside the box `lo..hi` (padded by 5% so that nearby query
    /// points stay inside `[-1, 1]`).
    pub fn for_bounds(lo: [f32; 3], hi: [f32; 3], frequencies: usize) -> PositionalEncoding {
        let centre = std::array::from_fn(|k| (lo[k] + hi[k]) / 2.0);
        let half_extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f32, f32::max) / 2.0 * 1.05;
        PositionalEncoding { centre, half_extent: half_extent.max(1e-6), frequencies }
    }

    pub fn dims(&self) -> usize {
        3 + 6 * self.frequencies
    }

    /// Fields that give finite encodings: a finite centre, a positive half extent (0 divides
    /// every point by zero), at most [`MAX_FREQUENCIES`]. `field`
    /// names the encoding in errors (for example `skin_net.encoding`).
    pub fn check(&self, field: &str) -> Result<(), String> {
        if !self.centre.iter().all(|c| c.abs() <= 1e4) {
            return Err(format!("field `{field}.centre`: {:?}, expected a finite position", self.centre));
        }
        if !(self.half_extent > 0.0 && self.half_extent <= 1e4) {
            return Err(format!(
                "field `{field}.half_extent`: {}, expected a positive length of at most 1e4",
                self.half_extent
            ));
        }
        if self.frequencies > MAX_FREQUENCIES {
            return Err(format!(
                "field `{field}.frequencies`: {}, expected at most {MAX_FREQUENCIES}",
                self.frequencies
            ));
        }
        Ok(())
    }

    /// `[N, 3]` points -> `[N, dims]`, computed on the host (the points are constants).
    pub fn encode(&self, points: &[[f32; 3]], device: &Device) -> Tensor<2> {
        let dims = self.dims();
        let mut values = Vec::with_capacity(points.len() * dims);
        for &p in points {
            vinecs_kinematics::encode_point(p, self.centre, self.half_extent, self.frequencies, &mut values);
        }
        Tensor::from_data(TensorData::new(values, [points.len(), dims]), device)
    }

    /// The same encoding (`vinecs_kinematics::encode_point`'s formula) as tensor ops on `[M, 3]` points, for points that carry gradients
    /// or live on the device (per-pixel canonical points of the appearance networks).
    pub fn encode_tensor(&self, points: Tensor<2>) -> Tensor<2> {
        let device = points.device();
        let centre = Tensor::<2>::from_data(TensorData::new(self.centre.to_vec(), [1, 3]), &device);
        let x = (points - centre) / self.half_extent;
        let mut parts = vec![x.clone()];
        let scaled = x * std::f32::consts::PI;
        let (mut sin, mut cos) = (scaled.clone().sin(), scaled.cos());
        for f in 0..self.frequencies {
            if f > 0 {
                // Each octave from the one below (sin 2a = 2 sin a cos a, cos 2a = cos^2 a -
                // sin^2 a): two sines and cosines per coordinate instead of two per frequency,
                // forward and backward (they were a tenth of the refinement stage's time). The
                // error grows as the direct form's does, with the frequency (tested).
                let doubled = (sin.clone() * cos.clone() * 2.0, cos.clone() * cos - sin.clone() * sin);
                (sin, cos) = doubled;
            }
            parts.push(sin.clone());
            parts.push(cos.clone());
        }
        Tensor::cat(parts, 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tensor form (octaves by doubling) and the host form (each frequency's own sine and
    /// cosine) agree to f32's resolution of the scaled coordinate, at every frequency.
    #[test]
    fn the_tensor_encoding_matches_the_host_encoding() {
        let device = crate::ComputeDevice::default_compiled().burn_device().unwrap();
        let encoding = PositionalEncoding::for_bounds([-0.4, 0.0, -0.3], [0.5, 1.8, 0.2], 10);
        let points: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let t = i as f32 * 0.618_034;
                [-0.4 + 0.9 * t.fract(), 1.8 * (t * 1.7).fract(), -0.3 + 0.5 * (t * 2.3).fract()]
            })
            .collect();
        let host = encoding.encode(&points, &device).into_data().try_into_vec::<f32>().unwrap();
        let flat: Vec<f32> = points.iter().flatten().copied().collect();
        let tensor = encoding
            .encode_tensor(Tensor::from_data(TensorData::new(flat, [points.len(), 3]), &device))
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let dims = encoding.dims();
        for column in 0..dims {
            // Column 3 + 6 f + (0..6) holds frequency f.
            let allowed = match column {
                0..3 => 1e-7,
                _ => 2.0f32.powi(((column - 3) / 6) as i32) * 2e-6,
            };
            let worst = (0..points.len())
                .map(|p| (host[p * dims + column] - tensor[p * dims + column]).abs())
                .fold(0.0f32, f32::max);
            assert!(worst <= allowed, "column {column}: the encodings differ by {worst} (allowed {allowed})");
        }
    }
}
