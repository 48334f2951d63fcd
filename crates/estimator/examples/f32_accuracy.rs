//! Accuracy of the f32 forms against f64 over the operating range, on the shipped
//! model (`benches/data/model.ron`), with the exact steady-state currents of the
//! design unit: `cargo run --release -p gyrowheel-estimator --example f32_accuracy [-- N]`.
use gyrowheel_estimator::{load_estimator, FinalStep};

#[path = "../tests/common_f32/mod.rs"]
mod common_f32;
use common_f32::*;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5000);
    let est = load_estimator(MODEL).expect("fixture").estimator;
    println!("| rates | last step | max |f32 − f64| | RMS | max error f64 | max error f32 | within 1e-6: f64 | f32 |");
    println!("|---|---|---|---|---|---|---|---|");
    for mode in [Mode::Single, Mode::Both] {
        let cs = cases(&est, n, mode, 2027);
        for step in [FinalStep::F32, FinalStep::F64] {
            let s = compare(&est, step, &cs);
            println!(
                "| {mode:?} | {step:?} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.1} % | {:.1} % |",
                s.max_vs_f64,
                s.rms_vs_f64,
                s.max_err_f64,
                s.max_err_f32,
                100.0 * s.within_f64,
                100.0 * s.within_f32
            );
        }
    }
}
