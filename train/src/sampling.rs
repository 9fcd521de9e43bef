//! Which frames, views and pixels an iteration uses, and the noise on SkinNet's pose input:
//! drawn from generators seeded by (seed, stage, iteration), so that a resumed run draws
//! exactly what the original would have.

use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn iteration_rng(seed: u64, stage: usize, iteration: usize) -> ChaCha8Rng {
    let mix = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ ((stage as u64) << 48) ^ iteration as u64;
    ChaCha8Rng::seed_from_u64(mix)
}

/// Mixed into the seed of the pose-noise stream, so that it draws independently of the
/// frames, views and pixels (a run with noise sees the same ones as a run without).
const POSE_NOISE_STREAM: u64 = 0x706f_7365_6e6f_6973;

/// `len` draws of Gaussian noise with standard deviation `sigma` for one iteration, from a
/// stream of its own; None when `sigma` is 0.
pub fn pose_noise(sigma: f64, seed: u64, stage: usize, iteration: usize, len: usize) -> Option<Vec<f32>> {
    let normal = rand_distr::Normal::new(0.0, sigma).ok().filter(|_| sigma > 0.0)?;
    let mut rng = iteration_rng(seed ^ POSE_NOISE_STREAM, stage, iteration);
    Some((0..len).map(|_| rng.sample(normal) as f32).collect())
}

/// `count` distinct indices below `len` (all of them when `count >= len`), sorted.
pub fn distinct(rng: &mut impl Rng, len: usize, count: usize) -> Vec<usize> {
    let mut picked = sample(rng, len, count.min(len)).into_vec();
    picked.sort_unstable();
    picked
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_noise_has_its_deviation_repeats_per_iteration_and_is_off_at_zero() {
        assert!(pose_noise(0.0, 1, 0, 5, 10).is_none());
        let noise = pose_noise(0.3, 1, 0, 5, 20_000).unwrap();
        let mean = noise.iter().map(|&x| x as f64).sum::<f64>() / noise.len() as f64;
        let deviation = (noise.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / noise.len() as f64).sqrt();
        assert!(mean.abs() < 0.01 && (deviation - 0.3).abs() < 0.01, "mean {mean}, deviation {deviation}");
        assert_eq!(pose_noise(0.3, 1, 0, 5, 20_000).unwrap(), noise, "a resumed run must draw the same noise");
        assert_ne!(pose_noise(0.3, 1, 0, 6, 10).unwrap(), noise[..10], "every iteration draws anew");
    }
}
