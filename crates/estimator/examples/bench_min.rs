//! Min-of-N timings (robust to a busy machine) on the shipped models
//! (`benches/data/`, physics baseline included):
//! `cargo run --release -p gyrowheel-estimator --example bench_min [-- REPS]`.
//! Every line is beside an in-run baseline: the same compiled networks with
//! `libm::tanh`, and glibc-free `libm::tanh` alone.
use gyrowheel_estimator::compiled::Isa;
use gyrowheel_estimator::{FinalStep, PaperEstimatorF32, RateEstimate, RateEstimator, Telemetry};
use std::hint::black_box;
use std::time::Instant;

#[path = "../benches/common/mod.rs"]
mod common;

fn min_ns(reps: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = Instant::now();
        for _ in 0..inner {
            f();
        }
        best = best.min(t.elapsed().as_nanos() as f64 / inner as f64);
    }
    best
}

/// (throughput, latency) of one estimate, min of `reps`.
fn single(reps: usize, input: &[Telemetry], f: impl Fn(&Telemetry) -> RateEstimate) -> (f64, f64) {
    let mut k = 0;
    let s = min_ns(reps, 1000, || {
        k = (k + 1) & 1023;
        black_box(f(black_box(&input[k])));
    });
    let mut prev = 0.0f64;
    let l = min_ns(reps, 1000, || {
        k = (k + 1) & 1023;
        let mut t = input[k];
        t.phi_x += 0.0 * prev;
        prev = f(&t).omega_cx;
    });
    (s, l)
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let est = common::paper();
    let input = common::paper_rows(&est, 1024);
    let mut out = vec![RateEstimate::default(); 1024];
    println!("paper-eq28 model (benches/data/model.ron, baseline included), min of {reps}:");
    for isa in [Isa::Avx2, Isa::Avx512] {
        if !isa.available() {
            continue;
        }
        let b = min_ns(reps, 5, || {
            est.estimate_slice_isa(isa, black_box(&input), &mut out)
                .unwrap()
        }) / 1024.0;
        let (s, l) = single(reps, &input, |t| est.estimate_isa(isa, t));
        println!("  {isa:?}: batch {b:.1} ns/estimate, single {s:.1} ns, latency {l:.1} ns");
    }
    let bl = min_ns(reps / 4 + 1, 2, || {
        est.estimate_slice_libm(black_box(&input), &mut out)
            .unwrap()
    }) / 1024.0;
    let (sl, ll) = single(reps / 4 + 1, &input, |t| est.estimate_libm(t));
    println!("  libm tanh: batch {bl:.1} ns/estimate, single {sl:.1} ns, latency {ll:.1} ns");

    // the f32 form (both last steps), compiled here for AVX-512 (the core has no run-time
    // dispatch for it: a flight build uses its target's features)
    #[target_feature(enable = "avx512f,fma")]
    fn f32_avx512(e: &PaperEstimatorF32, t: &Telemetry) -> RateEstimate {
        e.estimate(t)
    }
    if Isa::Avx512.available() {
        for step in [FinalStep::F32, FinalStep::F64] {
            let e32 = PaperEstimatorF32::new(&est, step);
            // SAFETY: the features are present.
            let (s, l) = single(reps, &input, |t| unsafe { f32_avx512(&e32, t) });
            println!(
                "  f32 networks, {step:?} last step, AVX-512: single {s:.1} ns, latency {l:.1} ns"
            );
        }
    }

    let cst = common::coupled();
    let cin = common::coupled_rows(&cst, 1024);
    let cb = min_ns(reps / 4 + 1, 2, || {
        cst.estimate_slice(black_box(&cin), &mut out).unwrap()
    }) / 1024.0;
    let (cs, cl) = single(reps / 4 + 1, &cin, |t| cst.estimate(t));
    println!(
        "coupled-second-order model (benches/data/coupled.ron): batch {cb:.1} ns/estimate, single {cs:.1} ns, latency {cl:.1} ns"
    );
    let mut k = 0;
    let cc = min_ns(reps / 4 + 1, 1000, || {
        k = (k + 1) & 1023;
        let t = black_box(&cin[k]);
        black_box(cst.coefficients(t.phi_x, t.phi_y, t.omega_s));
    });
    let cm: Vec<_> = cin
        .iter()
        .map(|t| cst.coefficients(t.phi_x, t.phi_y, t.omega_s))
        .collect();
    let ci = min_ns(reps / 4 + 1, 1000, || {
        k = (k + 1) & 1023;
        black_box(black_box(&cm[k]).invert([cin[k].i_x, cin[k].i_y]));
    });
    let ce = min_ns(reps / 4 + 1, 1000, || {
        k = (k + 1) & 1023;
        let t = black_box(&cin[k]);
        black_box(cst.envelope().check(t.phi_x, t.phi_y, t.omega_s));
    });
    println!(
        "  its parts, single: the 12 surfaces {cc:.1} ns, the inversion {ci:.1} ns (baseline build, software fma), the envelope test {ce:.1} ns"
    );
    let c32 = Box::new(gyrowheel_estimator::coupled::CoupledEstimatorF32::new(&cst));
    let cb32 = min_ns(reps / 4 + 1, 2, || {
        for (t, o) in black_box(&cin).iter().zip(out.iter_mut()) {
            *o = c32.estimate(t);
        }
    }) / 1024.0;
    let (cs32, cl32) = single(reps / 4 + 1, &cin, |t| c32.estimate(t));
    println!(
        "  f32 surfaces: batch {cb32:.1} ns/estimate, single {cs32:.1} ns, latency {cl32:.1} ns"
    );

    let x: Vec<f64> = (0..1024).map(|i| (i as f64 - 512.0) / 100.0).collect();
    let mut y = vec![0.0; 1024];
    let l = min_ns(reps / 2 + 1, 5, || {
        for (a, o) in black_box(&x).iter().zip(y.iter_mut()) {
            *o = libm::tanh(*a);
        }
    }) / 1024.0;
    println!("libm::tanh alone: {l:.2} ns/call");
}
