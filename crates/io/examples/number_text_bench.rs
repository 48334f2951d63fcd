//! The number texts of the streaming commands timed beside the standard library's in
//! the same run (minimum over runs, ns per number): `push_f64` against
//! `write!("{:?}")` (the same text), and `parse_finite` (which is `str::parse::<f64>`
//! and the range checks) beside `str::parse` itself, on the numbers of a CSV
//! file (every cell of its data rows that parses) or, without one, on shortest texts of
//! random values of the telemetry's sizes.
//!
//! `cargo run --release -p gyrowheel-io --example number_text_bench [-- FILE.csv]`
use std::hint::black_box;
use std::io::Write as _;
use std::time::Instant;

fn min_ns(runs: usize, n: usize, mut f: impl FnMut()) -> f64 {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let texts: Vec<String> = match std::env::args().nth(1) {
        Some(path) => {
            let text = std::fs::read_to_string(&path).expect("read the file");
            text.lines()
                .skip(1)
                .take(200_000)
                .flat_map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
                .filter(|t| t.parse::<f64>().is_ok())
                .collect()
        }
        None => {
            let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
            (0..500_000)
                .map(|k| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    let u = (x >> 11) as f64 / (1u64 << 53) as f64;
                    let v = [0.07 * u, 133.0 + 50.0 * u, 4e-3 * u - 2e-3][k % 3];
                    format!("{v:?}")
                })
                .collect()
        }
    };
    let values: Vec<f64> = texts.iter().map(|t| t.parse().unwrap()).collect();
    for (t, v) in texts.iter().zip(&values) {
        assert_eq!(
            gyrowheel_io::parse_finite(t).map(f64::to_bits),
            Ok(v.to_bits())
        );
    }
    let n = texts.len();
    let runs = 15;
    let std_parse = min_ns(runs, n, || {
        for t in &texts {
            black_box(black_box(t.as_str()).parse::<f64>().ok());
        }
    });
    let ours_parse = min_ns(runs, n, || {
        for t in &texts {
            black_box(gyrowheel_io::parse_finite(black_box(t.as_str())).ok());
        }
    });
    let mut buf = Vec::with_capacity(n * 24);
    let std_fmt = min_ns(runs, n, || {
        buf.clear();
        for &v in &values {
            let _ = write!(buf, "{:?}", black_box(v));
        }
        black_box(&buf);
    });
    let ours_fmt = min_ns(runs, n, || {
        buf.clear();
        for &v in &values {
            gyrowheel_io::stream::push_f64(&mut buf, black_box(v));
        }
        black_box(&buf);
    });
    println!("{n} numbers, minimum of {runs} runs, ns per number:");
    println!(
        "  parse: str::parse {std_parse:.1}, parse_finite {ours_parse:.1} (checks: {:.2}x)",
        ours_parse / std_parse
    );
    println!(
        "  text:  {{:?}} {std_fmt:.1}, push_f64 {ours_fmt:.1} ({:.2}x)",
        std_fmt / ours_fmt
    );
}
