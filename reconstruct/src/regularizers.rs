//! The geometric regularisers of the signed distance grid, on interior nodes, by central
//! differences: eikonal `(|grad f| - 1)^2` (a distance field has unit gradient) and
//! smoothness `(h * laplacian f)^2` (no ripples between the nodes the rays constrain).
//! Each returns the mean over `nodes` and adds its gradient into `grad`.

use crate::grid::GridShape;

fn interior(shape: &GridShape, node: usize) -> bool {
    let c = shape.coords(node);
    c.x > 0 && c.y > 0 && c.z > 0 && c.x + 1 < shape.dims.x && c.y + 1 < shape.dims.y && c.z + 1 < shape.dims.z
}

fn neighbours(shape: &GridShape, node: usize) -> [usize; 6] {
    let (sx, sy) = (1usize, shape.dims.x as usize);
    let sz = sy * shape.dims.y as usize;
    [node - sx, node + sx, node - sy, node + sy, node - sz, node + sz]
}

pub fn eikonal(sdf: &[f32], shape: &GridShape, nodes: &[usize], weight: f32, grad: &mut [f32]) -> f32 {
    let h2 = 2.0 * shape.spacing;
    let mut total = 0.0;
    let scale = weight / nodes.len().max(1) as f32;
    for &n in nodes {
        if !interior(shape, n) {
            continue;
        }
        let nb = neighbours(shape, n);
        let g = [(sdf[nb[1]] - sdf[nb[0]]) / h2, (sdf[nb[3]] - sdf[nb[2]]) / h2, (sdf[nb[5]] - sdf[nb[4]]) / h2];
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt().max(1e-8);
        let r = norm - 1.0;
        total += r * r;
        let d = scale * 2.0 * r / norm;
        for axis in 0..3 {
            grad[nb[2 * axis + 1]] += d * g[axis] / h2;
            grad[nb[2 * axis]] -= d * g[axis] / h2;
        }
    }
    weight * total / nodes.len().max(1) as f32
}

pub fn smoothness(sdf: &[f32], shape: &GridShape, nodes: &[usize], weight: f32, grad: &mut [f32]) -> f32 {
    let mut total = 0.0;
    let scale = weight / nodes.len().max(1) as f32;
    let h = shape.spacing;
    for &n in nodes {
        if !interior(shape, n) {
            continue;
        }
        let nb = neighbours(shape, n);
        // h * laplacian = (sum of neighbours - 6 f) / h.
        let l = (nb.iter().map(|&m| sdf[m]).sum::<f32>() - 6.0 * sdf[n]) / h;
        total += l * l;
        let d = scale * 2.0 * l / h;
        nb.iter().for_each(|&m| grad[m] += d);
        grad[n] -= 6.0 * d;
    }
    weight * total / nodes.len().max(1) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn gradients_match_finite_differences() {
        let shape = GridShape::covering(Vec3::ZERO, Vec3::ONE, 6);
        let sdf: Vec<f32> = (0..shape.len())
            .map(|i| (shape.node(i) - Vec3::splat(0.5)).length() * 1.3 - 0.3 + 0.01 * (i as f32).sin())
            .collect();
        let nodes: Vec<usize> = (0..shape.len()).filter(|&n| interior(&shape, n)).collect();
        for reg in [eikonal as fn(&[f32], &GridShape, &[usize], f32, &mut [f32]) -> f32, smoothness] {
            let mut grad = vec![0.0; sdf.len()];
            reg(&sdf, &shape, &nodes, 0.7, &mut grad);
            for probe in [7usize, 43, 100, 129] {
                let eps = 1e-3;
                let (mut a, mut b) = (sdf.clone(), sdf.clone());
                a[probe] += eps;
                b[probe] -= eps;
                let mut scratch = vec![0.0; sdf.len()];
                let fd = (reg(&a, &shape, &nodes, 0.7, &mut scratch) - reg(&b, &shape, &nodes, 0.7, &mut scratch))
                    / (2.0 * eps);
                assert!(
                    (fd - grad[probe]).abs() < 1e-2 * fd.abs().max(1e-2),
                    "node {probe}: fd {fd} vs {}",
                    grad[probe]
                );
            }
        }
    }
}
