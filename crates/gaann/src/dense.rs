//! Small dense kernels for trainbr's N × N system (N = 51 for the paper): JᵀJ (the
//! hot part), Cholesky, triangular solves and tr(A⁻¹). Column-major storage, written
//! as plain loops over contiguous columns that the compiler vectorizes (run-time
//! dispatch in [`crate::simd`]). A fixed operation order makes every ISA variant give
//! the same bits. nalgebra is the reference these are tested against (and does the
//! LU fallback in [`crate::trainbr`]).
use crate::simd::{dot8, multiversion};

#[inline(always)]
fn reduce8(a: &[f64; 8]) -> f64 {
    ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]))
}

/// Lower triangle of G = JᵀJ (np × np, column-major, `out[c·np + r]`, r ≥ c) for J
/// column-major with leading dimension `ld` (a multiple of 8; rows beyond the data
/// are zero). 4 × 4 register tiles of 8-lane accumulators (explicit AVX-512 when the
/// CPU has it, the same arithmetic in portable code otherwise: identical bits).
/// When `jac` holds [`padded4`]`(np)` columns (the extra ones zero) the last partial
/// tile is computed as a tile too; otherwise leftover rows are done by dots.
pub fn jtj_lower(jac: &[f64], ld: usize, np: usize, out: &mut [f64]) {
    assert!(ld % 8 == 0 && jac.len() >= ld * np && out.len() >= np * np);
    let tiles = if jac.len() >= ld * padded4(np) {
        padded4(np) / 4
    } else {
        np / 4
    };
    #[cfg(target_arch = "x86_64")]
    if crate::simd::level() == 4 {
        // SAFETY: AVX-512F is present; all loads are within `jac` (checked above).
        unsafe { jtj_tiles_avx512(jac, ld, np, tiles, out) };
        jtj_tail(jac, ld, np, tiles, out);
        return;
    }
    jtj_tiles_portable(jac, ld, np, tiles, out);
    jtj_tail(jac, ld, np, tiles, out);
}

/// np rounded up to 4 (columns of a Jacobian buffer for the full-tile path).
pub fn padded4(np: usize) -> usize {
    np.div_ceil(4) * 4
}

#[inline(always)]
fn store_tile(acc: &[[f64; 8]; 16], rb: usize, cb: usize, np: usize, out: &mut [f64]) {
    for q in 0..4 {
        for p in 0..4 {
            let (r, c) = (rb * 4 + q, cb * 4 + p);
            if r >= c && r < np {
                out[c * np + r] = reduce8(&acc[q * 4 + p]);
            }
        }
    }
}

fn jtj_tiles_portable(jac: &[f64], ld: usize, np: usize, nb: usize, out: &mut [f64]) {
    for cb in 0..nb {
        for rb in cb..nb {
            let mut acc = [[0.0f64; 8]; 16];
            let mut s0 = 0;
            while s0 + 8 <= ld {
                for q in 0..4 {
                    let ra = (rb * 4 + q) * ld + s0;
                    for p in 0..4 {
                        let rc = (cb * 4 + p) * ld + s0;
                        let t = &mut acc[q * 4 + p];
                        for l in 0..8 {
                            t[l] = jac[ra + l].mul_add(jac[rc + l], t[l]);
                        }
                    }
                }
                s0 += 8;
            }
            store_tile(&acc, rb, cb, np, out);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn jtj_tiles_avx512(jac: &[f64], ld: usize, np: usize, nb: usize, out: &mut [f64]) {
    use std::arch::x86_64::*;
    let base = jac.as_ptr();
    for cb in 0..nb {
        for rb in cb..nb {
            let mut acc = [_mm512_setzero_pd(); 16];
            let pa = [0, 1, 2, 3].map(|q| base.add((rb * 4 + q) * ld));
            let pb = [0, 1, 2, 3].map(|p| base.add((cb * 4 + p) * ld));
            let mut s0 = 0;
            while s0 + 8 <= ld {
                let a = [0, 1, 2, 3].map(|q| _mm512_loadu_pd(pa[q].add(s0)));
                let b = [0, 1, 2, 3].map(|p| _mm512_loadu_pd(pb[p].add(s0)));
                for q in 0..4 {
                    for p in 0..4 {
                        acc[q * 4 + p] = _mm512_fmadd_pd(a[q], b[p], acc[q * 4 + p]);
                    }
                }
                s0 += 8;
            }
            let mut lanes = [[0.0f64; 8]; 16];
            for k in 0..16 {
                _mm512_storeu_pd(lanes[k].as_mut_ptr(), acc[k]);
            }
            store_tile(&lanes, rb, cb, np, out);
        }
    }
}

fn jtj_tail(jac: &[f64], ld: usize, np: usize, nb: usize, out: &mut [f64]) {
    for c in 0..np {
        for r in c.max(4 * nb)..np {
            out[c * np + r] =
                crate::simd::dot(&jac[r * ld..(r + 1) * ld], &jac[c * ld..(c + 1) * ld]);
        }
    }
}

/// `dst[b·8 + l] −= Σ_{k<kn} coef(k) · src[k·stride + b·8 + l]` for B blocks of 8,
/// `coef(k) = coefs[k·cstride]`: the accumulate-in-registers core of the Cholesky
/// and the inverse (one broadcast, B loads and B FMAs per k).
#[inline(always)]
fn gemv_sub_portable<const B: usize>(
    dst: &mut [f64],
    src: &[f64],
    stride: usize,
    coefs: &[f64],
    cstride: usize,
    kn: usize,
) {
    let mut acc = [[0.0f64; 8]; B];
    for b in 0..B {
        acc[b].copy_from_slice(&dst[b * 8..b * 8 + 8]);
    }
    for k in 0..kn {
        let f = coefs[k * cstride];
        let sk = &src[k * stride..k * stride + B * 8];
        for b in 0..B {
            for l in 0..8 {
                acc[b][l] = (-f).mul_add(sk[b * 8 + l], acc[b][l]);
            }
        }
    }
    for b in 0..B {
        dst[b * 8..b * 8 + 8].copy_from_slice(&acc[b]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn gemv_sub_avx512<const B: usize>(
    dst: *mut f64,
    src: *const f64,
    stride: usize,
    coefs: *const f64,
    cstride: usize,
    kn: usize,
) {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_setzero_pd(); B];
    for b in 0..B {
        acc[b] = _mm512_loadu_pd(dst.add(b * 8));
    }
    for k in 0..kn {
        let f = _mm512_set1_pd(*coefs.add(k * cstride));
        let sk = src.add(k * stride);
        for b in 0..B {
            acc[b] = _mm512_fnmadd_pd(f, _mm512_loadu_pd(sk.add(b * 8)), acc[b]);
        }
    }
    for b in 0..B {
        _mm512_storeu_pd(dst.add(b * 8), acc[b]);
    }
}

/// Dispatches [`gemv_sub_portable`] / AVX-512 over groups of at most 8 blocks.
/// `dst` has `blocks·8` entries; `src[k·stride ..]` has them for every k < kn.
fn gemv_sub(
    dst: &mut [f64],
    blocks: usize,
    src: &[f64],
    stride: usize,
    coefs: &[f64],
    cstride: usize,
    kn: usize,
) {
    assert!(dst.len() >= blocks * 8);
    assert!(
        kn == 0
            || (src.len() >= (kn - 1) * stride + blocks * 8 && coefs.len() > (kn - 1) * cstride)
    );
    let mut b0 = 0;
    while b0 < blocks {
        let g = (blocks - b0).min(8);
        let d = &mut dst[b0 * 8..];
        let s = &src[b0 * 8..];
        #[cfg(target_arch = "x86_64")]
        if crate::simd::level() == 4 {
            // SAFETY: AVX-512F present; bounds asserted above.
            unsafe {
                let (dp, sp, cp) = (d.as_mut_ptr(), s.as_ptr(), coefs.as_ptr());
                match g {
                    1 => gemv_sub_avx512::<1>(dp, sp, stride, cp, cstride, kn),
                    2 => gemv_sub_avx512::<2>(dp, sp, stride, cp, cstride, kn),
                    3 => gemv_sub_avx512::<3>(dp, sp, stride, cp, cstride, kn),
                    4 => gemv_sub_avx512::<4>(dp, sp, stride, cp, cstride, kn),
                    5 => gemv_sub_avx512::<5>(dp, sp, stride, cp, cstride, kn),
                    6 => gemv_sub_avx512::<6>(dp, sp, stride, cp, cstride, kn),
                    7 => gemv_sub_avx512::<7>(dp, sp, stride, cp, cstride, kn),
                    _ => gemv_sub_avx512::<8>(dp, sp, stride, cp, cstride, kn),
                }
            }
            b0 += g;
            continue;
        }
        match g {
            1 => gemv_sub_portable::<1>(d, s, stride, coefs, cstride, kn),
            2 => gemv_sub_portable::<2>(d, s, stride, coefs, cstride, kn),
            3 => gemv_sub_portable::<3>(d, s, stride, coefs, cstride, kn),
            4 => gemv_sub_portable::<4>(d, s, stride, coefs, cstride, kn),
            5 => gemv_sub_portable::<5>(d, s, stride, coefs, cstride, kn),
            6 => gemv_sub_portable::<6>(d, s, stride, coefs, cstride, kn),
            7 => gemv_sub_portable::<7>(d, s, stride, coefs, cstride, kn),
            _ => gemv_sub_portable::<8>(d, s, stride, coefs, cstride, kn),
        }
        b0 += g;
    }
}

/// Leading dimension used by the N × N kernels: n rounded up to 8.
pub fn padded(n: usize) -> usize {
    n.div_ceil(8) * 8
}

/// In-place Cholesky A = L Lᵀ of the lower triangle of `a` (n × n, column-major with
/// leading dimension `ld` = [`padded`]`(n)`; padding rows zero). Left-looking by
/// columns, the update of column j kept in registers. The strict upper triangle is
/// scratch (overwritten with garbage). False if a pivot is not > 0 and finite.
pub fn cholesky_lower(a: &mut [f64], n: usize, ld: usize) -> bool {
    assert!(ld % 8 == 0 && ld >= n && a.len() >= ld * n);
    for j in 0..n {
        let r0 = j / 8 * 8;
        let blocks = (ld - r0) / 8;
        if j > 0 {
            let (head, tail) = a.split_at_mut(j * ld);
            gemv_sub(
                &mut tail[r0..ld],
                blocks,
                &head[r0..],
                ld,
                &head[j..],
                ld,
                j,
            );
        }
        let d = a[j * ld + j];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * ld + j] = d;
        for v in &mut a[j * ld + j + 1..j * ld + n] {
            *v /= d;
        }
    }
    true
}

multiversion! {
    /// Solves (L Lᵀ) z = b in place (`z` holds b on entry) with the factor of
    /// [`cholesky_lower`] (leading dimension `ld`).
    pub fn cholesky_solve(l: &[f64], n: usize, ld: usize, z: &mut [f64]) {
        for j in 0..n {
            let v = z[j] / l[j * ld + j];
            z[j] = v;
            let col = &l[j * ld + j + 1..j * ld + n];
            for (x, &y) in z[j + 1..n].iter_mut().zip(col) {
                *x = (-v).mul_add(y, *x);
            }
        }
        for j in (0..n).rev() {
            let col = &l[j * ld + j + 1..j * ld + n];
            let s = dot8(col, &z[j + 1..n]);
            z[j] = (z[j] - s) / l[j * ld + j];
        }
    }
}

/// tr(A⁻¹) = ‖L⁻¹‖²_F for A = L Lᵀ ([`cholesky_lower`], leading dimension `ld`).
/// X = L⁻¹ is built row by row in `x` (row-major, ld × ld scratch):
/// X_{i,·} = (e_i − Σ_{j<i} L_{ij} X_{j,·}) / L_ii.
pub fn cholesky_trace_inverse(l: &[f64], n: usize, ld: usize, x: &mut [f64]) -> f64 {
    assert!(x.len() >= ld * ld && l.len() >= ld * n);
    let mut tr = 0.0;
    for i in 0..n {
        let (done, rest) = x.split_at_mut(i * ld);
        let row = &mut rest[..ld];
        row.fill(0.0);
        let blocks = i.div_ceil(8);
        if i > 0 {
            gemv_sub(row, blocks, done, ld, &l[i..], ld, i);
        }
        let d = l[i * ld + i];
        for v in &mut row[..i] {
            *v /= d;
        }
        row[i] = 1.0 / d;
        tr += crate::simd::dot(&row[..=i], &row[..=i]);
    }
    tr
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_spd(n: usize, seed: u64) -> (Vec<f64>, nalgebra::DMatrix<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let b = nalgebra::DMatrix::from_fn(n + 7, n, |_, _| rng.random_range(-1.0..1.0));
        let a = b.transpose() * &b + nalgebra::DMatrix::identity(n, n) * 0.01;
        let ld = padded(n);
        let mut p = vec![0.0; ld * n];
        for c in 0..n {
            for r in 0..n {
                // Lower triangle only; garbage above to show it is not read.
                p[c * ld + r] = if r >= c { a[(r, c)] } else { f64::NAN };
            }
        }
        (p, a)
    }

    #[test]
    fn jtj_matches_nalgebra() {
        for (n, np) in [(229usize, 51usize), (17, 6), (8, 3), (40, 9)] {
            let ld = n.div_ceil(8) * 8;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
            let mut jac = vec![0.0; ld * np];
            for c in 0..np {
                for s in 0..n {
                    jac[c * ld + s] = rng.random_range(-1.0..1.0);
                }
            }
            let j = nalgebra::DMatrix::from_fn(n, np, |s, c| jac[c * ld + s]);
            let g = j.transpose() * &j;
            let mut out = vec![f64::NAN; np * np];
            jtj_lower(&jac, ld, np, &mut out);
            let mut portable = vec![f64::NAN; np * np];
            jtj_tiles_portable(&jac, ld, np, np / 4, &mut portable);
            jtj_tail(&jac, ld, np, np / 4, &mut portable);
            // The padded full-tile path gives the same values (to rounding: other order).
            let mut padj = jac.clone();
            padj.resize(ld * padded4(np), 0.0);
            let mut padded_out = vec![f64::NAN; np * np];
            jtj_lower(&padj, ld, np, &mut padded_out);
            for c in 0..np {
                for r in c..np {
                    assert_eq!(
                        out[c * np + r].to_bits(),
                        portable[c * np + r].to_bits(),
                        "SIMD and portable paths differ"
                    );
                }
            }
            for c in 0..np {
                for r in c..np {
                    assert!(
                        (out[c * np + r] - g[(r, c)]).abs() < 1e-12 * (1.0 + g[(r, c)].abs()),
                        "({r},{c})"
                    );
                }
            }
        }
    }

    #[test]
    fn cholesky_solve_and_trace_match_nalgebra() {
        for n in [1usize, 5, 8, 9, 51, 70] {
            let ld = padded(n);
            let (mut a, am) = random_spd(n, n as u64 + 3);
            assert!(cholesky_lower(&mut a, n, ld));
            let lref = am.clone().cholesky().unwrap().l();
            for c in 0..n {
                for r in c..n {
                    assert!(
                        (a[c * ld + r] - lref[(r, c)]).abs() < 1e-10 * lref.amax(),
                        "L({r},{c})"
                    );
                }
            }
            let b: Vec<f64> = (0..n).map(|k| (k as f64 * 0.3).sin()).collect();
            let mut z = b.clone();
            cholesky_solve(&a, n, ld, &mut z);
            let want = am
                .clone()
                .cholesky()
                .unwrap()
                .solve(&nalgebra::DVector::from_vec(b));
            for k in 0..n {
                assert!(
                    (z[k] - want[k]).abs() <= 1e-9 * want.amax(),
                    "{n}: {} vs {}",
                    z[k],
                    want[k]
                );
            }
            let mut x = vec![0.0; ld * ld];
            let tr = cholesky_trace_inverse(&a, n, ld, &mut x);
            let tw = am.try_inverse().unwrap().trace();
            assert!((tr - tw).abs() <= 1e-9 * tw, "{tr} vs {tw}");
        }
        let mut not_spd = vec![
            1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        assert!(!cholesky_lower(&mut not_spd, 2, 8));
        let mut nan = vec![f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!(!cholesky_lower(&mut nan, 1, 8));
    }

    #[test]
    fn gemv_paths_agree_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let src: Vec<f64> = (0..40 * 80).map(|_| rng.random_range(-1.0..1.0)).collect();
        let coefs: Vec<f64> = (0..40 * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let d0: Vec<f64> = (0..80).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut a = d0.clone();
        gemv_sub(&mut a, 10, &src, 80, &coefs, 3, 40);
        let mut b = d0.clone();
        gemv_sub_portable::<8>(&mut b, &src, 80, &coefs, 3, 40);
        gemv_sub_portable::<2>(&mut b[64..], &src[64..], 80, &coefs, 3, 40);
        for k in 0..80 {
            assert_eq!(a[k].to_bits(), b[k].to_bits());
        }
    }
}
