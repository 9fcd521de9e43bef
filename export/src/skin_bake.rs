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
//! The four influences of a vertex are the joints of the four largest of its learned weights
//! averaged over the training frames: the joints that carry it in the poses it was trained on.
//! Their weights are then fitted ([`fit_influence_weights`]) so that plain 4-joint skinning is
//! as close as it can be to the learned vertices over those frames, which leaves the
//! correctives (what four joints cannot express) as small as these joints allow.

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

/// The weights of each vertex's chosen joints that bring 4-joint skinning closest to the
/// learned vertices: least squares over the posed positions of every frame in `frames`
/// (joint transforms, learned vertices), the weights non-negative and summing to one. A small
/// pull towards the given weights (1e-4 of the problem's scale) keeps joints that move alike
/// determined. Solved per vertex on the 4 x 4 normal equations with the sum constraint
/// (KKT system), dropping the most negative weight until none is; a vertex keeps its given
/// weights where they fit no worse.
pub fn fit_influence_weights(
    rest: &[Vec3],
    influences: &[[(u16, f32); INFLUENCES]],
    frames: &[(Vec<Affine3A>, Vec<Vec3>)],
) -> Vec<[(u16, f32); INFLUENCES]> {
    use rayon::prelude::*;
    rest.par_iter()
        .zip(influences.par_iter())
        .enumerate()
        .map(|(i, (&v, given))| {
            let mut gram = [[0.0f64; INFLUENCES]; INFLUENCES];
            let mut rhs = [0.0f64; INFLUENCES];
            let mut target = 0.0f64;
            for (transforms, learned) in frames {
                let p = given.map(|(j, _)| transforms[j as usize].transform_point3(v).as_dvec3());
                let u = learned[i].as_dvec3();
                for a in 0..INFLUENCES {
                    rhs[a] += p[a].dot(u);
                    for b in 0..INFLUENCES {
                        gram[a][b] += p[a].dot(p[b]);
                    }
                }
                target += u.dot(u);
            }
            let start = given.map(|(_, w)| w as f64);
            let error = |w: &[f64; INFLUENCES]| {
                let mut e = target;
                for a in 0..INFLUENCES {
                    e -= 2.0 * w[a] * rhs[a];
                    for b in 0..INFLUENCES {
                        e += w[a] * gram[a][b] * w[b];
                    }
                }
                e
            };
            let ridge = 1e-4 * (0..INFLUENCES).map(|a| gram[a][a]).sum::<f64>() / INFLUENCES as f64 + 1e-12;
            let mut active = [true; INFLUENCES];
            let fitted = loop {
                let Some(w) = constrained_least_squares(&gram, &rhs, &start, ridge, &active) else { break None };
                match (0..INFLUENCES).filter(|&a| active[a] && w[a] < 0.0).min_by(|&a, &b| w[a].total_cmp(&w[b])) {
                    Some(worst) => active[worst] = false,
                    None => break Some(w),
                }
            };
            let weights = match fitted {
                Some(w) if error(&w) < error(&start) => w,
                _ => start,
            };
            let mut out: [(u16, f32); INFLUENCES] = std::array::from_fn(|a| (given[a].0, weights[a].max(0.0) as f32));
            let total: f32 = out.iter().map(|(_, w)| w).sum();
            out.iter_mut().for_each(|(_, w)| *w /= total);
            out.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            out
        })
        .collect()
}

/// `argmin w^T (G + rI) w - 2 (h + r w0)^T w` over the `active` weights with `sum w = 1`
/// and the others zero, by the KKT system; `None` when it is singular.
fn constrained_least_squares(
    gram: &[[f64; INFLUENCES]; INFLUENCES],
    rhs: &[f64; INFLUENCES],
    start: &[f64; INFLUENCES],
    ridge: f64,
    active: &[bool; INFLUENCES],
) -> Option<[f64; INFLUENCES]> {
    let index: Vec<usize> = (0..INFLUENCES).filter(|&a| active[a]).collect();
    let n = index.len();
    if n == 0 {
        return None;
    }
    // Rows: the n stationarity equations, then the constraint; unknowns: w_active, mu.
    let mut m = vec![vec![0.0f64; n + 2]; n + 1];
    for (r, &a) in index.iter().enumerate() {
        for (c, &b) in index.iter().enumerate() {
            m[r][c] = gram[a][b] + if a == b { ridge } else { 0.0 };
        }
        m[r][n] = 1.0;
        m[r][n + 1] = rhs[a] + ridge * start[a];
        m[n][r] = 1.0;
    }
    m[n][n + 1] = 1.0;
    // Gaussian elimination with partial pivoting on the (n + 1)-square system.
    for col in 0..=n {
        let pivot = (col..=n).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col].abs() < 1e-300 {
            return None;
        }
        m.swap(col, pivot);
        for row in 0..=n {
            if row != col {
                let f = m[row][col] / m[col][col];
                for c in col..n + 2 {
                    m[row][c] -= f * m[col][c];
                }
            }
        }
    }
    let mut w = [0.0f64; INFLUENCES];
    for (r, &a) in index.iter().enumerate() {
        w[a] = m[r][n + 1] / m[r][r];
    }
    w.iter().all(|x| x.is_finite()).then_some(w)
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

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;
    use rand::{Rng, SeedableRng};

    fn random_transforms(rng: &mut rand_chacha::ChaCha8Rng, joints: usize) -> Vec<Affine3A> {
        (0..joints)
            .map(|_| {
                let axis = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 1.0).normalize();
                let t =
                    Vec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2));
                Affine3A::from_rotation_translation(Quat::from_axis_angle(axis, rng.random_range(-1.0..1.0)), t)
            })
            .collect()
    }

    #[test]
    fn fitted_weights_recover_the_weights_that_made_the_vertices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let rest = vec![Vec3::new(0.1, 0.4, -0.2), Vec3::new(-0.3, 0.2, 0.5)];
        let truth = [[(2u16, 0.5f32), (0, 0.3), (5, 0.2), (1, 0.0)], [(4, 0.7), (3, 0.3), (0, 0.0), (1, 0.0)]];
        let frames: Vec<(Vec<Affine3A>, Vec<Vec3>)> = (0..12)
            .map(|_| {
                let t = random_transforms(&mut rng, 6);
                let learned = rest.iter().zip(&truth).map(|(&v, inf)| blended(inf, &t).transform_point3(v)).collect();
                (t, learned)
            })
            .collect();
        // Same joints, wrong weights (as the averaged learned weights would be).
        let given = [[(2u16, 0.25f32), (0, 0.25), (5, 0.25), (1, 0.25)], [(4, 0.4), (3, 0.4), (0, 0.1), (1, 0.1)]];
        let fitted = fit_influence_weights(&rest, &given, &frames);
        for (fit, truth) in fitted.iter().zip(&truth) {
            for &(j, w) in truth {
                let got = fit.iter().find(|(k, _)| *k == j).unwrap().1;
                assert!((got - w).abs() < 2e-3, "joint {j}: {got} instead of {w} ({fit:?})");
            }
            assert!((fit.iter().map(|(_, w)| w).sum::<f32>() - 1.0).abs() < 1e-5);
            assert!(fit.windows(2).all(|p| p[0].1 >= p[1].1), "largest first: {fit:?}");
        }
    }

    #[test]
    fn fitted_weights_stay_non_negative_and_never_fit_worse() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let rest: Vec<Vec3> =
            (0..50).map(|_| Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.3)).collect();
        let given: Vec<[(u16, f32); INFLUENCES]> = (0..50).map(|_| [(0, 0.4), (1, 0.3), (2, 0.2), (3, 0.1)]).collect();
        // Learned vertices no 4-joint blend reproduces (noise on top of joint 4's transform).
        let frames: Vec<(Vec<Affine3A>, Vec<Vec3>)> = (0..8)
            .map(|_| {
                let t = random_transforms(&mut rng, 5);
                let learned = rest
                    .iter()
                    .map(|&v| t[4].transform_point3(v) + Vec3::splat(rng.random_range(-0.05..0.05)))
                    .collect();
                (t, learned)
            })
            .collect();
        let error = |inf: &[[(u16, f32); INFLUENCES]]| -> f32 {
            frames
                .iter()
                .map(|(t, learned)| {
                    rest.iter()
                        .zip(inf)
                        .zip(learned)
                        .map(|((&v, w), &u)| (blended(w, t).transform_point3(v) - u).length_squared())
                        .sum::<f32>()
                })
                .sum()
        };
        let fitted = fit_influence_weights(&rest, &given, &frames);
        assert!(fitted.iter().flatten().all(|&(_, w)| w >= 0.0));
        assert!(error(&fitted) <= error(&given) * (1.0 + 1e-5), "{} > {}", error(&fitted), error(&given));
    }
}
