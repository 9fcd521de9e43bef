//! Baking the learned, pose-dependent skinning into what every glTF viewer evaluates: four
//! joint influences per vertex and K morph targets (correctives) with per-frame weights.
//!
//! glTF applies morph targets before skinning, `v(f) = sum_k w_k J_k(f) (v_rest + sum_t
//! a_t(f) d_t)`, with `J_k(f) = G_k(f) G_k(canonical)^-1` here (the inverse bind matrices are the
//! canonical pose's joint transforms). So with `A_i(f)` the blended 4-joint matrix of vertex
//! i, the corrective that reproduces the learned vertex `u_i(f)` exactly is `c_i(f) =
//! A_i(f)^-1 u_i(f) - v_rest,i`. The correctives of the capture's training frames are
//! compressed by a truncated SVD (faer) to K targets; any frame's coefficients are the
//! projection of its correctives onto them (for training frames, the SVD's own), so K at least
//! the training frame count reproduces the training frames exactly.
//!
//! The four influences of a vertex are the four largest of its learned weights averaged over
//! the training frames, renormalised: the joints that carry it in the poses it was trained on,
//! so that the correctives (what four joints cannot express) stay small.

use glam::{Affine3A, Vec3, Vec3A};
use vinecs::skeleton::{Pose, Skeleton};

/// One frame to bake: its number, pose, and the learned model's posed vertices.
pub struct LearnedFrame {
    pub frame: u32,
    pub pose: Pose,
    pub vertices: Vec<Vec3>,
}

pub const INFLUENCES: usize = 4;

/// Joint indices and weights (sum 1) of every vertex, the largest first.
pub fn top_influences(mean_weights: &[f32], joints: usize) -> Vec<[(u16, f32); INFLUENCES]> {
    mean_weights
        .chunks_exact(joints)
        .map(|w| {
            let mut order: Vec<usize> = (0..joints).collect();
            order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
            let mut chosen = [(0u16, 0.0f32); INFLUENCES];
            for (slot, &j) in chosen.iter_mut().zip(&order) {
                *slot = (j as u16, w[j].max(0.0));
            }
            let total: f32 = chosen.iter().map(|(_, w)| w).sum();
            if total > 0.0 {
                chosen.iter_mut().for_each(|(_, w)| *w /= total);
            } else {
                chosen[0].1 = 1.0;
            }
            chosen
        })
        .collect()
}

/// `sum_k w_k J_k`: the matrix glTF skins a vertex with.
pub fn blended(influences: &[(u16, f32); INFLUENCES], transforms: &[Affine3A]) -> Affine3A {
    let mut m = Affine3A::ZERO;
    for &(j, w) in influences {
        m.matrix3 += transforms[j as usize].matrix3 * w;
        m.translation += transforms[j as usize].translation * w;
    }
    m
}

/// The correctives `[N]` that carry 4-joint skinning onto the learned vertices of one frame;
/// a vertex whose blended matrix is (nearly) singular gets none.
pub fn correctives(
    rest: &[Vec3],
    influences: &[[(u16, f32); INFLUENCES]],
    transforms: &[Affine3A],
    learned: &[Vec3],
) -> Vec<Vec3> {
    rest.iter()
        .zip(influences)
        .zip(learned)
        .map(|((&v, inf), &u)| {
            let a = blended(inf, transforms);
            if a.matrix3.determinant().abs() < 1e-6 { Vec3::ZERO } else { a.inverse().transform_point3(u) - v }
        })
        .collect()
}

/// K morph targets and the map from a frame's correctives to its coefficients.
pub struct Correctives {
    /// `[K][N]` displacements, each scaled so that training coefficients lie in `[-1, 1]`.
    pub targets: Vec<Vec<Vec3>>,
}

impl Correctives {
    /// The K leading singular directions of the training frames' correctives `[F][N]`
    /// (`K <= F`; fewer when the correctives have lower rank).
    pub fn fit(training: &[Vec<Vec3>], k: usize) -> anyhow::Result<Correctives> {
        let k = k.min(training.len());
        if k == 0 {
            return Ok(Correctives { targets: Vec::new() });
        }
        let n = training[0].len();
        let data = faer::Mat::<f64>::from_fn(training.len(), 3 * n, |f, c| training[f][c / 3][c % 3] as f64);
        let svd = data.thin_svd().map_err(|e| anyhow::anyhow!("the SVD of the correctives failed: {e:?}"))?;
        let (u, s, v) = (svd.U(), svd.S().column_vector(), svd.V());
        let mut targets = Vec::with_capacity(k);
        for t in 0..k {
            if s[t] <= s[0] * 1e-9 {
                break;
            }
            // Coefficients of the training frames are U S; scale the target by their largest.
            let scale = (0..training.len()).map(|f| (u[(f, t)] * s[t]).abs()).fold(0.0, f64::max);
            targets.push(
                (0..n).map(|i| Vec3::from_array([0, 1, 2].map(|a| (v[(3 * i + a, t)] * scale) as f32))).collect(),
            );
        }
        Ok(Correctives { targets })
    }

    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Least-squares coefficients of `correctives` on the targets (they are orthogonal).
    pub fn coefficients(&self, correctives: &[Vec3]) -> Vec<f32> {
        self.targets
            .iter()
            .map(|t| {
                let (dot, norm) = t
                    .iter()
                    .zip(correctives)
                    .fold((0.0f64, 0.0f64), |(d, n), (a, b)| (d + a.dot(*b) as f64, n + a.length_squared() as f64));
                if norm > 0.0 { (dot / norm) as f32 } else { 0.0 }
            })
            .collect()
    }

    /// `v_rest + sum_t a_t d_t`.
    pub fn morphed(&self, rest: &[Vec3], coefficients: &[f32]) -> Vec<Vec3> {
        let mut out = rest.to_vec();
        for (t, &a) in self.targets.iter().zip(coefficients) {
            for (o, d) in out.iter_mut().zip(t) {
                *o += *d * a;
            }
        }
        out
    }
}

/// The baked data laid out for posing many frames fast, as a viewer's vertex shader reads it:
/// per vertex its rest position, influences and its K target offsets side by side.
pub struct BakedPoser {
    rest: Vec<Vec3>,
    influences: Vec<[(u16, f32); INFLUENCES]>,
    /// `[N][K]`, vertex-major, 16-byte lanes for SIMD.
    offsets: Vec<Vec3A>,
    targets: usize,
}

impl BakedPoser {
    pub fn new(rest: &[Vec3], influences: &[[(u16, f32); INFLUENCES]], correctives: &Correctives) -> BakedPoser {
        let k = correctives.len();
        let mut offsets = vec![Vec3A::ZERO; rest.len() * k];
        for (t, target) in correctives.targets.iter().enumerate() {
            for (i, d) in target.iter().enumerate() {
                offsets[i * k + t] = Vec3A::from(*d);
            }
        }
        BakedPoser { rest: rest.to_vec(), influences: influences.to_vec(), offsets, targets: k }
    }

    /// The skinned, morphed vertices for morph weights `[K]` and joint matrices, in parallel
    /// over blocks of vertices.
    pub fn pose(&self, coefficients: &[f32], transforms: &[Affine3A]) -> Vec<Vec3> {
        use rayon::prelude::*;
        const BLOCK: usize = 1024;
        let k = self.targets;
        let mut out = vec![Vec3::ZERO; self.rest.len()];
        out.par_chunks_mut(BLOCK).enumerate().for_each(|(b, chunk)| {
            for (o, i) in chunk.iter_mut().zip(b * BLOCK..) {
                let offsets = &self.offsets[i * k..(i + 1) * k];
                let morphed = offsets.iter().zip(coefficients).fold(Vec3A::from(self.rest[i]), |v, (d, &a)| v + *d * a);
                *o = Vec3::from(blended(&self.influences[i], transforms).transform_point3a(morphed));
            }
        });
        out
    }
}

/// Mean and max distance (m) between two vertex sets.
pub fn distances(a: &[Vec3], b: &[Vec3]) -> (f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| (*x - *y).length() as f64).collect();
    (d.iter().sum::<f64>() / d.len().max(1) as f64, d.iter().copied().fold(0.0, f64::max))
}

/// The skinning transforms of a pose (the glTF joint matrices).
pub fn joint_matrices(skeleton: &Skeleton, canonical: &Pose, pose: &Pose) -> Vec<Affine3A> {
    skeleton.skinning_transforms(canonical, pose)
}
