//! The positional encoding of `character.json` (see [`crate::manifest::EncodingSpec`]): the
//! trainer's own function (`vinecs_kinematics::encode_point`), so encoded template points are
//! bit-identical.

use crate::manifest::EncodingSpec;

/// `[N, 3 + 6 L]` row-major.
pub fn encode(spec: &EncodingSpec, points: &[[f32; 3]]) -> Vec<f32> {
    let mut values = Vec::with_capacity(points.len() * spec.dims());
    for &p in points {
        vinecs_kinematics::encode_point(p, spec.centre, spec.half_extent, spec.frequencies, &mut values);
    }
    values
}
