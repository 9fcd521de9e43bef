//! NeRF's positional encoding of a canonical point, `gamma(x) = (x, sin(2^k pi x), cos(2^k pi
//! x))` for `k < L`, with `x` the point mapped into `[-1, 1]^3` by a box's centre and half
//! extent. Trainer and runtime encode with this function, so their encoded points are
//! bit-identical; the trainer's tensor form (for points that carry gradients) is the same
//! formula in tensor ops.

/// Appends the `3 + 6 L` values of `point`'s encoding to `out`: `x`, then per frequency the
/// three sines and the three cosines.
pub fn encode_point(point: [f32; 3], centre: [f32; 3], half_extent: f32, frequencies: usize, out: &mut Vec<f32>) {
    let x: [f32; 3] = std::array::from_fn(|k| (point[k] - centre[k]) / half_extent);
    out.extend_from_slice(&x);
    for f in 0..frequencies {
        let scale = (1u32 << f) as f32 * std::f32::consts::PI;
        out.extend(x.iter().map(|v| (scale * v).sin()));
        out.extend(x.iter().map(|v| (scale * v).cos()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_centre_encodes_to_zeros_and_ones() {
        let mut out = Vec::new();
        encode_point([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 0.5, 2, &mut out);
        assert_eq!(out, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    }
}
