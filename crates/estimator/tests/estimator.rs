//! Core vs. a plain reference implementation, batch vs. single, envelope edges.
use gyrowheel_estimator::compiled::Isa;
use gyrowheel_estimator::model::{Network, PaperModel};
use gyrowheel_estimator::synthetic::{synthetic_model, PAPER_SPIN, PAPER_TILT_MAX};
use gyrowheel_estimator::tanh::FastTanhOf;
use gyrowheel_estimator::*;

const EPS: f64 = f64::EPSILON;

/// Eq. (23) literally: `x̄ = (2x − (xmax + xmin))/(xmax − xmin)`; constant range: gain 1, xmin ↦ −1.
fn map(x: f64, xmin: f64, xmax: f64) -> f64 {
    if xmax == xmin {
        x - xmin - 1.0
    } else {
        (2.0 * x - (xmax + xmin)) / (xmax - xmin)
    }
}

fn unmap(y: f64, xmin: f64, xmax: f64) -> f64 {
    if xmax == xmin {
        y + 1.0 + xmin
    } else {
        ((xmax - xmin) * y + (xmax + xmin)) / 2.0
    }
}

/// Eq. (21) with plain loops and libm's tanh; returns (value, error scale): the scale
/// is the sum of the magnitudes of every term, which bounds the rounding error of
/// any evaluation order by a small multiple of EPS·scale.
#[allow(clippy::needless_range_loop)] // plain loops on purpose: the reference
fn reference_net(n: &Network, x: [f64; 3]) -> (f64, f64) {
    let xb: Vec<f64> = (0..3)
        .map(|i| map(x[i], n.input_map[i].xmin, n.input_map[i].xmax))
        .collect();
    let mut ybar = n.b2;
    let mut scale = n.b2.abs();
    for j in 0..n.n_hidden {
        let mut pre = n.b1[j];
        let mut pscale = n.b1[j].abs();
        for i in 0..3 {
            pre += n.w1[j * 3 + i] * xb[i];
            pscale += (n.w1[j * 3 + i] * xb[i]).abs() + n.w1[j * 3 + i].abs();
        }
        let t = libm::tanh(pre);
        ybar += n.w2[j] * t;
        // tanh error (a few ulp of t) + propagated pre-activation error (|tanh'| ≤ 1)
        scale += n.w2[j].abs() * (t.abs() + pscale);
    }
    let (lo, hi) = (n.target_map.xmin, n.target_map.xmax);
    let y = unmap(ybar, lo, hi);
    let h = if hi == lo { 1.0 } else { 0.5 * (hi - lo) };
    (y, h * (scale + 1.0) + lo.abs() + hi.abs())
}

fn reference(m: &PaperModel, t: &Telemetry) -> (f64, f64, f64, f64) {
    let x = [t.phi_x, t.phi_y, t.omega_s];
    let (drex, sdx) = reference_net(&m.delta_rex, x);
    let (drey, sdy) = reference_net(&m.delta_rey, x);
    let (ktx, skx) = reference_net(&m.k_tx, x);
    let (kty, sky) = reference_net(&m.k_ty, x);
    let wcx = -kty * t.i_y - drex;
    let wcy = ktx * t.i_x - drey;
    (
        wcx,
        wcy,
        sky * t.i_y.abs() + sdx + wcx.abs(),
        skx * t.i_x.abs() + sdy + wcy.abs(),
    )
}

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn u(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
}

/// Telemetry over (and a little beyond) the paper's envelope.
fn telemetry(n: usize, seed: u64) -> Vec<Telemetry> {
    let mut r = Rng(seed | 1);
    (0..n)
        .map(|_| {
            let a = r.u(0.0, 1.2 * PAPER_TILT_MAX);
            let l = r.u(-0.3, 1.9);
            Telemetry {
                phi_x: a * l.cos(),
                phi_y: a * l.sin(),
                omega_s: r.u(120.0, 190.0),
                i_x: r.u(-0.05, 0.05),
                i_y: r.u(-0.05, 0.05),
            }
        })
        .collect()
}

fn isas() -> Vec<Isa> {
    [Isa::Baseline, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| i.available())
        .collect()
}

#[test]
fn core_matches_plain_reference() {
    for (seed, nh) in [(1, 10), (2, 1), (3, 16), (4, 7)] {
        let m = synthetic_model(seed, nh);
        let est = PaperEstimator::from_model(&m).unwrap();
        let mut worst = 0.0f64;
        for t in telemetry(2000, seed * 77) {
            let (wcx, wcy, sx, sy) = reference(&m, &t);
            let e = est.estimate(&t);
            let rx = (e.omega_cx - wcx).abs() / (EPS * sx);
            let ry = (e.omega_cy - wcy).abs() / (EPS * sy);
            worst = worst.max(rx).max(ry);
            assert!(
                rx <= 4.0 && ry <= 4.0,
                "n_h={nh} {t:?}: {e:?} vs ({wcx:e}, {wcy:e}): {rx} {ry} eps·scale"
            );
            // the libm variant of the compiled form, and both arithmetic variants
            let l = est.estimate_libm(&t);
            assert!((l.omega_cx - wcx).abs() <= 4.0 * EPS * sx);
            for e in [
                est.estimate_with::<FastTanhOf<true>>(&t),
                est.estimate_with::<FastTanhOf<false>>(&t),
            ] {
                assert!((e.omega_cx - wcx).abs() <= 4.0 * EPS * sx, "{e:?}");
                assert!((e.omega_cy - wcy).abs() <= 4.0 * EPS * sy, "{e:?}");
            }
        }
        eprintln!("n_h = {nh}: worst error {worst:.2} eps·scale");
    }
}

#[test]
fn coefficients_match_reference() {
    let m = synthetic_model(9, 10);
    let est = PaperEstimator::from_model(&m).unwrap();
    for t in telemetry(500, 5) {
        let x = [t.phi_x, t.phi_y, t.omega_s];
        let c = est.coefficients(x);
        for (got, net) in [
            (c.delta_rex, &m.delta_rex),
            (c.delta_rey, &m.delta_rey),
            (c.k_tx, &m.k_tx),
            (c.k_ty, &m.k_ty),
        ] {
            let (want, s) = reference_net(net, x);
            assert!(
                (got - want).abs() <= 4.0 * EPS * s,
                "{} {got:e} vs {want:e}",
                net.name
            );
        }
    }
}

#[test]
fn constant_ranges_map_like_mapminmax() {
    let mut m = synthetic_model(11, 5);
    m.delta_rex.input_map[2].xmax = m.delta_rex.input_map[2].xmin; // constant ωs range
    m.k_tx.target_map.xmax = m.k_tx.target_map.xmin; // constant target
    let est = PaperEstimator::from_model(&m).unwrap();
    for t in telemetry(200, 3) {
        let (wcx, wcy, sx, sy) = reference(&m, &t);
        let e = est.estimate(&t);
        assert!((e.omega_cx - wcx).abs() <= 4.0 * EPS * sx);
        assert!((e.omega_cy - wcy).abs() <= 4.0 * EPS * sy);
    }
}

fn same(a: &RateEstimate, b: &RateEstimate) -> bool {
    a.omega_cx.to_bits() == b.omega_cx.to_bits()
        && a.omega_cy.to_bits() == b.omega_cy.to_bits()
        && a.flags == b.flags
        && a.in_envelope == b.in_envelope
}

#[test]
fn batch_equals_single_bit_for_bit() {
    let m = synthetic_model(21, 10);
    let est = PaperEstimator::from_model(&m).unwrap();
    let mut rows = telemetry(1000, 99);
    rows[3].phi_x = f64::NAN;
    rows[4].i_y = f64::INFINITY;
    let single: Vec<RateEstimate> = rows
        .iter()
        .map(|t| est.estimate_isa(Isa::Baseline, t))
        .collect();
    for isa in isas() {
        for t in rows.iter().zip(&single) {
            let e = est.estimate_isa(isa, t.0);
            assert!(
                same(&e, t.1) || (e.omega_cx.is_nan() && t.1.omega_cx.is_nan()),
                "{isa:?} {:?}",
                t.0
            );
        }
        for n in [0usize, 1, 15, 16, 17, 33, 1000] {
            let mut out = vec![RateEstimate::default(); n];
            est.estimate_slice_isa(isa, &rows[..n], &mut out).unwrap();
            for k in 0..n {
                assert!(
                    same(&out[k], &single[k]) || (k == 3 && out[k].omega_cx.is_nan()),
                    "{isa:?} n={n} row {k}: {:?} vs {:?}",
                    out[k],
                    single[k]
                );
            }
        }
    }
    // both arithmetic variants: batch == single
    let a: Vec<RateEstimate> = rows
        .iter()
        .map(|t| est.estimate_with::<FastTanhOf<false>>(t))
        .collect();
    let mut b = vec![RateEstimate::default(); rows.len()];
    est.estimate_slice_with::<FastTanhOf<false>>(&rows, &mut b)
        .unwrap();
    for k in [0usize, 1, 2, 5, 17, 500, 999] {
        assert!(same(&a[k], &b[k]), "unfused row {k}");
    }
    let a: Vec<RateEstimate> = rows[..40]
        .iter()
        .map(|t| est.estimate_with::<FastTanhOf<true>>(t))
        .collect();
    for k in [0usize, 1, 2, 5, 17, 39] {
        assert!(same(&a[k], &single[k]), "fused baseline row {k}");
    }
    // columns API (best ISA)
    let n = rows.len();
    let col = |f: fn(&Telemetry) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (px, py, ws, ix, iy) = (
        col(|t| t.phi_x),
        col(|t| t.phi_y),
        col(|t| t.omega_s),
        col(|t| t.i_x),
        col(|t| t.i_y),
    );
    let (mut cx, mut cy, mut fl) = (vec![0.0; n], vec![0.0; n], vec![EnvelopeFlags::IN; n]);
    est.estimate_columns(
        TelemetryColumns {
            phi_x: &px,
            phi_y: &py,
            omega_s: &ws,
            i_x: &ix,
            i_y: &iy,
        },
        RateColumns {
            omega_cx: &mut cx,
            omega_cy: &mut cy,
            flags: &mut fl,
        },
    )
    .unwrap();
    for k in 0..n {
        let s = &single[k];
        assert_eq!(fl[k], s.flags);
        if k != 3 && k != 4 {
            assert_eq!(cx[k].to_bits(), s.omega_cx.to_bits(), "row {k}");
            assert_eq!(cy[k].to_bits(), s.omega_cy.to_bits(), "row {k}");
        }
    }
    assert!(fl[3].contains(EnvelopeFlags::NON_FINITE) && fl[4].contains(EnvelopeFlags::NON_FINITE));
    // mismatched lengths are an error, not a panic
    let err = est
        .estimate_columns(
            TelemetryColumns {
                phi_x: &px,
                phi_y: &py[1..],
                omega_s: &ws,
                i_x: &ix,
                i_y: &iy,
            },
            RateColumns {
                omega_cx: &mut cx,
                omega_cy: &mut cy,
                flags: &mut fl,
            },
        )
        .unwrap_err();
    assert_eq!(err.slice, "phi_y");
    let mut short = vec![RateEstimate::default(); 3];
    assert!(est.estimate_slice(&rows[..4], &mut short).is_err());
}

fn at(est: &PaperEstimator, phi_x: f64, phi_y: f64, omega_s: f64) -> EnvelopeFlags {
    est.estimate(&Telemetry {
        phi_x,
        phi_y,
        omega_s,
        i_x: 0.01,
        i_y: -0.01,
    })
    .flags
}

#[test]
fn envelope_edges() {
    let m = synthetic_model(5, 10);
    let est = PaperEstimator::from_model(&m).unwrap();
    let tm = PAPER_TILT_MAX;
    let (s0, s1) = PAPER_SPIN;
    let w = 157.08;
    // inside, corners of the grid, on the rays λ = 0 and λ = π/2
    assert_eq!(at(&est, 0.0, 0.0, w), EnvelopeFlags::IN);
    assert_eq!(at(&est, tm, 0.0, s0), EnvelopeFlags::IN);
    assert_eq!(at(&est, 0.0, tm, s1), EnvelopeFlags::IN);
    let l = core::f64::consts::FRAC_PI_2;
    assert_eq!(at(&est, tm * l.cos(), tm * l.sin(), w), EnvelopeFlags::IN);
    let d = core::f64::consts::FRAC_PI_4;
    assert_eq!(at(&est, tm * d.cos(), tm * d.sin(), w), EnvelopeFlags::IN);
    // tilt: within tolerance in, beyond out
    assert!(at(&est, tm + 0.5e-9, 0.0, w).in_envelope());
    assert_eq!(at(&est, tm + 2e-9, 0.0, w), EnvelopeFlags::TILT);
    // spin
    assert!(at(&est, 0.01, 0.01, s0 - 1e-8).in_envelope());
    assert_eq!(at(&est, 0.01, 0.01, s0 - 1e-6), EnvelopeFlags::SPIN);
    assert_eq!(at(&est, 0.01, 0.01, s1 + 1e-6), EnvelopeFlags::SPIN);
    // sector [0, π/2]: just outside by < tol in, by more out; negative directions out
    assert!(at(&est, 0.03, -0.5e-9, w).in_envelope());
    assert_eq!(at(&est, 0.03, -1e-6, w), EnvelopeFlags::SECTOR);
    assert!(at(&est, -0.5e-9, 0.03, w).in_envelope());
    assert_eq!(at(&est, -1e-6, 0.03, w), EnvelopeFlags::SECTOR);
    assert_eq!(at(&est, -0.02, -0.02, w), EnvelopeFlags::SECTOR);
    assert_eq!(at(&est, -0.02, 0.0, w), EnvelopeFlags::SECTOR);
    // near the origin the direction is undefined: in
    assert!(at(&est, -1e-10, -1e-10, w).in_envelope());
    // several at once, and non-finite
    assert_eq!(
        at(&est, -0.1, 0.0, 10.0),
        EnvelopeFlags::TILT | EnvelopeFlags::SPIN | EnvelopeFlags::SECTOR
    );
    assert!(at(&est, f64::NAN, 0.0, w).contains(EnvelopeFlags::NON_FINITE));
    assert!(!at(&est, 0.0, 0.0, f64::INFINITY).in_envelope());
    let e = est.estimate(&Telemetry {
        phi_x: 0.01,
        phi_y: 0.01,
        omega_s: w,
        i_x: f64::NAN,
        i_y: 0.0,
    });
    assert!(!e.in_envelope && e.flags == EnvelopeFlags::NON_FINITE);
    // out-of-envelope rows are still computed
    let e = est.estimate(&Telemetry {
        phi_x: -0.1,
        phi_y: 0.0,
        omega_s: 10.0,
        i_x: 0.01,
        i_y: 0.01,
    });
    assert!(e.omega_cx.is_finite() && e.omega_cy.is_finite() && !e.in_envelope);
}

#[test]
fn envelope_sectors_wide_and_full() {
    let lim = |lmin: f64, lmax: f64| {
        EnvelopeCheck::new(EnvelopeLimits {
            tilt_max: 0.1,
            spin_min: 100.0,
            spin_max: 200.0,
            lambda_min: lmin,
            lambda_max: lmax,
        })
        .unwrap()
    };
    let pi = core::f64::consts::PI;
    let full = lim(0.0, 2.0 * pi);
    assert!(full.is_full_disc());
    for k in 0..16 {
        let a = k as f64 * pi / 8.0;
        assert!(full
            .check(0.05 * a.cos(), 0.05 * a.sin(), 150.0)
            .in_envelope());
    }
    // a sector wider than π: [π/4, 3π/2 + π/4]
    let wide = lim(pi / 4.0, 1.75 * pi);
    assert!(!wide.is_full_disc());
    for (a, inside) in [
        (0.0, false),
        (0.3 * pi, true),
        (pi, true),
        (1.7 * pi, true),
        (1.9 * pi, false),
    ] {
        let f = wide.check(0.05 * f64::cos(a), 0.05 * f64::sin(a), 150.0);
        assert_eq!(f.in_envelope(), inside, "λ = {a}");
    }
    // a sector not starting at 0: [π/2, π]
    let q2 = lim(pi / 2.0, pi);
    assert!(q2.check(-0.03, 0.03, 150.0).in_envelope());
    assert!(!q2.check(0.03, 0.03, 150.0).in_envelope());
    assert!(!q2.check(-0.03, -0.03, 150.0).in_envelope());
    // invalid envelopes refused
    for bad in [
        EnvelopeLimits {
            tilt_max: -1.0,
            spin_min: 1.0,
            spin_max: 2.0,
            lambda_min: 0.0,
            lambda_max: 1.0,
        },
        EnvelopeLimits {
            tilt_max: 1.0,
            spin_min: 3.0,
            spin_max: 2.0,
            lambda_min: 0.0,
            lambda_max: 1.0,
        },
        EnvelopeLimits {
            tilt_max: 1.0,
            spin_min: 1.0,
            spin_max: 2.0,
            lambda_min: 1.0,
            lambda_max: 0.5,
        },
        EnvelopeLimits {
            tilt_max: 1.0,
            spin_min: 1.0,
            spin_max: 2.0,
            lambda_min: 0.0,
            lambda_max: 7.0,
        },
        EnvelopeLimits {
            tilt_max: 1.0,
            spin_min: 1.0,
            spin_max: 2.0,
            lambda_min: -0.1,
            lambda_max: 1.0,
        },
        EnvelopeLimits {
            tilt_max: f64::NAN,
            spin_min: 1.0,
            spin_max: 2.0,
            lambda_min: 0.0,
            lambda_max: 1.0,
        },
        EnvelopeLimits {
            tilt_max: 1.0,
            spin_min: 1.0,
            spin_max: f64::INFINITY,
            lambda_min: 0.0,
            lambda_max: 1.0,
        },
    ] {
        assert!(
            matches!(EnvelopeCheck::new(bad), Err(ModelError::Envelope { .. })),
            "{bad:?}"
        );
    }
}

#[test]
fn envelope_check_many_equals_check() {
    let pi = core::f64::consts::PI;
    let tol = gyrowheel_estimator::envelope::ANGLE_TOL;
    let mut rng = Rng(7);
    for (lmin, lmax) in [
        (0.0, pi / 2.0),
        (0.3, 1.1),
        (0.5, 0.5 + 1.2 * pi),
        (0.0, 2.0 * pi),
        (1.0, 1.0),
    ] {
        let env = EnvelopeCheck::new(EnvelopeLimits {
            tilt_max: 0.07,
            spin_min: 133.52,
            spin_max: 180.64,
            lambda_min: lmin,
            lambda_max: lmax,
        })
        .unwrap();
        let mut rows: Vec<[f64; 3]> = vec![];
        for _ in 0..20_000 {
            let a = rng.u(-0.5, 2.0 * pi + 0.5);
            let r = rng.u(0.0, 0.08);
            rows.push([r * a.cos(), r * a.sin(), rng.u(130.0, 185.0)]);
        }
        // on and near the rays, the origin, the limits, non-finite values
        for l in [lmin, lmax] {
            for off in [
                -2.0 * tol,
                -0.5 * tol,
                0.0,
                0.5 * tol,
                2.0 * tol,
                -1e-6,
                1e-6,
            ] {
                let (c, s) = (l.cos(), l.sin());
                for r in [0.0, 1e-10, 0.01, 0.07, 0.07 + 0.5 * tol, 0.071] {
                    rows.push([r * c - off * s, r * s + off * c, 157.08]);
                    rows.push([-r * c - off * s, -r * s + off * c, 157.08]);
                }
            }
        }
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            rows.extend([[v, 0.01, 150.0], [0.01, v, 150.0], [0.01, 0.01, v]]);
        }
        rows.extend([[0.0, 0.0, 133.52], [0.0, 0.0, 180.64], [0.0, 0.0, 200.0]]);
        for ch in rows.chunks(16) {
            let mut x = [[0.0f64; 16]; 3];
            for (i, r) in ch.iter().enumerate() {
                for k in 0..3 {
                    x[k][i] = r[k];
                }
            }
            let many = env.check_many(&x[0], &x[1], &x[2]);
            for i in 0..16 {
                assert_eq!(
                    many[i],
                    env.check(x[0][i], x[1][i], x[2][i]),
                    "λ ∈ [{lmin}, {lmax}], row {:?}",
                    [x[0][i], x[1][i], x[2][i]]
                );
            }
        }
    }
}

/// Every chunk count of the single-estimate path (n_h = 1 … 16: 1 … 8 chunks) against
/// the batch, bit for bit, on every ISA variant.
#[test]
fn batch_equals_single_for_every_chunk_count() {
    let rows = telemetry(64, 5);
    for nh in 1..=16 {
        let est = PaperEstimator::from_model(&synthetic_model(40 + nh as u64, nh)).unwrap();
        for isa in isas() {
            let mut out = vec![RateEstimate::default(); rows.len()];
            est.estimate_slice_isa(isa, &rows, &mut out).unwrap();
            for (t, b) in rows.iter().zip(&out) {
                let s = est.estimate_isa(isa, t);
                assert!(same(&s, b), "n_h={nh} {isa:?} {t:?}: {s:?} vs {b:?}");
                assert!(same(&s, &est.estimate_isa(Isa::Baseline, t)));
            }
        }
    }
}

/// The one envelope rule (docs/robustness.md, "One envelope rule"), on hostile rows,
/// for the paper's estimator with baselines (one estimate, rows, columns, every ISA,
/// the f32 forms) and the coupled one: NaN rates exactly when flagged NON_FINITE or
/// RANGE, NaN inputs always NON_FINITE, inputs beyond ±1e150 RANGE, no finite rate
/// beyond the model's largest spin rate (never 1e299 from a spin of 1e-300).
#[test]
fn hostile_rows_follow_the_one_envelope_rule() {
    let mut m = synthetic_model(5, 10);
    for (k, n) in [&mut m.delta_rex, &mut m.delta_rey, &mut m.k_tx, &mut m.k_ty]
        .into_iter()
        .enumerate()
    {
        let len = if k < 2 { 13 } else { 8 };
        n.baseline = (0..len).map(|j| (j as f64 + 1.0) * 1e-4).collect();
    }
    let est = PaperEstimator::from_model(&m).unwrap();
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    // (row, the flag it must carry when not computed, or IN when it must be computed)
    let base = [0.01, 0.02, 157.08, 1e-3, -2e-3];
    let with = |k: usize, v: f64| {
        let mut r = base;
        r[k] = v;
        r
    };
    let rows: Vec<([f64; 5], EnvelopeFlags)> = vec![
        (base, EnvelopeFlags::IN),
        (with(2, 0.0), EnvelopeFlags::NON_FINITE),
        (with(2, 1e-300), EnvelopeFlags::RANGE),
        (with(2, nan), EnvelopeFlags::NON_FINITE),
        (with(0, inf), EnvelopeFlags::NON_FINITE),
        (with(3, nan), EnvelopeFlags::NON_FINITE),
        (with(4, -inf), EnvelopeFlags::NON_FINITE),
        (with(3, 1e308), EnvelopeFlags::RANGE),
        (with(4, -1e308), EnvelopeFlags::RANGE),
        (with(1, 1e200), EnvelopeFlags::RANGE),
        (with(3, 1e100), EnvelopeFlags::RANGE),
    ];
    let rate_max = est.envelope_check().rate_max();
    assert_eq!(rate_max, PAPER_SPIN.1);
    let tel: Vec<Telemetry> = rows
        .iter()
        .map(|(r, _)| Telemetry {
            phi_x: r[0],
            phi_y: r[1],
            omega_s: r[2],
            i_x: r[3],
            i_y: r[4],
        })
        .collect();
    let check = |e: &RateEstimate, want: EnvelopeFlags, k: usize| {
        let computed = !(e.flags.contains(EnvelopeFlags::NON_FINITE)
            || e.flags.contains(EnvelopeFlags::RANGE));
        if want == EnvelopeFlags::IN {
            assert!(computed && e.omega_cx.is_finite(), "row {k}: {e:?}");
        } else {
            assert!(e.flags.contains(want), "row {k}: {e:?}");
        }
        assert_eq!(e.omega_cx.is_nan(), !computed, "row {k}: {e:?}");
        assert_eq!(e.omega_cy.is_nan(), !computed, "row {k}: {e:?}");
        if computed {
            assert!(e.omega_cx.abs() <= rate_max && e.omega_cy.abs() <= rate_max);
        } else {
            assert!(!e.in_envelope);
        }
    };
    let mut batch = vec![RateEstimate::default(); tel.len()];
    est.estimate_slice(&tel, &mut batch).unwrap();
    let f32s = [FinalStep::F32, FinalStep::F64].map(|f| PaperEstimatorF32::new(&est, f));
    for (k, (t, (_, want))) in tel.iter().zip(&rows).enumerate() {
        let e = est.estimate(t);
        check(&e, *want, k);
        assert_eq!(batch[k].flags, e.flags, "row {k}");
        assert!(batch[k].omega_cx.to_bits() == e.omega_cx.to_bits() || e.omega_cx.is_nan());
        for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|i| i.available())
        {
            let s = est.estimate_isa(isa, t);
            assert_eq!(s.flags, e.flags, "row {k} {isa:?}");
        }
        for f in &f32s {
            let s = f.estimate(t);
            assert_eq!(
                s.flags.contains(EnvelopeFlags::NON_FINITE)
                    || s.flags.contains(EnvelopeFlags::RANGE),
                s.omega_cx.is_nan(),
                "row {k} f32"
            );
        }
    }
}
