//! Min-of-N cost of the C boundary: one estimate and a batch of 1024 through
//! `gw_paper_estimate` / `gw_paper_estimate_columns` against the Rust estimator called
//! directly, same model (synthetic, the paper's sizes), same telemetry, same run:
//! `cargo run --release -p gyrowheel-capi --example bench_ffi`.
use gyrowheel_capi::*;
use gyrowheel_estimator::synthetic::synthetic_model;
use gyrowheel_estimator::{
    EnvelopeFlags, PaperEstimator, RateColumns, Telemetry, TelemetryColumns,
};
use std::hint::black_box;
use std::time::Instant;

/// Minimum over `runs` of the time per item of `reps` calls of `f` (each `items` items).
fn min_ns(runs: usize, reps: usize, items: usize, mut f: impl FnMut()) -> f64 {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                f();
            }
            t.elapsed().as_secs_f64() * 1e9 / (reps * items) as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let m = synthetic_model(7, 10);
    let rust = PaperEstimator::from_model(&m).unwrap();
    let dir = std::env::temp_dir().join(format!("capi-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.ron");
    std::fs::write(
        &path,
        ron::ser::to_string_pretty(&m, Default::default()).unwrap(),
    )
    .unwrap();
    let c_path = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    let obj = Box::new(std::mem::MaybeUninit::<GwPaperEstimator>::zeroed());
    let obj = Box::into_raw(obj).cast::<GwPaperEstimator>();
    assert_eq!(
        unsafe { gw_paper_load(obj, c_path.as_ptr(), std::ptr::null_mut(), 0) },
        GW_OK
    );
    let _ = std::fs::remove_dir_all(&dir);

    let n = 1024;
    let mut s = 1u64;
    let mut u = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let tel: Vec<GwTelemetry> = (0..n)
        .map(|_| GwTelemetry {
            phi_x: 0.05 * u(),
            phi_y: 0.05 * u(),
            omega_s: 133.52 + 47.0 * u(),
            i_x: 2e-3 * (u() - 0.5),
            i_y: 2e-3 * (u() - 0.5),
        })
        .collect();
    let rt: Vec<Telemetry> = tel
        .iter()
        .map(|t| Telemetry {
            phi_x: t.phi_x,
            phi_y: t.phi_y,
            omega_s: t.omega_s,
            i_x: t.i_x,
            i_y: t.i_y,
        })
        .collect();
    let col = |f: fn(&GwTelemetry) -> f64| tel.iter().map(f).collect::<Vec<f64>>();
    let c = [
        col(|t| t.phi_x),
        col(|t| t.phi_y),
        col(|t| t.omega_s),
        col(|t| t.i_x),
        col(|t| t.i_y),
    ];
    let (mut cx, mut cy, mut fl) = (vec![0.0; n], vec![0.0; n], vec![0u8; n]);
    let mut ef = vec![EnvelopeFlags::IN; n];

    let (runs, reps) = (15, 20);
    let mut k = 0;
    let single_rust = min_ns(runs, reps * n, 1, || {
        k = (k + 1) % n;
        black_box(rust.estimate(black_box(&rt[k])));
    });
    let mut r = GwRate::default();
    let single_c = min_ns(runs, reps * n, 1, || {
        k = (k + 1) % n;
        unsafe { gw_paper_estimate(obj, black_box(&tel[k]), &mut r) };
        black_box(&r);
    });
    let batch_rust = min_ns(runs, reps, n, || {
        rust.estimate_columns(
            TelemetryColumns {
                phi_x: &c[0],
                phi_y: &c[1],
                omega_s: &c[2],
                i_x: &c[3],
                i_y: &c[4],
            },
            RateColumns {
                omega_cx: &mut cx,
                omega_cy: &mut cy,
                flags: &mut ef,
            },
        )
        .unwrap();
        black_box(&cx);
    });
    let input = GwColumnsIn {
        phi_x: c[0].as_ptr(),
        phi_y: c[1].as_ptr(),
        omega_s: c[2].as_ptr(),
        i_x: c[3].as_ptr(),
        i_y: c[4].as_ptr(),
    };
    let out = GwColumnsOut {
        omega_cx: cx.as_mut_ptr(),
        omega_cy: cy.as_mut_ptr(),
        flags: fl.as_mut_ptr(),
    };
    let batch_c = min_ns(runs, reps, n, || {
        unsafe { gw_paper_estimate_columns(obj, &input, &out, n) };
        black_box(&cx);
    });
    println!("min of {runs} runs, ns per estimate (n_h = 10):");
    println!(
        "  one estimate: Rust {single_rust:.1}, C interface {single_c:.1} (ratio {:.2})",
        single_c / single_rust
    );
    println!(
        "  batch of {n}, columns: Rust {batch_rust:.1}, C interface {batch_c:.1} (ratio {:.2})",
        batch_c / batch_rust
    );
    drop(unsafe { Box::from_raw(obj.cast::<std::mem::MaybeUninit<GwPaperEstimator>>()) });
}
