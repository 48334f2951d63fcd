//! The model the pipeline ships (physics baseline under the networks,
//! `benches/data/model.ron`): the compiled estimator against a plain transcription
//! of the evaluation order of the first compiled form (one lane per neuron, partial
//! sums, baseline added after the un-mapping), on many random inputs; batch against
//! single bit for bit on every ISA variant.
use gyrowheel_estimator::baseline::{self, BaselineKind, N_BASE};
use gyrowheel_estimator::compiled::Isa;
use gyrowheel_estimator::model::{Network, PaperModel};
use gyrowheel_estimator::tanh::{madd, tanh, ulp_distance, FUSED};
use gyrowheel_estimator::*;

const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/data/model.ron");

/// Eq. (23) as compiled the first time: `x̄ = g (x − c)` with `g = 1/h`,
/// `h = (max − min)/2`, `c = min + h`, the gain folded into the weight.
fn map_params(r: &model::MinMax) -> (f64, f64, f64) {
    if r.xmax == r.xmin {
        (1.0, 1.0, r.xmin + 1.0)
    } else {
        let h = 0.5 * (r.xmax - r.xmin);
        (1.0 / h, h, r.xmin + h)
    }
}

/// One network in the first compiled form's order: pre-activation
/// `((b + w₀(φx − c₀)) + w₁(φy − c₁)) + w₂(ωs − c₂)`, `p_j = v_j tanh(n_j)`, partial sums
/// `s_{j mod 4}` in increasing j, `ȳ = b₂ + ((s₀ + s₁) + (s₂ + s₃))`, `y = h ȳ + c`, then
/// `+ baseline` (features summed in order).
fn legacy_net(n: &Network, slot: usize, x: [f64; 3]) -> f64 {
    let maps: Vec<(f64, f64, f64)> = n.input_map.iter().map(map_params).collect();
    let mut s = [0.0f64; 4];
    for j in 0..n.n_hidden {
        let mut pre = n.b1[j];
        for i in 0..3 {
            let (g, _, c) = maps[i];
            pre = madd(FUSED, n.w1[j * 3 + i] * g, x[i] - c, pre);
        }
        s[j % 4] += n.w2[j] * tanh(pre);
    }
    let ybar = n.b2 + ((s[0] + s[1]) + (s[2] + s[3]));
    let (_, h, c) = map_params(&n.target_map);
    let y = h * ybar + c;
    if n.baseline.is_empty() {
        return y;
    }
    let mut coef = [0.0; N_BASE];
    coef[..n.baseline.len()].copy_from_slice(&n.baseline);
    y + baseline::eval(BaselineKind::of_slot(slot), &coef, x)
}

fn legacy(m: &PaperModel, t: &Telemetry) -> (f64, f64, [f64; 4]) {
    let x = [t.phi_x, t.phi_y, t.omega_s];
    let c: [f64; 4] = [
        legacy_net(&m.delta_rex, 0, x),
        legacy_net(&m.delta_rey, 1, x),
        legacy_net(&m.k_tx, 2, x),
        legacy_net(&m.k_ty, 3, x),
    ];
    (-(c[3] * t.i_y) - c[0], c[2] * t.i_x - c[1], c)
}

struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Rows over the envelope (tilt up to 4°, λ in [0, π/2], the spin range) and a little
/// beyond, with currents giving rates within ±0.05 rad/s.
fn rows(m: &PaperModel, n: usize, seed: u64) -> Vec<Telemetry> {
    let e = m.envelope;
    let mut r = Rng(seed | 1);
    (0..n)
        .map(|_| {
            let a = 1.05 * e.tilt_max * r.f().sqrt();
            let l = e.lambda_min + (e.lambda_max - e.lambda_min) * (1.1 * r.f() - 0.05);
            let s = e.spin_min - 2.0 + (e.spin_max - e.spin_min + 4.0) * r.f();
            // k ≈ 20 (rad/s)/A on this unit: currents up to ±0.005 A span ±0.1 rad/s
            Telemetry {
                phi_x: a * l.cos(),
                phi_y: a * l.sin(),
                omega_s: s,
                i_x: 0.01 * (r.f() - 0.5),
                i_y: 0.01 * (r.f() - 0.5),
            }
        })
        .collect()
}

fn same(a: &RateEstimate, b: &RateEstimate) -> bool {
    a.omega_cx.to_bits() == b.omega_cx.to_bits()
        && a.omega_cy.to_bits() == b.omega_cy.to_bits()
        && a.flags == b.flags
}

/// How far the compiled estimator is from the first compiled form's order, in ulp of
/// the rate and in rad/s, over 200 000 random rows. The reorganised layout performs
/// the same operations in the same order, so the bits must be identical
/// (docs/estimator.md, "The compiled layout").
#[test]
fn shipped_model_matches_the_first_compiled_order() {
    let loaded = load_estimator(MODEL).unwrap();
    let (m, est) = (&loaded.model, &loaded.estimator);
    assert!(m.k_tx.baseline.len() == 8 && m.delta_rex.baseline.len() == 13);
    let mut max_ulp = 0u64;
    let mut max_abs = 0.0f64;
    let mut max_rel_coef = 0.0f64;
    let mut n_same = 0usize;
    let rows = rows(m, 200_000, 7);
    for t in &rows {
        let (wx, wy, c) = legacy(m, t);
        let e = est.estimate(t);
        let got = est.coefficients([t.phi_x, t.phi_y, t.omega_s]);
        for (g, w) in [got.delta_rex, got.delta_rey, got.k_tx, got.k_ty]
            .iter()
            .zip(c)
        {
            max_rel_coef = max_rel_coef.max((g - w).abs() / w.abs());
        }
        let d = ulp_distance(e.omega_cx, wx).max(ulp_distance(e.omega_cy, wy));
        if d == 0 {
            n_same += 1;
        }
        max_ulp = max_ulp.max(d);
        max_abs = max_abs
            .max((e.omega_cx - wx).abs())
            .max((e.omega_cy - wy).abs());
    }
    eprintln!(
        "shipped model vs first compiled order: {:.2} % identical, max {max_ulp} ulp, \
         max {max_abs:.2e} rad/s, coefficients max relative {max_rel_coef:.2e}",
        100.0 * n_same as f64 / rows.len() as f64
    );
    assert_eq!(max_ulp, 0, "{max_abs:e} rad/s");
    assert_eq!(max_rel_coef, 0.0);
}

#[test]
fn shipped_model_batch_equals_single_bit_for_bit() {
    let loaded = load_estimator(MODEL).unwrap();
    let (m, est) = (&loaded.model, &loaded.estimator);
    let mut rows = rows(m, 1003, 11);
    rows[5].omega_s = f64::NAN;
    let single: Vec<RateEstimate> = rows
        .iter()
        .map(|t| est.estimate_isa(Isa::Baseline, t))
        .collect();
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
        if !isa.available() {
            continue;
        }
        let mut out = vec![RateEstimate::default(); rows.len()];
        est.estimate_slice_isa(isa, &rows, &mut out).unwrap();
        for (k, (o, s)) in out.iter().zip(&single).enumerate() {
            let e = est.estimate_isa(isa, &rows[k]);
            if k == 5 {
                assert!(o.omega_cx.is_nan() && e.omega_cx.is_nan());
                continue;
            }
            assert!(same(o, s), "{isa:?} batch row {k}: {o:?} vs {s:?}");
            assert!(same(&e, s), "{isa:?} single row {k}: {e:?} vs {s:?}");
        }
    }
}
