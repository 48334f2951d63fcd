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
/// CPU has it, the same arithmetic in portable code otherwise: identical bits);
/// leftover rows by dots.
pub fn jtj_lower(jac: &[f64], ld: usize, np: usize, out: &mut [f64]) {
    assert!(ld % 8 == 0 && jac.len() >= ld * np && out.len() >= np * np);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::level() == 4 {
        // SAFETY: AVX-512F is present; all loads are within `jac` (asserted above).
        unsafe { jtj_tiles_avx512(jac, ld, np, out) };
        jtj_tail(jac, ld, np, out);
        return;
    }
    jtj_tiles_portable(jac, ld, np, out);
    jtj_tail(jac, ld, np, out);
}

#[inline(always)]
fn store_tile(acc: &[[f64; 8]; 16], rb: usize, cb: usize, np: usize, out: &mut [f64]) {
    for q in 0..4 {
        for p in 0..4 {
            let (r, c) = (rb * 4 + q, cb * 4 + p);
            if r >= c {
                out[c * np + r] = reduce8(&acc[q * 4 + p]);
            }
        }
    }
}

fn jtj_tiles_portable(jac: &[f64], ld: usize, np: usize, out: &mut [f64]) {
    let nb = np / 4;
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
unsafe fn jtj_tiles_avx512(jac: &[f64], ld: usize, np: usize, out: &mut [f64]) {
    use std::arch::x86_64::*;
    let nb = np / 4;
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

fn jtj_tail(jac: &[f64], ld: usize, np: usize, out: &mut [f64]) {
    let nb = np / 4;
    for c in 0..np {
        for r in c.max(4 * nb)..np {
            out[c * np + r] =
                crate::simd::dot(&jac[r * ld..(r + 1) * ld], &jac[c * ld..(c + 1) * ld]);
        }
    }
}

multiversion! {
    /// In-place Cholesky A = L Lᵀ of the lower triangle of `a` (n × n column-major);
    /// the strict upper triangle is not touched. False if a pivot is not > 0 and finite.
    pub fn cholesky_lower(a: &mut [f64], n: usize) -> bool {
        for j in 0..n {
            let d = a[j * n + j];
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let d = d.sqrt();
            a[j * n + j] = d;
            let inv = 1.0 / d;
            for i in j + 1..n {
                a[j * n + i] *= inv;
            }
            // Right-looking update of the trailing columns.
            let (head, tail) = a.split_at_mut((j + 1) * n);
            let colj = &head[j * n..];
            for c in j + 1..n {
                let f = colj[c];
                let dst = &mut tail[(c - j - 1) * n + c..(c - j) * n];
                let src = &colj[c..n];
                for (x, &y) in dst.iter_mut().zip(src) {
                    *x = (-f).mul_add(y, *x);
                }
            }
        }
        true
    }
}

multiversion! {
    /// Solves (L Lᵀ) z = b in place (`z` holds b on entry) with the factor of
    /// [`cholesky_lower`].
    pub fn cholesky_solve(l: &[f64], n: usize, z: &mut [f64]) {
        for j in 0..n {
            let v = z[j] / l[j * n + j];
            z[j] = v;
            let col = &l[j * n + j + 1..(j + 1) * n];
            for (x, &y) in z[j + 1..n].iter_mut().zip(col) {
                *x = (-v).mul_add(y, *x);
            }
        }
        for j in (0..n).rev() {
            let col = &l[j * n + j + 1..(j + 1) * n];
            let s = dot8(col, &z[j + 1..n]);
            z[j] = (z[j] - s) / l[j * n + j];
        }
    }
}

multiversion! {
    /// tr(A⁻¹) = ‖L⁻¹‖²_F for A = L Lᵀ; `y` is scratch of length n.
    pub fn cholesky_trace_inverse(l: &[f64], n: usize, y: &mut [f64]) -> f64 {
        let mut tr = 0.0;
        for k in 0..n {
            // Column k of L⁻¹: solve L y = e_k (y[..k] = 0).
            let y = &mut y[..n];
            y[k..].fill(0.0);
            y[k] = 1.0;
            for j in k..n {
                let v = y[j] / l[j * n + j];
                y[j] = v;
                let col = &l[j * n + j + 1..(j + 1) * n];
                for (x, &c) in y[j + 1..n].iter_mut().zip(col) {
                    *x = (-v).mul_add(c, *x);
                }
            }
            tr += dot8(&y[k..n], &y[k..n]);
        }
        tr
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_spd(n: usize, seed: u64) -> (Vec<f64>, nalgebra::DMatrix<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let b = nalgebra::DMatrix::from_fn(n + 7, n, |_, _| rng.random_range(-1.0..1.0));
        let a = b.transpose() * &b + nalgebra::DMatrix::identity(n, n) * 0.01;
        (a.as_slice().to_vec(), a)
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
            jtj_tiles_portable(&jac, ld, np, &mut portable);
            jtj_tail(&jac, ld, np, &mut portable);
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
        for n in [1, 5, 51] {
            let (mut a, am) = random_spd(n, n as u64 + 3);
            assert!(cholesky_lower(&mut a, n));
            let b: Vec<f64> = (0..n).map(|k| (k as f64 * 0.3).sin()).collect();
            let mut z = b.clone();
            cholesky_solve(&a, n, &mut z);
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
            let mut y = vec![0.0; n];
            let tr = cholesky_trace_inverse(&a, n, &mut y);
            let tw = am.try_inverse().unwrap().trace();
            assert!((tr - tw).abs() <= 1e-9 * tw, "{tr} vs {tw}");
        }
        let mut not_spd = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_lower(&mut not_spd, 2));
        let mut nan = vec![f64::NAN];
        assert!(!cholesky_lower(&mut nan, 1));
        let mut not_spd = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_lower(&mut not_spd, 2));
    }
}
