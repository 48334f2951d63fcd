//! ulp error of the crate's tanh (fused and unfused arithmetic) against `libm::tanh`:
//! `cargo run --release -p gyrowheel-estimator --example tanh_accuracy`.
use gyrowheel_estimator::tanh::{tanh_with, ulp_distance};

fn main() {
    for fused in [true, false] {
        let mut hist = [0u64; 6];
        let mut worst = (0u64, 0.0);
        let n = 4_000_000;
        let mut rec = |x: f64| {
            let d = ulp_distance(tanh_with(fused, x), libm::tanh(x));
            hist[(d as usize).min(5)] += 1;
            if d > worst.0 {
                worst = (d, x);
            }
        };
        for i in 0..=n {
            rec(-25.0 + 50.0 * i as f64 / n as f64);
        }
        let mut x = 1e-300f64;
        while x < 1e300 {
            rec(x);
            rec(-x);
            x *= 1.0001;
        }
        let total: u64 = hist.iter().sum();
        let pct: Vec<String> = hist
            .iter()
            .map(|&h| format!("{:.4}%", 100.0 * h as f64 / total as f64))
            .collect();
        println!(
            "fused={fused}: {total} points, ulp 0..=4,>4: {pct:?}, worst {} ulp at x = {:e}",
            worst.0, worst.1
        );
    }
}
