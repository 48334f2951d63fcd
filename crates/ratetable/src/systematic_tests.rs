//! Tests of the systematic-error corrections (`crate::systematic`) end to end on the
//! lab-error model: the campaign with the error, the estimate, the correction, against
//! the clean campaign.
use crate::lab::*;
use crate::raw::*;
use crate::systematic::*;
use crate::*;
use gyrowheel_dynamics::Unit;
use std::path::Path;

/// Zero-tilt and tilted conditions (both signs of each tilt component) over the spin range.
fn grid() -> Grid {
    let mut p = Vec::new();
    for &w in &[133.52, 157.08, 180.64] {
        for (x, y) in [(0.0, 0.0), (0.04, 0.03), (-0.05, 0.02), (0.01, -0.06)] {
            p.push(GridPoint {
                phi_x: x,
                phi_y: y,
                omega_s: w,
            });
        }
    }
    Grid::Points(p)
}

fn run(lab: LabErrors) -> CampaignResult {
    let s = CampaignSettings {
        lab,
        ..CampaignSettings::default()
    };
    run_campaign(&Unit::design(), &grid(), &s, &Silent).unwrap()
}

/// The largest rate error of a calibration against the clean one over the table's
/// rate range (±0.05 rad/s) through Eq. (18): |Δk| ω/k-ish terms evaluated exactly.
fn worst(fits: &[FitRow], clean: &[FitRow]) -> f64 {
    let mut e = 0.0f64;
    for (f, c) in fits.iter().zip(clean) {
        for w in [-0.05, 0.05] {
            // the currents the unit draws at the true rate w, by the clean calibration
            let iy = -(w + c.delta_rex) / c.k_ty;
            let ix = (w + c.delta_rey) / c.k_tx;
            e = e.max((-f.k_ty * iy - f.delta_rex - w).abs());
            e = e.max((f.k_tx * ix - f.delta_rey - w).abs());
        }
    }
    e
}

#[test]
fn yaw_is_measured_and_corrected() {
    let clean = run(LabErrors::default());
    for (gamma, before_min, after_max) in [(1e-3, 1e-8, 1e-9), (1e-2, 1e-6, 1e-8)] {
        let lab = LabErrors {
            misalignment: Misalignment {
                z: gamma,
                ..Misalignment::default()
            },
            ..LabErrors::default()
        };
        let r = run(lab);
        let d = diagnose(&r.raw, &r.fits);
        let g = d.yaw.atan();
        assert!((g / gamma - 1.0).abs() < 1e-3, "yaw {g} for {gamma}");
        let before = worst(&r.fits, &clean.fits);
        let fixed = correct_yaw(&r.fits, g);
        let after = worst(&fixed, &clean.fits);
        eprintln!("yaw {gamma:e}: worst rate error before {before:.3e}, after {after:.3e} rad/s");
        assert!(before > before_min, "{gamma}: before {before:e}");
        assert!(
            after < after_max,
            "{gamma}: after {after:e} (before {before:e})"
        );
        // the zero-tilt cross slopes are gone
        let d2 = diagnose(&r.raw, &fixed);
        assert!(d2.yaw.abs() < 1e-3 * gamma, "{}", d2.yaw);
    }
    // clean: nothing to correct (the yaw is round-off), correction by 0 is the identity
    let d = diagnose(&clean.raw, &clean.fits);
    assert!(d.yaw.abs() < 1e-12);
    assert_eq!(correct_yaw(&clean.fits, 0.0), clean.fits);
}

#[test]
fn turned_tests_reveal_the_axis_tilt() {
    let clean = run(LabErrors::default());
    let (ex, ey) = (1e-3, -2e-3);
    let tilt = Misalignment {
        x: ex,
        y: ey,
        z: 0.0,
    };
    // upright only: the error is absorbed (no residual shows it) and costs ≈ φ ε ω
    let plain = run(LabErrors {
        misalignment: tilt,
        ..LabErrors::default()
    });
    let e_plain = worst(&plain.fits, &clean.fits);
    let (omega_max, phi_max) = extent(&plain.raw);
    let bound = tilt_error(ey, phi_max, omega_max);
    assert!(
        e_plain > 0.5 * bound && e_plain < 1.1 * bound,
        "{e_plain:e} against {bound:e}"
    );
    // with the turned tests: estimated, and corrected
    let lab = LabErrors {
        misalignment: tilt,
        turned: true,
        ..LabErrors::default()
    };
    let r = run(lab);
    assert_eq!(r.raw.len(), 2 * plain.raw.len());
    assert_eq!(
        r.procedure.turned.iter().filter(|&&t| t).count(),
        plain.raw.len()
    );
    let t = estimate_tilt(&r.raw, &r.procedure).unwrap();
    assert!((t.pitch / ey - 1.0).abs() < 0.02, "{t:?}");
    assert!((t.roll / ex - 1.0).abs() < 0.02, "{t:?}");
    assert_eq!((t.pitch_pairs, t.roll_pairs), (9, 9));
    // the pooled fit is first-order free already; the corrected one more so
    let e_pooled = worst(&r.fits, &clean.fits);
    let fixed = correct_tilt(&r.raw, &r.procedure, t.pitch, t.roll);
    let e_fixed = worst(&fit_raw(&fixed).unwrap(), &clean.fits);
    eprintln!("tilt: estimate {t:?}; worst plain {e_plain:.3e} (phi eps omega {bound:.3e}), pooled {e_pooled:.3e}, corrected {e_fixed:.3e}");
    assert!(e_pooled < 0.1 * e_plain, "{e_pooled:e} {e_plain:e}");
    assert!(e_fixed < 0.05 * e_plain, "{e_fixed:e} {e_plain:e}");
    // the upright tests alone, corrected with the estimate: the one-off turned tests
    // calibrate the fixture for every condition
    let up: Vec<RawRow> = r
        .raw
        .iter()
        .zip(&r.procedure.turned)
        .filter(|(_, &t)| !t)
        .map(|(row, _)| *row)
        .collect();
    let up_fixed = correct_tilt(&up, &RawProcedure::default(), t.pitch, t.roll);
    let e_up = worst(&fit_raw(&up_fixed).unwrap(), &clean.fits);
    eprintln!("tilt: upright tests corrected {e_up:.3e}");
    assert!(e_up < 0.05 * e_plain, "{e_up:e} {e_plain:e}");
    // a scale error does not move the turned ratio: the turned tests cannot reveal s
    let s = run(LabErrors {
        scale: 1e-4,
        turned: true,
        ..LabErrors::default()
    });
    let ts = estimate_tilt(&s.raw, &s.procedure).unwrap();
    assert!(ts.pitch.abs() < 1e-9 && ts.roll.abs() < 1e-9, "{ts:?}");
    // the yaw does not either
    let y = run(LabErrors {
        misalignment: Misalignment {
            z: 1e-2,
            ..Misalignment::default()
        },
        turned: true,
        ..LabErrors::default()
    });
    let ty = estimate_tilt(&y.raw, &y.procedure).unwrap();
    assert!(ty.pitch.abs() < 1e-6 && ty.roll.abs() < 1e-6, "{ty:?}");
}

#[test]
fn measured_rates_reveal_the_scale_error() {
    let clean = run(LabErrors::default());
    let scale = 1e-4;
    let plain = run(LabErrors {
        scale,
        ..LabErrors::default()
    });
    let e_plain = worst(&plain.fits, &clean.fits);
    assert!(
        (e_plain / scale_error(scale, 0.05) - 1.0).abs() < 0.05,
        "{e_plain:e}"
    );
    // measured exactly: s to round-off, the corrected fit the clean one
    let r = run(LabErrors {
        scale,
        measured_rate: Some(0.0),
        ..LabErrors::default()
    });
    let est = estimate_scale(&r.raw, &r.procedure).unwrap();
    assert!((est.scale / scale - 1.0).abs() < 1e-9, "{est:?}");
    let fixed = fit_raw(&correct_scale(&r.raw, est.scale)).unwrap();
    // (not to round-off: the corrected tests are at other true rates than the clean
    // ones, on the currents' second-order curve)
    let e_fixed = worst(&fixed, &clean.fits);
    eprintln!("scale {scale:e}: worst before {e_plain:.3e}, after (exact rates) {e_fixed:.3e}");
    assert!(e_fixed < 1e-3 * e_plain, "{e_fixed:e}");
    // measured with an error of 1e-6 rad/s per test (a 5e-6 rad encoder over 10 s):
    // s to its standard error, and the rate error within the budget it implies
    let r = run(LabErrors {
        scale,
        measured_rate: Some(1e-6),
        ..LabErrors::default()
    });
    let est = estimate_scale(&r.raw, &r.procedure).unwrap();
    assert!(est.se > 1e-6 && est.se < 1e-4, "{est:?}");
    assert!((est.scale - scale).abs() < 4.0 * est.se, "{est:?}");
    let fixed = fit_raw(&correct_scale(&r.raw, est.scale)).unwrap();
    let e_noisy = worst(&fixed, &clean.fits);
    eprintln!("scale: measured with 1e-6 rad/s: {est:?}, worst {e_noisy:.3e}");
    assert!(e_noisy < scale_error(4.0 * est.se, 0.05));
    // a clean campaign with an exact measured rate: s = 0, the rows unchanged
    let c = run(LabErrors {
        measured_rate: Some(0.0),
        ..LabErrors::default()
    });
    let est = estimate_scale(&c.raw, &c.procedure).unwrap();
    assert_eq!(est.scale, 0.0);
    assert_eq!(correct_scale(&c.raw, est.scale), c.raw);
    assert_eq!(c.raw, clean.raw);
}

#[test]
fn the_procedure_columns_round_trip_and_old_files_read_as_before() {
    let r = run(LabErrors {
        turned: true,
        measured_rate: Some(1e-6),
        misalignment: Misalignment {
            x: 1e-3,
            ..Misalignment::default()
        },
        ..LabErrors::default()
    });
    let text = raw_table_with(&r.raw, &r.procedure).to_text();
    assert!(text
        .lines()
        .next()
        .unwrap()
        .ends_with(",turn,measured_rate"));
    let (d, p) = parse_raw_with_procedure("r.csv", text.as_bytes()).unwrap();
    assert_eq!(d.rows, r.raw);
    assert_eq!(p, r.procedure);
    // the plain reader reads the same rows (the columns are extra to it)
    assert_eq!(parse_raw("r.csv", text.as_bytes()).unwrap().rows, r.raw);
    // an old file: no procedure, and exactly the text of before
    let clean = run(LabErrors::default());
    let old = raw_table(&clean.raw).to_text();
    assert_eq!(raw_table_with(&clean.raw, &clean.procedure).to_text(), old);
    let (_, p) = parse_raw_with_procedure("old.csv", old.as_bytes()).unwrap();
    assert!(p.is_empty());
    // empty measured cells are "not measured"
    let src = "axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y,turn,measured_rate\n\
               x,0,0,157,0.05,0,-0.1,0,0.0500001\n\
               x,0,0,157,-0.05,0,0.1,180,\n";
    let (_, p) = parse_raw_with_procedure("a.csv", src.as_bytes()).unwrap();
    assert_eq!(p.turned, vec![false, true]);
    assert!(p.measured_rate[0] == 0.0500001 && p.measured_rate[1].is_nan());
    // bad cells: file, line and column named
    for (bad, line, col, what) in [
        ("x,0,0,157,0.05,0,-0.1,90,0.05\n", 2, 8, "0 or 180"),
        ("x,0,0,157,0.05,0,-0.1,0,2.86\n", 2, 9, "10 %"),
        ("x,0,0,157,0.05,0,-0.1,0,nan\n", 2, 9, ""),
    ] {
        let src = format!("axis,phi_x,phi_y,omega_s,table_rate,i_x,i_y,turn,measured_rate\n{bad}");
        let e = parse_raw_with_procedure(Path::new("b.csv"), src.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("b.csv")
                && e.contains(&format!("line {line}"))
                && e.contains(&format!("column {col}"))
                && e.contains(what),
            "{e}"
        );
    }
}

#[test]
fn the_table_specification_bounds_the_simulated_errors() {
    let clean = run(LabErrors::default());
    let (omega_max, phi_max) = extent(&clean.raw);
    let spec = TableSpec::for_budget(1e-6, omega_max, phi_max);
    assert!((spec.scale_max - 1e-5).abs() < 1e-12);
    // errors at the specification cost at most half the budget each (simulated)
    let at = |lab: LabErrors| worst(&run(lab).fits, &clean.fits);
    let es = at(LabErrors {
        scale: spec.scale_max,
        ..LabErrors::default()
    });
    let et = at(LabErrors {
        misalignment: Misalignment {
            x: spec.tilt_max,
            y: spec.tilt_max,
            z: 0.0,
        },
        ..LabErrors::default()
    });
    eprintln!("spec {spec:?}: scale at spec {es:.3e}, tilt at spec {et:.3e}");
    assert!(
        es <= 0.5 * spec.budget * 1.01 && es > 0.45 * spec.budget,
        "{es:e}"
    );
    assert!(
        et <= 0.5 * spec.budget * 1.01 && et > 0.3 * spec.budget,
        "{et:e}"
    );
}
