//! Writes a synthetic model file (random weights, the paper's shapes and envelope)
//! for trying `cargo xtask estimate`:
//! `cargo run -p gyrowheel-estimator --example synthetic_model -- OUT.ron [SEED]`.
use gyrowheel_estimator::synthetic::synthetic_model;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(out) = args.next() else {
        eprintln!("usage: synthetic_model OUT.ron [SEED]");
        std::process::exit(2);
    };
    let seed = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let m = synthetic_model(seed, 10);
    let text =
        ron::ser::to_string_pretty(&m, ron::ser::PrettyConfig::default()).expect("serializes");
    if let Err(e) = std::fs::write(&out, text) {
        eprintln!("{out}: {e}");
        std::process::exit(1);
    }
}
