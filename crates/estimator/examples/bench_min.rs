//! Min-of-N timings (robust to a busy machine): `cargo run --release --example bench_min`.
use gyrowheel_estimator::compiled::Isa;
use gyrowheel_estimator::synthetic::{synthetic_model, PAPER_TILT_MAX};
use gyrowheel_estimator::{PaperEstimator, RateEstimate, Telemetry};
use std::hint::black_box;
use std::time::Instant;

fn rows(n: usize) -> Vec<Telemetry> {
    let mut s = 0x1234_5678_9abc_def1u64;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let a = PAPER_TILT_MAX * u();
            let l = core::f64::consts::FRAC_PI_2 * u();
            Telemetry {
                phi_x: a * l.cos(),
                phi_y: a * l.sin(),
                omega_s: 133.52 + 47.12 * u(),
                i_x: 0.02 * (u() - 0.5),
                i_y: 0.02 * (u() - 0.5),
            }
        })
        .collect()
}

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

fn main() {
    let est = PaperEstimator::from_model(&synthetic_model(7, 10)).unwrap();
    let input = rows(1024);
    let mut out = vec![RateEstimate::default(); 1024];
    for isa in [Isa::Avx2, Isa::Avx512] {
        let b = min_ns(200, 5, || {
            est.estimate_slice_isa(isa, black_box(&input), &mut out)
                .unwrap()
        }) / 1024.0;
        let mut k = 0;
        let s = min_ns(200, 1000, || {
            k = (k + 1) & 1023;
            black_box(est.estimate_isa(isa, black_box(&input[k])));
        });
        let mut prev = 0.0f64;
        let l = min_ns(200, 1000, || {
            k = (k + 1) & 1023;
            let mut t = input[k];
            t.phi_x += 0.0 * prev;
            prev = est.estimate_isa(isa, &t).omega_cx;
        });
        println!("{isa:?}: batch {b:.1} ns/estimate, single {s:.1} ns (latency {l:.1} ns)");
    }
    let b = min_ns(50, 2, || {
        est.estimate_slice_libm(black_box(&input), &mut out)
            .unwrap()
    }) / 1024.0;
    let mut k = 0;
    let s = min_ns(50, 200, || {
        k = (k + 1) & 1023;
        black_box(est.estimate_libm(black_box(&input[k])));
    });
    println!("libm tanh: batch {b:.1} ns/estimate, single {s:.1} ns");
    let x: Vec<f64> = (0..1024).map(|i| (i as f64 - 512.0) / 100.0).collect();
    let mut y = vec![0.0; 1024];
    let l = min_ns(100, 5, || {
        for (a, o) in black_box(&x).iter().zip(y.iter_mut()) {
            *o = libm::tanh(*a);
        }
    }) / 1024.0;
    println!("libm::tanh alone: {l:.2} ns");
}
