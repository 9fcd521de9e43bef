//! A regular grid of values at nodes over an axis-aligned box, sampled by trilinear
//! interpolation. Node `(x, y, z)` sits at `min + h * (x, y, z)`; storage is x fastest.

use glam::{UVec3, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridShape {
    /// World position of node (0, 0, 0).
    pub min: Vec3,
    /// Node spacing (metres).
    pub spacing: f32,
    /// Node counts along x, y, z.
    pub dims: UVec3,
}

/// The eight nodes around a point and their trilinear weights.
#[derive(Clone, Copy, Debug)]
pub struct Corners {
    pub index: [usize; 8],
    pub weight: [f32; 8],
    /// d(weight)/d(position), per corner, in world units.
    pub weight_gradient: [Vec3; 8],
}

impl GridShape {
    /// The grid with about `resolution` nodes along the box's longest side.
    pub fn covering(min: Vec3, max: Vec3, resolution: u32) -> GridShape {
        let extent = (max - min).max(Vec3::splat(1e-6));
        let spacing = extent.max_element() / (resolution.max(2) - 1) as f32;
        let dims = ((extent / spacing).ceil().as_uvec3() + UVec3::ONE).max(UVec3::splat(2));
        GridShape { min, spacing, dims }
    }

    pub fn len(&self) -> usize {
        (self.dims.x * self.dims.y * self.dims.z) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn max(&self) -> Vec3 {
        self.min + self.spacing * (self.dims - UVec3::ONE).as_vec3()
    }

    pub fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (x + self.dims.x * (y + self.dims.y * z)) as usize
    }

    pub fn coords(&self, index: usize) -> UVec3 {
        let i = index as u32;
        UVec3::new(i % self.dims.x, (i / self.dims.x) % self.dims.y, i / (self.dims.x * self.dims.y))
    }

    pub fn node(&self, index: usize) -> Vec3 {
        self.min + self.spacing * self.coords(index).as_vec3()
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max()).all()
    }

    /// Trilinear corners of `p` (clamped into the box).
    pub fn corners(&self, p: Vec3) -> Corners {
        let top = (self.dims - UVec3::splat(2)).as_vec3();
        let g = ((p - self.min) / self.spacing).clamp(Vec3::ZERO, top + Vec3::splat(0.999_99));
        let base = g.floor().min(top);
        let f = g - base;
        let b = base.as_uvec3();
        let mut corners = Corners { index: [0; 8], weight: [0.0; 8], weight_gradient: [Vec3::ZERO; 8] };
        for c in 0..8 {
            let (dx, dy, dz) = ((c & 1) as u32, ((c >> 1) & 1) as u32, ((c >> 2) & 1) as u32);
            let wx = if dx == 1 { f.x } else { 1.0 - f.x };
            let wy = if dy == 1 { f.y } else { 1.0 - f.y };
            let wz = if dz == 1 { f.z } else { 1.0 - f.z };
            let sx = if dx == 1 { 1.0 } else { -1.0 };
            let sy = if dy == 1 { 1.0 } else { -1.0 };
            let sz = if dz == 1 { 1.0 } else { -1.0 };
            corners.index[c] = self.index(b.x + dx, b.y + dy, b.z + dz);
            corners.weight[c] = wx * wy * wz;
            corners.weight_gradient[c] = Vec3::new(sx * wy * wz, wx * sy * wz, wx * wy * sz) / self.spacing;
        }
        corners
    }

    /// The same box at another node spacing, for coarse-to-fine refinement.
    pub fn with_resolution(&self, resolution: u32) -> GridShape {
        GridShape::covering(self.min, self.max(), resolution)
    }
}

/// Trilinear value of `values` at the corners.
pub fn sample(values: &[f32], corners: &Corners) -> f32 {
    (0..8).map(|c| values[corners.index[c]] * corners.weight[c]).sum()
}

/// Trilinear gradient (world units) of `values` at the corners.
pub fn sample_gradient(values: &[f32], corners: &Corners) -> Vec3 {
    (0..8).map(|c| values[corners.index[c]] * corners.weight_gradient[c]).sum()
}

/// `values` (on `from`) resampled at the nodes of `to`.
pub fn resample(values: &[f32], from: &GridShape, to: &GridShape) -> Vec<f32> {
    use rayon::prelude::*;
    (0..to.len()).into_par_iter().map(|i| sample(values, &from.corners(to.node(i)))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trilinear_reproduces_linear_functions_and_their_gradient() {
        let shape = GridShape::covering(Vec3::new(-1.0, 0.0, 0.5), Vec3::new(1.0, 1.5, 2.0), 9);
        let f = |p: Vec3| 0.3 * p.x - 1.2 * p.y + 2.0 * p.z + 0.1;
        let values: Vec<f32> = (0..shape.len()).map(|i| f(shape.node(i))).collect();
        for p in [Vec3::new(0.13, 0.77, 1.1), Vec3::new(-0.99, 0.01, 0.51), shape.max()] {
            let c = shape.corners(p);
            assert!((sample(&values, &c) - f(p)).abs() < 1e-4);
            assert!((sample_gradient(&values, &c) - Vec3::new(0.3, -1.2, 2.0)).length() < 1e-3);
        }
    }
}
