//! The quotient of the crate's tanh (`u/(u + 1)`) against division-free forms built
//! from IEEE operations only: `d = u + 1` split by integer bit operations into a
//! mantissa `m ∈ [1, 2)` and the exact scale `2^−E`, a minimax polynomial guess of
//! `1/m`, Newton–Raphson steps with FMA, then Markstein's correction of the quotient
//! (`q0 = u'·y`, `r = fma(−q0, m, u')`, `q = fma(r, y, q0)` with `u' = u·2^−E`, exact).
//! Prints how many points give other bits than the division (dense sweep of [−25, 25],
//! log-spaced magnitudes, random arguments) and the throughput and latency of each
//! form on 1024 arguments (AVX-512 where the CPU has it, otherwise the build's ISA),
//! beside a multiplication in place of the quotient (wrong values, the cost of the rest):
//! `cargo run --release -p gyrowheel-estimator --example tanh_division_free [-- REPS]`.
use gyrowheel_estimator::tanh::tanh_with_quotient;
use std::hint::black_box;
use std::time::Instant;

/// Minimax relative approximations of 1/m on [1, 2] (Remez), lowest degree first:
/// relative error 1.7e−3 (degree 3) and 5.1e−5 (degree 5).
const P3: [f64; 4] = [
    2.8284228769515343,
    -2.939341421145702,
    1.3310225303301246,
    -0.22183708838835337,
];
const P5: [f64; 6] = [
    4.242640680996367,
    -7.4090097424688235,
    6.817611343965042,
    -3.487169020556294,
    0.940360185291786,
    -0.10448446503247853,
];

#[derive(Clone, Copy, Debug)]
enum Form {
    /// `u / d`: the crate's tanh
    Div,
    /// degree 3 (Horner), one cubic and one quadratic Newton step
    P3Horner,
    /// degree 3 (Estrin), the same steps
    P3Estrin,
    /// degree 5 (Horner), two quadratic steps
    P5Horner,
    /// degree 5 (Estrin), two quadratic steps
    P5Estrin,
    /// `u · d`: wrong values, timed only, to show what the division costs
    MulNotTanh,
}

const FORMS: [Form; 6] = [
    Form::Div,
    Form::P3Horner,
    Form::P3Estrin,
    Form::P5Horner,
    Form::P5Estrin,
    Form::MulNotTanh,
];

#[inline(always)]
fn fma(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}

#[inline(always)]
fn quotient(form: Form, u: f64, d: f64) -> f64 {
    match form {
        Form::Div => return u / d,
        Form::MulNotTanh => return u * d,
        _ => {}
    }
    let db = d.to_bits();
    let m = f64::from_bits((db & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let s = f64::from_bits((2046u64 << 52).wrapping_sub(db & 0x7ff0_0000_0000_0000));
    let us = u * s; // u / 2^E, exact (d ≥ 2 implies u ≥ 1)
    let y = match form {
        Form::P3Horner | Form::P3Estrin => {
            let y0 = if let Form::P3Horner = form {
                fma(fma(fma(P3[3], m, P3[2]), m, P3[1]), m, P3[0])
            } else {
                fma(fma(P3[3], m, P3[2]), m * m, fma(P3[1], m, P3[0]))
            };
            let t = fma(-m, y0, 1.0);
            let y1 = fma(y0, fma(t, t, t), y0);
            let t = fma(-m, y1, 1.0);
            fma(y1, t, y1)
        }
        _ => {
            let y0 = if let Form::P5Horner = form {
                let p = fma(fma(fma(P5[5], m, P5[4]), m, P5[3]), m, P5[2]);
                fma(fma(p, m, P5[1]), m, P5[0])
            } else {
                let m2 = m * m;
                let hi = fma(fma(P5[5], m, P5[4]), m2, fma(P5[3], m, P5[2]));
                fma(hi, m2, fma(P5[1], m, P5[0]))
            };
            let t = fma(-m, y0, 1.0);
            let y1 = fma(y0, t, y0);
            let t = fma(-m, y1, 1.0);
            fma(y1, t, y1)
        }
    };
    let q0 = us * y;
    let r = fma(-q0, m, us);
    fma(r, y, q0)
}

#[inline(always)]
fn tanh_form(form: Form, x: f64) -> f64 {
    tanh_with_quotient(true, x, |u, d| quotient(form, u, d))
}

/// The timed loops, one compiled copy per form (`F` indexes [`FORMS`]).
#[inline(always)]
fn run<const F: usize>(x: &[f64; 1024], y: &mut [f64; 1024], latency: bool) {
    let form = FORMS[F];
    if latency {
        let mut acc = 0.0;
        for &v in x {
            acc = tanh_form(form, v + acc * 1e-300);
        }
        y[0] = acc;
    } else {
        for (o, &v) in y.iter_mut().zip(x) {
            *o = tanh_form(form, v);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn run_avx512<const F: usize>(x: &[f64; 1024], y: &mut [f64; 1024], latency: bool) {
    run::<F>(x, y, latency)
}

fn timed_form<const F: usize>(x: &[f64; 1024], y: &mut [f64; 1024], latency: bool) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features.
        return unsafe { run_avx512::<F>(x, y, latency) };
    }
    run::<F>(x, y, latency)
}

fn timed(form: usize, x: &[f64; 1024], y: &mut [f64; 1024], latency: bool) {
    match form {
        0 => timed_form::<0>(x, y, latency),
        1 => timed_form::<1>(x, y, latency),
        2 => timed_form::<2>(x, y, latency),
        3 => timed_form::<3>(x, y, latency),
        4 => timed_form::<4>(x, y, latency),
        _ => timed_form::<5>(x, y, latency),
    }
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let mut xs: Vec<f64> = (0..=4_000_000)
        .map(|i| -25.0 + 50.0 * i as f64 / 4e6)
        .collect();
    let mut v = 1e-300f64;
    while v < 1e300 {
        xs.extend([v, -v]);
        v *= 1.0001;
    }
    let mut state = 0x2545_f491_4f6c_dd1du64;
    xs.extend((0..10_000_000).map(|_| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        20.0 * (state >> 11) as f64 / (1u64 << 53) as f64
    }));
    println!(
        "{} points (dense sweep, log sweep, 1e7 random in [0, 20])",
        xs.len()
    );
    for form in &FORMS[..5] {
        let form = *form;
        let differ = xs
            .iter()
            .filter(|&&x| tanh_form(form, x).to_bits() != tanh_form(Form::Div, x).to_bits())
            .count();
        println!("  {form:?}: {differ} points differ from the division");
    }
    let x: [f64; 1024] = core::array::from_fn(|i| (i as f64 - 512.0) / 100.0);
    let mut y = [0.0; 1024];
    for round in 0..2 {
        for (f, form) in FORMS.into_iter().enumerate() {
            let mut t = [f64::INFINITY; 2];
            for (k, lat) in [false, true].into_iter().enumerate() {
                for _ in 0..reps {
                    let s = Instant::now();
                    timed(f, black_box(&x), &mut y, lat);
                    black_box(&y);
                    t[k] = t[k].min(s.elapsed().as_nanos() as f64 / 1024.0);
                }
            }
            println!(
                "  round {round} {form:?}: {:.2} ns/tanh throughput, {:.2} ns latency",
                t[0], t[1]
            );
        }
    }
}
