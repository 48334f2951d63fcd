//! The f32 forms against f64 over the operating range (exact steady-state currents),
//! and the f32 tanh against libm's f64 tanh.
use gyrowheel_estimator::{load_estimator, tanh_f32, FinalStep};

mod common_f32;
use common_f32::*;

/// f32 ulps between an f32 result and the correctly rounded f32 of an f64 value.
fn ulps32(a: f32, b: f64) -> u32 {
    let b = b as f32;
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i32::MIN - i
        } else {
            i
        }
    };
    key(a).abs_diff(key(b))
}

#[test]
fn tanh_f32_within_2_ulp() {
    let mut worst = (0u32, 0.0f32);
    let n = 400_000;
    for k in 0..=n {
        let x = -12.0 + 24.0 * k as f32 / n as f32;
        let d = ulps32(tanh_f32(x), libm::tanh(x as f64));
        if d > worst.0 {
            worst = (d, x);
        }
    }
    let mut x = 1e-30f32;
    while x < 1e30 {
        for s in [x, -x] {
            let d = ulps32(tanh_f32(s), libm::tanh(s as f64));
            if d > worst.0 {
                worst = (d, s);
            }
        }
        x *= 1.01;
    }
    eprintln!("tanh_f32: max {} ulp at x = {:e}", worst.0, worst.1);
    assert!(worst.0 <= 2, "{worst:?}");
    assert!(tanh_f32(f32::NAN).is_nan());
    assert_eq!(tanh_f32(f32::INFINITY), 1.0);
    assert_eq!(tanh_f32(-0.0).to_bits(), (-0.0f32).to_bits());
}

/// The bounds are requirements, not fits: the f64-final form must stay within 1e-9
/// rad/s of f64 (1/1000 of the 1e-6 rad/s accuracy), plain f32 within 1e-7 (1/10).
#[test]
fn f32_forms_against_f64_over_the_operating_range() {
    let est = load_estimator(MODEL).unwrap().estimator;
    for mode in [Mode::Single, Mode::Both] {
        let cs = cases(&est, 400, mode, 99);
        let s32 = compare(&est, FinalStep::F32, &cs);
        let s64 = compare(&est, FinalStep::F64, &cs);
        eprintln!("{mode:?}: f32 {s32:?}\n{mode:?}: f32 + f64 final {s64:?}");
        assert!(s32.max_vs_f64 <= 1e-7, "{mode:?} {s32:?}");
        assert!(s64.max_vs_f64 <= 1e-9, "{mode:?} {s64:?}");
        assert!(s64.max_vs_f64 < s32.max_vs_f64);
    }
}
