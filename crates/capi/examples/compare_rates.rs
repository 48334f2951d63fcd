//! Compares the rates of two estimate CSVs bit for bit: the C example's output and
//! `cargo xtask estimate`'s (columns `omega_cx`, `omega_cy`, `in_envelope`, found by
//! name; NaN equals NaN). Exit status 1 at the first difference.
//!
//! ```text
//! cargo run -p gyrowheel-capi --example compare_rates -- A.csv B.csv
//! ```
use gyrowheel_io::Table;

fn values(t: &Table, col: &str) -> Result<Vec<String>, String> {
    t.str_column(col)
        .map(|v| v.iter().map(|s| s.to_string()).collect())
        .map_err(|e| e.to_string())
}

fn run() -> Result<String, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [a, b] = args.as_slice() else {
        return Err("usage: compare_rates A.csv B.csv".into());
    };
    let ta = Table::read(a).map_err(|e| e.to_string())?;
    let tb = Table::read(b).map_err(|e| e.to_string())?;
    if ta.len() != tb.len() {
        return Err(format!("{a} has {} rows, {b} has {}", ta.len(), tb.len()));
    }
    let mut nan = 0;
    for col in ["omega_cx", "omega_cy"] {
        let (va, vb) = (values(&ta, col)?, values(&tb, col)?);
        for (r, (x, y)) in va.iter().zip(&vb).enumerate() {
            let parse = |s: &str, f: &str| {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("{f}: line {}, `{col}`: `{s}` is not a number", r + 2))
            };
            let (fx, fy) = (parse(x, a)?, parse(y, b)?);
            let same = fx.to_bits() == fy.to_bits() || (fx.is_nan() && fy.is_nan());
            if !same {
                return Err(format!(
                    "line {}, `{col}`: {a} has {fx:e} ({:#018x}), {b} has {fy:e} ({:#018x})",
                    r + 2,
                    fx.to_bits(),
                    fy.to_bits()
                ));
            }
            nan += usize::from(fx.is_nan());
        }
    }
    let (ea, eb) = (values(&ta, "in_envelope")?, values(&tb, "in_envelope")?);
    if let Some(r) = ea.iter().zip(&eb).position(|(x, y)| x != y) {
        return Err(format!(
            "line {}, `in_envelope`: {a} has {}, {b} has {}",
            r + 2,
            ea[r],
            eb[r]
        ));
    }
    let outside = ea.iter().filter(|s| *s == "false").count();
    Ok(format!(
        "compare_rates: {} rows identical bit for bit ({outside} outside the envelope, {nan} NaN values)",
        ta.len()
    ))
}

fn main() {
    match run() {
        Ok(msg) => println!("{msg}"),
        Err(e) => {
            eprintln!("compare_rates: {e}");
            std::process::exit(1);
        }
    }
}
