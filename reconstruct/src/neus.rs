//! NeuS volume rendering of a signed distance field along one ray (Wang et al. 2021,
//! "NeuS", Eq. 13) with its hand-written backward pass.
//!
//! Shapes: `sdf` holds the signed distance at the `K + 1` points `t_0 < ... < t_K` of the
//! ray, `colour` the `K` section colours; section `i` spans `[t_i, t_{i+1}]`.

use glam::Vec3;

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

fn log_sigmoid(x: f32) -> f32 {
    -((-x).max(0.0) + (-x.abs()).exp().ln_1p())
}

/// `Phi_s(f1) / Phi_s(f0)` without underflow deep inside the surface.
fn density_ratio(f0: f32, f1: f32, s: f32) -> f32 {
    (log_sigmoid(s * f1) - log_sigmoid(s * f0)).exp()
}

/// Discrete opacity of each section (NeuS Eq. 13):
/// `alpha_i = max((Phi_s(f_i) - Phi_s(f_{i+1})) / Phi_s(f_i), 0)`, `Phi_s(x) = sigmoid(s x)`.
pub fn section_opacity(f0: f32, f1: f32, s: f32) -> f32 {
    (1.0 - density_ratio(f0, f1, s)).clamp(0.0, 1.0)
}

#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    pub colour: Vec3,
    /// Accumulated opacity `sum_i T_i alpha_i`.
    pub opacity: f32,
    /// Per-section `alpha_i` and transmittance `T_i` (kept for the backward pass).
    pub alpha: Vec<f32>,
    pub transmittance: Vec<f32>,
}

/// Colour and opacity of the ray: `C = sum_i T_i alpha_i c_i`, `T_i = prod_{j<i} (1 - alpha_j)`.
pub fn render(sdf: &[f32], colour: &[Vec3], s: f32) -> Rendered {
    let k = colour.len();
    debug_assert_eq!(sdf.len(), k + 1);
    let mut alpha = Vec::with_capacity(k);
    let mut transmittance = Vec::with_capacity(k);
    let (mut t, mut c, mut o) = (1.0f32, Vec3::ZERO, 0.0f32);
    for i in 0..k {
        let a = section_opacity(sdf[i], sdf[i + 1], s);
        transmittance.push(t);
        alpha.push(a);
        c += t * a * colour[i];
        o += t * a;
        t *= 1.0 - a;
    }
    Rendered { colour: c, opacity: o, alpha, transmittance }
}

/// Gradients of a loss with `dL/dC = d_colour`, `dL/dO = d_opacity` with respect to the
/// point distances, the section colours and `s`.
pub struct RayGradients {
    pub sdf: Vec<f32>,
    pub colour: Vec<Vec3>,
    pub s: f32,
}

pub fn backward(
    sdf: &[f32],
    colour: &[Vec3],
    s: f32,
    rendered: &Rendered,
    d_colour: Vec3,
    d_opacity: f32,
) -> RayGradients {
    let k = colour.len();
    let mut grad = RayGradients { sdf: vec![0.0; k + 1], colour: vec![Vec3::ZERO; k], s: 0.0 };
    // q_i = dL/d(w_i) for the weight w_i = T_i alpha_i; R_i = sum_{j>i} (T_j / T_{i+1}) alpha_j q_j
    // by the recursion R_i = alpha_{i+1} q_{i+1} + (1 - alpha_{i+1}) R_{i+1}, so that
    // dL/d(alpha_i) = T_i (q_i - R_i) stays finite when alpha_i -> 1.
    let q: Vec<f32> = colour.iter().map(|c| d_colour.dot(*c) + d_opacity).collect();
    let mut rest = 0.0f32;
    for i in (0..k).rev() {
        let (a, t) = (rendered.alpha[i], rendered.transmittance[i]);
        grad.colour[i] = t * a * d_colour;
        let d_alpha = t * (q[i] - rest);
        rest = a * q[i] + (1.0 - a) * rest;
        let r = density_ratio(sdf[i], sdf[i + 1], s);
        if r >= 1.0 || r <= 0.0 {
            continue; // alpha clamped: no gradient
        }
        // alpha = 1 - r with r = Phi(x1) / Phi(x0), x = s f: d(alpha)/dx0 = r (1 - Phi(x0)),
        // d(alpha)/dx1 = -r (1 - Phi(x1)); both bounded, unlike the quotient rule's terms.
        let (p0, p1) = (sigmoid(s * sdf[i]), sigmoid(s * sdf[i + 1]));
        let (dx0, dx1) = (d_alpha * r * (1.0 - p0), -d_alpha * r * (1.0 - p1));
        grad.sdf[i] += dx0 * s;
        grad.sdf[i + 1] += dx1 * s;
        grad.s += dx0 * sdf[i] + dx1 * sdf[i + 1];
    }
    grad
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loss(sdf: &[f32], colour: &[Vec3], s: f32) -> f32 {
        let r = render(sdf, colour, s);
        r.colour.dot(Vec3::new(0.3, -0.7, 1.1)) + 0.4 * r.opacity
    }

    #[test]
    fn backward_matches_finite_differences() {
        let k = 12;
        let sdf: Vec<f32> = (0..=k).map(|i| 0.05 - 0.011 * i as f32 + 0.004 * (i as f32 * 1.7).sin()).collect();
        let colour: Vec<Vec3> = (0..k).map(|i| Vec3::new(0.2 + 0.05 * i as f32, 0.5, 0.9 - 0.03 * i as f32)).collect();
        let s = 60.0;
        let r = render(&sdf, &colour, s);
        assert!(r.opacity > 0.5 && r.opacity < 1.0, "test ray should cross the surface: {}", r.opacity);
        let g = backward(&sdf, &colour, s, &r, Vec3::new(0.3, -0.7, 1.1), 0.4);
        let eps = 1e-4;
        for i in 0..=k {
            let (mut a, mut b) = (sdf.clone(), sdf.clone());
            a[i] += eps;
            b[i] -= eps;
            let fd = (loss(&a, &colour, s) - loss(&b, &colour, s)) / (2.0 * eps);
            assert!((fd - g.sdf[i]).abs() < 2e-2 * fd.abs().max(0.2), "sdf {i}: fd {fd} vs {}", g.sdf[i]);
        }
        for i in 0..k {
            for ch in 0..3 {
                let (mut a, mut b) = (colour.clone(), colour.clone());
                a[i][ch] += 1e-3;
                b[i][ch] -= 1e-3;
                let fd = (loss(&sdf, &a, s) - loss(&sdf, &b, s)) / 2e-3;
                assert!((fd - g.colour[i][ch]).abs() < 1e-3, "colour {i}.{ch}: fd {fd} vs {}", g.colour[i][ch]);
            }
        }
        let fd = (loss(&sdf, &colour, s + 0.05) - loss(&sdf, &colour, s - 0.05)) / 0.1;
        assert!((fd - g.s).abs() < 2e-2 * fd.abs().max(1e-3), "s: fd {fd} vs {}", g.s);
    }

    #[test]
    fn a_sharp_surface_is_opaque_with_its_colour() {
        let sdf: Vec<f32> = (0..=20).map(|i| 0.105 - 0.01 * i as f32).collect();
        let colour: Vec<Vec3> = (0..20).map(|i| if i < 10 { Vec3::X } else { Vec3::Y }).collect();
        let r = render(&sdf, &colour, 2000.0);
        assert!(r.opacity > 0.999);
        // The crossing lies midway between points 10 and 11: the colour of section 10.
        assert!((r.colour - Vec3::Y).length() < 1e-2, "{:?}", r.colour);
    }
}
