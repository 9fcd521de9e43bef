//! The positional encoding of `character.json` (see [`crate::manifest::EncodingSpec`]), in the
//! same f32 operations as the trainer, so encoded template points are bit-identical.

use crate::manifest::EncodingSpec;

/// `[N, 3 + 6 L]` row-major.
pub fn encode(spec: &EncodingSpec, points: &[[f32; 3]]) -> Vec<f32> {
    let mut values = Vec::with_capacity(points.len() * spec.dims());
    for p in points {
        let x: [f32; 3] = std::array::from_fn(|k| (p[k] - spec.centre[k]) / spec.half_extent);
        values.extend_from_slice(&x);
        for f in 0..spec.frequencies {
            let scale = (1u32 << f) as f32 * std::f32::consts::PI;
            values.extend(x.iter().map(|v| (scale * v).sin()));
            values.extend(x.iter().map(|v| (scale * v).cos()));
        }
    }
    values
}
