//! Keyframed node animation as glTF stores it, sampled at any time (glTF 2.0 interpolation:
//! STEP, LINEAR with spherical interpolation of rotations, CUBICSPLINE with tangents).

use glam::{Quat, Vec3, Vec4};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// One animated property of one node. For cubic splines `values` holds
/// `[in-tangent, value, out-tangent]` per key, as in glTF.
#[derive(Clone, Debug)]
pub struct Track<T> {
    pub times: Vec<f32>,
    pub values: Vec<T>,
    pub interpolation: Interpolation,
}

/// Values that tracks can interpolate.
pub trait Keyframe: Copy {
    fn lerp(a: Self, b: Self, t: f32) -> Self;
    fn hermite(p0: Self, m0: Self, p1: Self, m1: Self, t: f32, dt: f32) -> Self;
}

impl Keyframe for Vec3 {
    fn lerp(a: Self, b: Self, t: f32) -> Self {
        a.lerp(b, t)
    }
    fn hermite(p0: Self, m0: Self, p1: Self, m1: Self, t: f32, dt: f32) -> Self {
        let (t2, t3) = (t * t, t * t * t);
        p0 * (2.0 * t3 - 3.0 * t2 + 1.0)
            + m0 * (dt * (t3 - 2.0 * t2 + t))
            + p1 * (-2.0 * t3 + 3.0 * t2)
            + m1 * (dt * (t3 - t2))
    }
}

impl Keyframe for Quat {
    fn lerp(a: Self, b: Self, t: f32) -> Self {
        a.slerp(b, t)
    }
    fn hermite(p0: Self, m0: Self, p1: Self, m1: Self, t: f32, dt: f32) -> Self {
        let v = |q: Quat| Vec4::from(q);
        let (t2, t3) = (t * t, t * t * t);
        let r = v(p0) * (2.0 * t3 - 3.0 * t2 + 1.0)
            + v(m0) * (dt * (t3 - 2.0 * t2 + t))
            + v(p1) * (-2.0 * t3 + 3.0 * t2)
            + v(m1) * (dt * (t3 - t2));
        Quat::from_vec4(r).normalize()
    }
}

impl<T: Keyframe> Track<T> {
    fn value(&self, key: usize) -> T {
        match self.interpolation {
            Interpolation::CubicSpline => self.values[3 * key + 1],
            _ => self.values[key],
        }
    }

    /// The value at time `t`, clamped to the track's first and last keys.
    pub fn sample(&self, t: f32) -> T {
        let n = self.times.len();
        if n == 1 || t <= self.times[0] {
            return self.value(0);
        }
        if t >= self.times[n - 1] {
            return self.value(n - 1);
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let dt = self.times[k + 1] - self.times[k];
        let s = if dt > 0.0 { (t - self.times[k]) / dt } else { 0.0 };
        match self.interpolation {
            Interpolation::Step => self.value(k),
            Interpolation::Linear => T::lerp(self.value(k), self.value(k + 1), s),
            Interpolation::CubicSpline => {
                let out_tangent = self.values[3 * k + 2];
                let in_tangent = self.values[3 * (k + 1)];
                T::hermite(self.value(k), out_tangent, self.value(k + 1), in_tangent, s, dt)
            }
        }
    }
}

/// Animated translation, rotation and scale of one node; `None` keeps the node's default.
#[derive(Clone, Debug, Default)]
pub struct NodeTracks {
    pub translation: Option<Track<Vec3>>,
    pub rotation: Option<Track<Quat>>,
    pub scale: Option<Track<Vec3>>,
}

/// A named clip: tracks per glTF node index.
#[derive(Clone, Debug)]
pub struct Clip {
    pub name: String,
    pub start: f32,
    pub end: f32,
    pub nodes: Vec<(usize, NodeTracks)>,
}

impl Clip {
    pub fn duration(&self) -> f32 {
        self.end - self.start
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_step_and_cubic_sampling() {
        let linear = Track {
            times: vec![0.0, 1.0, 3.0],
            values: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            interpolation: Interpolation::Linear,
        };
        assert!((linear.sample(0.5) - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-6);
        assert!((linear.sample(2.0) - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);
        assert_eq!(linear.sample(-1.0), Vec3::ZERO);
        assert_eq!(linear.sample(9.0), Vec3::Y);
        let step = Track { interpolation: Interpolation::Step, ..linear.clone() };
        assert_eq!(step.sample(0.99), Vec3::ZERO);
        // Zero tangents: a smoothstep between the two values.
        let cubic = Track {
            times: vec![0.0, 2.0],
            values: vec![Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::ZERO],
            interpolation: Interpolation::CubicSpline,
        };
        assert!((cubic.sample(1.0).x - 0.5).abs() < 1e-6 && (cubic.sample(0.5).x - 0.15625).abs() < 1e-6);
    }
}
