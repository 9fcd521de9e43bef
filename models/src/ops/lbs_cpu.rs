//! The host kernels of `lbs` (Eq. 1) on plain row-major slices: forward and backward, in
//! parallel over chunks of vertices.
//!
//! The work is `W [rows, J] x T [J, 12]` products with tiny inner dimensions, at which a
//! general gemm spends much of its time packing operands and in masked edge kernels (12
//! columns on an 8-wide kernel). The blended matrices are therefore computed by a small
//! AVX2/FMA kernel that keeps four vertices' matrices in registers and applies them at once
//! (`M_n [v_n; 1]` forward, `M_n^T g_n` backward), never storing `M`; the long reductions of
//! the backward (`dW`, `dT`) stay gemms (matrixmultiply, the kernels burn's ndarray uses).
//! CPUs without AVX2 take the portable path: the blended matrices by gemm.

use std::mem::MaybeUninit;

use rayon::prelude::*;

/// Rows of vertices per task.
const ROWS: usize = 2048;

/// `C = A B` for row-major `A [m, k]` (strides `rsa`, `csa`), `B [k, n]` (strides `rsb`,
/// `csb`) into row-major `C [m, n]`. `C` may be uninitialised: with beta = 0 the kernels
/// only write it, which spares a zeroing pass over outputs as large as the weights.
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: isize,
    csa: isize,
    b: &[f32],
    rsb: isize,
    csb: isize,
    c: &mut [MaybeUninit<f32>],
) {
    assert!(c.len() >= m * n);
    // SAFETY: the extents given cover only elements inside `a`, `b` and `c` (checked by the
    // callers' shapes); `c` is exclusively borrowed and, with beta = 0, written, never read.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            0.0,
            c.as_mut_ptr().cast(),
            n as isize,
            1,
        )
    }
}

/// A vector of `len` values, every one of which `fill` writes, without zeroing it first.
fn filled(len: usize, fill: impl FnOnce(&mut [MaybeUninit<f32>])) -> Vec<f32> {
    let mut values = Vec::with_capacity(len);
    fill(&mut values.spare_capacity_mut()[..len]);
    // SAFETY: `fill` has written all `len` values (each caller covers its whole output).
    unsafe { values.set_len(len) };
    values
}

/// Calls `apply(r, M_r)` with the blended matrix `M_r = sum_j W_rj T_j` (row-major 3x4) of
/// every row `r` of `w_rows` (`rows x J`), in order: by the AVX2 kernel where `simd` asks for
/// it and the CPU has it (the tests ask for the portable path too).
fn for_each_blended(w_rows: &[f32], tb: &[[f32; 12]], simd: bool, apply: impl FnMut(usize, &[f32; 12])) {
    #[cfg(target_arch = "x86_64")]
    if simd && avx2_fma() {
        // SAFETY: `avx2_fma()` found both features on this CPU.
        return unsafe { for_each_blended_avx2(w_rows, tb, apply) };
    }
    let _ = simd;
    for_each_blended_portable(w_rows, tb, apply)
}

fn for_each_blended_portable(w_rows: &[f32], tb: &[[f32; 12]], mut apply: impl FnMut(usize, &[f32; 12])) {
    let j = tb.len();
    let rows = w_rows.len() / j;
    let m = filled(rows * 12, |m| gemm(rows, j, 12, w_rows, j as isize, 1, tb.as_flattened(), 12, 1, m));
    for (r, mr) in m.as_chunks::<12>().0.iter().enumerate() {
        apply(r, mr);
    }
}

/// Whether this CPU runs the AVX2/FMA kernel.
fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Four rows at a time: per joint one load of `T_j` (8 + 4 lanes) and two FMAs per row, eight
/// independent accumulators, enough to hide the FMA latency.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn for_each_blended_avx2(w_rows: &[f32], tb: &[[f32; 12]], mut apply: impl FnMut(usize, &[f32; 12])) {
    use std::arch::x86_64::*;
    let j = tb.len();
    let rows = w_rows.len() / j;
    let mut r0 = 0;
    while r0 + 4 <= rows {
        let block = &w_rows[r0 * j..][..4 * j];
        let (mut lo, mut hi) = ([_mm256_setzero_ps(); 4], [_mm_setzero_ps(); 4]);
        for (jj, t) in tb.iter().enumerate() {
            // SAFETY: `t` holds 12 values; the loads read values 0..8 and 8..12.
            let (t_lo, t_hi) = unsafe { (_mm256_loadu_ps(t.as_ptr()), _mm_loadu_ps(t.as_ptr().add(8))) };
            for r in 0..4 {
                let w = block[r * j + jj];
                lo[r] = _mm256_fmadd_ps(_mm256_set1_ps(w), t_lo, lo[r]);
                hi[r] = _mm_fmadd_ps(_mm_set1_ps(w), t_hi, hi[r]);
            }
        }
        for r in 0..4 {
            let mut m = [0f32; 12];
            // SAFETY: `m` has room for the 8 + 4 values stored.
            unsafe {
                _mm256_storeu_ps(m.as_mut_ptr(), lo[r]);
                _mm_storeu_ps(m.as_mut_ptr().add(8), hi[r]);
            }
            apply(r0 + r, &m);
        }
        r0 += 4;
    }
    for r in r0..rows {
        let mut m = [0f32; 12];
        for (&w, t) in w_rows[r * j..][..j].iter().zip(tb) {
            for k in 0..12 {
                m[k] += w * t[k];
            }
        }
        apply(r, &m);
    }
}

/// Fused forward: `v'_bn = M_bn [v_n; 1]` with the blended matrices never stored.
pub fn lbs_forward_slices(v: &[f32], w: &[f32], t: &[f32], (b, n, j): (usize, usize, usize)) -> Vec<f32> {
    let t = t.as_chunks::<12>().0;
    filled(b * n * 3, |out| {
        out.par_chunks_mut(n * 3).enumerate().for_each(|(bi, pose_out)| {
            pose_out.par_chunks_mut(ROWS * 3).enumerate().for_each(|(c, rows_out)| {
                let (n0, rows) = (c * ROWS, rows_out.len() / 3);
                let w_rows = &w[(bi * n + n0) * j..][..rows * j];
                for_each_blended(w_rows, &t[bi * j..][..j], true, |r, m| {
                    let p = &v[(n0 + r) * 3..][..3];
                    for i in 0..3 {
                        rows_out[r * 3 + i]
                            .write(m[4 * i] * p[0] + m[4 * i + 1] * p[1] + m[4 * i + 2] * p[2] + m[4 * i + 3]);
                    }
                });
            });
        });
    })
}

/// Fused backward for the upstream gradient `g [B, N, 3]`, per pose and chunk of vertices
/// with `X_n = g_n [v_n; 1]^T` (`[rows, 12]`): `dW = X T_b^T` and `dT_b += W^T X` by gemms,
/// `dV_n += M_n^T g_n` (3x3 part of the blended matrix) by the blending kernel. Chunks keep
/// their own `dT` and `dV` parts, summed afterwards; nothing of size `[B, N, 3, 4]` is kept.
/// Only the gradients asked for in `wanted` (vertices, weights, transforms) are computed; the
/// others come back empty (training never differentiates the template, so it skips `dV`).
pub fn lbs_backward_slices(
    v: &[f32],
    w: &[f32],
    t: &[f32],
    g: &[f32],
    (b, n, j): (usize, usize, usize),
    wanted: [bool; 3],
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let [want_v, want_w, want_t] = wanted;
    let chunk = |bi: usize, n0: usize, dw_rows: &mut [MaybeUninit<f32>]| {
        let rows = ROWS.min(n - n0);
        let tb = &t[bi * j * 12..][..j * 12];
        let (w_rows, g_rows) = (&w[(bi * n + n0) * j..][..rows * j], &g[(bi * n + n0) * 3..][..rows * 3]);
        let x = filled(rows * 12, |x| {
            for (r, row) in x.chunks_exact_mut(12).enumerate() {
                let (p, gr) = (&v[(n0 + r) * 3..][..3], &g_rows[r * 3..][..3]);
                for i in 0..3 {
                    for (k, value) in [gr[i] * p[0], gr[i] * p[1], gr[i] * p[2], gr[i]].into_iter().enumerate() {
                        row[4 * i + k].write(value);
                    }
                }
            }
        });
        if want_w {
            // dW [rows, J] = X [rows, 12] T_b^T [12, J]
            gemm(rows, 12, j, &x, 12, 1, tb, 1, 12, dw_rows);
        }
        let mut dt = Vec::new();
        if want_t {
            // dT_b [J, 12] = W^T [J, rows] X [rows, 12]
            dt = filled(j * 12, |dt| gemm(j, rows, 12, w_rows, 1, j as isize, &x, 12, 1, dt));
        }
        let mut dv = Vec::new();
        if want_v {
            dv = filled(rows * 3, |dv| {
                for_each_blended(w_rows, tb.as_chunks::<12>().0, true, |r, m| {
                    let gr = &g_rows[r * 3..][..3];
                    for k in 0..3 {
                        dv[r * 3 + k].write(gr[0] * m[k] + gr[1] * m[4 + k] + gr[2] * m[8 + k]);
                    }
                });
            });
        }
        (bi, n0, dv, dt)
    };
    let mut partials = Vec::new();
    let dw = if want_w {
        filled(b * n * j, |dw| {
            partials = dw
                .par_chunks_mut(n * j)
                .enumerate()
                .flat_map(|(bi, pose_dw)| {
                    pose_dw.par_chunks_mut(ROWS * j).enumerate().map(move |(c, dw_rows)| chunk(bi, c * ROWS, dw_rows))
                })
                .collect();
        })
    } else {
        let chunks = n.div_ceil(ROWS);
        partials = (0..b * chunks).into_par_iter().map(|e| chunk(e / chunks, (e % chunks) * ROWS, &mut [])).collect();
        Vec::new()
    };
    let mut dv = if want_v { vec![0f32; n * 3] } else { Vec::new() };
    let mut dt = if want_t { vec![0f32; b * j * 12] } else { Vec::new() };
    for (bi, n0, dv_part, dt_part) in partials {
        if want_v {
            dv[n0 * 3..][..dv_part.len()].iter_mut().zip(&dv_part).for_each(|(a, x)| *a += x);
        }
        if want_t {
            dt[bi * j * 12..][..j * 12].iter_mut().zip(&dt_part).for_each(|(a, x)| *a += x);
        }
    }
    (dv, dw, dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blended_rows(w: &[f32], t: &[[f32; 12]], simd: bool) -> Vec<[f32; 12]> {
        let mut rows = Vec::new();
        for_each_blended(w, t, simd, |r, m| {
            assert_eq!(r, rows.len(), "rows come in order");
            rows.push(*m);
        });
        rows
    }

    #[test]
    fn simd_and_portable_blending_agree() {
        // 4k + 3 rows, so both the four-row blocks and the tail run; 19 joints as CesiumMan.
        let (rows, j) = (4 * 25 + 3, 19);
        let value = |i: usize| ((i * 7919 % 1009) as f32 / 1009.0) - 0.5;
        let w: Vec<f32> = (0..rows * j).map(value).collect();
        let t: Vec<[f32; 12]> = (0..j).map(|jj| std::array::from_fn(|k| value(100_000 + jj * 12 + k))).collect();
        let portable = blended_rows(&w, &t, false);
        assert_eq!(portable.len(), rows);
        for (r, m) in portable.iter().enumerate() {
            for k in 0..12 {
                let exact: f64 = (0..j).map(|jj| w[r * j + jj] as f64 * t[jj][k] as f64).sum();
                assert!((m[k] as f64 - exact).abs() < 1e-5, "portable row {r}, entry {k}");
            }
        }
        if avx2_fma() {
            let simd = blended_rows(&w, &t, true);
            assert_eq!(simd.len(), rows);
            for (r, (a, b)) in simd.iter().zip(&portable).enumerate() {
                for k in 0..12 {
                    assert!((a[k] - b[k]).abs() < 1e-5, "row {r}, entry {k}: simd {} vs portable {}", a[k], b[k]);
                }
            }
        }
    }
}
