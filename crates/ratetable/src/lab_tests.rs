//! Tests of the laboratory-error model (`crate::lab`): each error against its analytic
//! effect on the raw tests and the fit of Eq. (20).
use crate::lab::*;
use crate::*;
use gyrowheel_dynamics::Unit;
use std::path::Path;

/// Zero-tilt and tilted conditions over the spin range.
fn grid() -> Grid {
    let mut p = Vec::new();
    for &w in &[133.52, 157.08, 180.64] {
        p.push(GridPoint {
            phi_x: 0.0,
            phi_y: 0.0,
            omega_s: w,
        });
        p.push(GridPoint {
            phi_x: 0.04,
            phi_y: 0.03,
            omega_s: w,
        });
    }
    Grid::Points(p)
}

fn with(lab: LabErrors) -> CampaignSettings {
    CampaignSettings {
        lab,
        ..CampaignSettings::default()
    }
}

fn run(lab: LabErrors) -> CampaignResult {
    run_campaign(&Unit::design(), &grid(), &with(lab), &Silent).unwrap()
}

#[test]
fn off_by_default_and_absent_from_the_settings_text() {
    let d = CampaignSettings::default();
    assert!(d.lab.is_off() && d.lab.is_default());
    assert!(!d.to_ron().contains("lab"), "{}", d.to_ron());
    // Timing fields alone change nothing in the tests.
    let timing = LabErrors {
        dwell: 25.0,
        settle: 3.0,
        change: 120.0,
        ..LabErrors::default()
    };
    assert!(timing.is_off());
    assert_eq!(run(timing), run(LabErrors::default()));
    // A settings text with errors round-trips.
    let s = CampaignSettings::from_ron(
        Path::new("c.ron"),
        "(lab: (noise: Sigma(3e-6), scale: 1e-4, misalignment: (z: 1e-3), ripple: (amplitude: 1e-5, frequency: 0.7), drift: (x: 1e-9)))",
    )
    .unwrap();
    assert_eq!(s.lab.noise, CurrentNoise::Sigma(3e-6));
    let back = CampaignSettings::from_ron(Path::new("c.ron"), &s.to_ron()).unwrap();
    assert_eq!(back, s);
}

#[test]
fn bad_lab_values_are_named() {
    let err = |t: &str| {
        CampaignSettings::from_ron(Path::new("c.ron"), t)
            .unwrap_err()
            .to_string()
    };
    for (text, field) in [
        ("(lab: (noise: Sigma(-1e-6)))", "lab.noise"),
        ("(lab: (noise: Sigma(3.0)))", "lab.noise"),
        ("(lab: (scale: 0.5))", "lab.scale"),
        ("(lab: (misalignment: (z: 1.0)))", "lab.misalignment.z"),
        ("(lab: (ripple: (amplitude: 1e-4)))", "lab.ripple.frequency"),
        ("(lab: (noise: Preset, dwell: 0.0))", "lab.dwell"),
        ("(lab: (noise: Preset, dwell: 0.01))", "lab.dwell"),
        ("(lab: (drift: (x: inf)))", "lab.drift.x"),
        (
            "(method: ClosedLoop, lab: (noise: Sigma(1e-6)))",
            "steady method only",
        ),
    ] {
        let e = if text.contains("dwell: 0.01") {
            // Valid settings, refused when the first test's σ is derived.
            let s = CampaignSettings::from_ron(Path::new("c.ron"), text).unwrap();
            run_campaign(&Unit::design(), &grid(), &s, &Silent)
                .unwrap_err()
                .to_string()
        } else {
            err(text)
        };
        assert!(e.contains(field), "{text}: {e}");
    }
}

#[test]
fn a_yaw_of_the_mount_shows_as_the_zero_tilt_cross_slopes() {
    let clean = run(LabErrors::default());
    let gamma = 1e-3;
    let yawed = run(LabErrors {
        misalignment: Misalignment {
            z: gamma,
            ..Misalignment::default()
        },
        ..LabErrors::default()
    });
    for (c, y) in clean.fits.iter().zip(&yawed.fits) {
        if c.phi_x != 0.0 || c.phi_y != 0.0 {
            continue;
        }
        assert!(c.cross_x.abs() < 1e-12 && c.cross_y.abs() < 1e-12, "{c:?}");
        // x on the table: ω_c = ω (cos γ, sin γ, 0), i_x = (ω sin γ + δ_rey)/k_tx.
        let ex = gamma.sin() / c.k_tx;
        let ey = gamma.sin() / c.k_ty;
        assert!(
            ((y.cross_x - ex) / ex).abs() < 1e-3,
            "{} vs {ex}",
            y.cross_x
        );
        assert!(
            ((y.cross_y - ey) / ey).abs() < 1e-3,
            "{} vs {ey}",
            y.cross_y
        );
        // k itself moves by cos γ only (second order).
        assert!(((y.k_ty - c.k_ty) / c.k_ty).abs() < 2.0 * gamma * gamma);
    }
}

#[test]
fn a_scale_error_multiplies_k_and_delta_by_one_plus_s() {
    let clean = run(LabErrors::default());
    let s = 1e-4;
    let scaled = run(LabErrors {
        scale: s,
        ..LabErrors::default()
    });
    // The indicated rate is (1+s) ω: the currents are those of ω = ω_ind/(1+s), so the
    // fit of ω_ind on them gives (1+s) k and (1+s) δ; the residuals scale the same way.
    for (c, f) in clean.fits.iter().zip(&scaled.fits) {
        for (a, b) in [
            (f.k_tx, c.k_tx),
            (f.k_ty, c.k_ty),
            (f.delta_rex, c.delta_rex),
            (f.delta_rey, c.delta_rey),
        ] {
            // Exact for the part of the currents linear in ω; the second-order part
            // (docs/coupled.md) scales as 1/(1+s)² and moves δ by ~1e-8 relative (1 % of
            // the effect tested). δ is round-off (~1e-18 rad/s) at zero tilt.
            assert!(
                (a - (1.0 + s) * b).abs() < 1e-2 * s * b.abs() + 1e-16,
                "{a} / {b}"
            );
        }
    }
    // The raw file records the indicated rates.
    for (a, b) in clean.raw.iter().zip(&scaled.raw) {
        assert_eq!(a.table_rate, b.table_rate);
    }
}

#[test]
fn the_noise_of_the_test_means_has_the_configured_sigma() {
    let clean = run(LabErrors::default());
    let sigma = 1e-5;
    let noisy = run(LabErrors {
        noise: CurrentNoise::Sigma(sigma),
        ..LabErrors::default()
    });
    let d: Vec<f64> = clean
        .raw
        .iter()
        .zip(&noisy.raw)
        .flat_map(|(a, b)| [b.i_x - a.i_x, b.i_y - a.i_y])
        .collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let std = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // 264 draws: the sample std is within ±4.4 % (1σ) of σ; allow 4σ.
    assert!((std / sigma - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "{std}");
    assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "{mean}");
    // Seeded: the same seed gives the same bits, another seed other noise.
    assert_eq!(
        noisy,
        run(LabErrors {
            noise: CurrentNoise::Sigma(sigma),
            ..LabErrors::default()
        })
    );
    let other = run_campaign(
        &Unit::design(),
        &grid(),
        &CampaignSettings {
            seed: 7,
            ..with(LabErrors {
                noise: CurrentNoise::Sigma(sigma),
                ..LabErrors::default()
            })
        },
        &Silent,
    )
    .unwrap();
    assert_ne!(other.raw, noisy.raw);
    // The fit's residual RMS grows as k σ √((n−2)/n) per axis in expectation.
    let mut ratio = 0.0;
    for (c, f) in clean.fits.iter().zip(&noisy.fits) {
        ratio += f.rms_x / (c.k_ty * sigma * (9.0f64 / 11.0).sqrt());
    }
    ratio /= clean.fits.len() as f64;
    assert!((ratio - 1.0).abs() < 0.3, "{ratio}");
}

#[test]
fn the_channel_noise_follows_the_dwell_and_the_spin_rate() {
    let c = CurrentChannel::PRESET;
    // √(1 mA² + (0.977 mA)²/12) = 1.03898 mA per sample.
    assert!((c.sample_sigma() - 1.03898e-3).abs() < 1e-8);
    // 10 s at 157.08 rad/s: 250 whole periods of 512 samples.
    let s = c.mean_sigma(10.0, 157.08).unwrap();
    assert!((s - c.sample_sigma() / (250.0f64 * 512.0).sqrt()).abs() < 1e-18);
    assert!((s - 2.905e-6).abs() < 2e-9, "{s}");
    // Four times the dwell halves it (to the whole-period rounding).
    let s4 = c.mean_sigma(40.0, 157.08).unwrap();
    assert!((s / s4 - 2.0).abs() < 0.01);
    assert!(c.mean_sigma(0.01, 157.08).is_none());
    let lab = LabErrors {
        noise: CurrentNoise::Preset,
        ..LabErrors::default()
    };
    assert_eq!(lab.sigma(157.08).unwrap(), s);
}

#[test]
fn the_ripple_offset_is_the_mean_of_the_sine_over_the_window() {
    let lab = LabErrors {
        ripple: Ripple {
            amplitude: 1e-4,
            frequency: 0.33,
        },
        ..LabErrors::default()
    };
    let x = std::f64::consts::TAU * 0.33 * lab.dwell;
    // RMS over a uniform phase: a √2 |sin(x/2)| / x.
    let expect = 1e-4 * 2f64.sqrt() * (x / 2.0).sin().abs() / x;
    let n = 20_000;
    let v: Vec<f64> = (0..n).map(|t| lab.ripple_offset(2017, t)).collect();
    let rms = (v.iter().map(|a| a * a).sum::<f64>() / n as f64).sqrt();
    assert!((rms / expect - 1.0).abs() < 0.03, "{rms} vs {expect}");
    // Positioned draws equal the serial stream, whatever the order of evaluation.
    let mut rng = lab_rng(2017, RIPPLE_STREAM);
    for t in 0..50 {
        use rand::Rng;
        let p = rng.random::<f64>() * std::f64::consts::TAU;
        let a = 1e-4 * (p.cos() - (x + p).cos()) / x;
        assert_eq!(a, lab.ripple_offset(2017, t));
    }
    // A whole number of ripple cycles in the window averages out.
    let whole = LabErrors {
        ripple: Ripple {
            amplitude: 1e-4,
            frequency: 0.3,
        },
        ..LabErrors::default()
    };
    for t in 0..20 {
        assert!(whole.ripple_offset(1, t).abs() < 1e-16);
    }
}

#[test]
fn a_drift_adds_the_clock_times_its_rate_to_the_currents() {
    let clean = run(LabErrors::default());
    let lab = LabErrors {
        drift: Drift { x: 1e-8, y: -2e-8 },
        ..LabErrors::default()
    };
    let drifted = run(lab);
    // The clock: 60 s per condition change, then 10 s settle + 10 s averaging per test;
    // read at the middle of the averaging window.
    let per = 22;
    for (n, (a, b)) in clean.raw.iter().zip(&drifted.raw).enumerate() {
        let c = n / per;
        let j = n % per;
        let t = (c + 1) as f64 * 60.0 + (c * per + j) as f64 * 20.0 + 15.0;
        assert!((b.i_x - a.i_x - 1e-8 * t).abs() < 1e-15, "{n}");
        assert!((b.i_y - a.i_y + 2e-8 * t).abs() < 1e-15, "{n}");
    }
    // Rates run in ascending order, so the drift is also a slope in the rate: on the y
    // axis i_x gains d T/Δω per rad/s, and 1/k_tx gains the same (T = 20 s, Δω = 0.01).
    for (c, f) in clean.fits.iter().zip(&drifted.fits) {
        let expect = 1.0 / c.k_tx + 1e-8 * 20.0 / 0.01;
        assert!(((1.0 / f.k_tx) / expect - 1.0).abs() < 1e-6);
    }
}

#[test]
fn roll_and_pitch_tilt_the_table_axis_towards_the_spin_axis() {
    let lab = LabErrors {
        misalignment: Misalignment {
            x: 2e-3,
            y: -1e-3,
            z: 0.0,
        },
        ..LabErrors::default()
    };
    let a = lab.true_rate(Axis::X.direction(), 1.0, 0.0);
    // R_y(β) (1, 0, 0) = (cos β, 0, −sin β).
    assert!((a.z - 1e-3f64.sin()).abs() < 1e-15 && a.y.abs() < 1e-15);
    let b = lab.true_rate(Axis::Y.direction(), 1.0, 0.0);
    // R_y R_x (0, 1, 0) = R_y (0, cos α, sin α).
    assert!((b.z - 2e-3f64.sin() * 1e-3f64.cos()).abs() < 1e-15);
    assert!((a.norm() - 1.0).abs() < 1e-15 && (b.norm() - 1.0).abs() < 1e-15);
    // The campaign runs with it; the zero-tilt fits move at second order only.
    let clean = run(LabErrors::default());
    let tilted = run(lab);
    for (c, f) in clean.fits.iter().zip(&tilted.fits) {
        if c.phi_x == 0.0 {
            assert!(((f.k_ty - c.k_ty) / c.k_ty).abs() < 1e-4, "{f:?}");
        }
    }
}

/// Every 7th paper condition: 41, the first at zero tilt.
fn grid41() -> Grid {
    Grid::paper_every(7)
}

fn run41(lab: LabErrors, rates: TableRates) -> CampaignResult {
    let s = CampaignSettings {
        lab,
        rates,
        ..CampaignSettings::default()
    };
    run_campaign(&Unit::design(), &grid41(), &s, &Silent).unwrap()
}

fn sigma_lab(sigma: f64) -> LabErrors {
    LabErrors {
        noise: CurrentNoise::Sigma(sigma),
        ..LabErrors::default()
    }
}

#[test]
fn the_fit_infers_the_current_noise_and_the_standard_errors() {
    let sigma = 1e-5;
    let r = run41(sigma_lab(sigma), TableRates::default());
    let d = diagnose(&r.raw, &r.fits);
    // 41 conditions × 2 axes × (11 − 3) = 656 degrees of freedom: ±2.8 % (1σ).
    assert_eq!(d.dof, 656);
    assert!(
        (d.sigma_current / sigma - 1.0).abs() < 0.12,
        "{}",
        d.sigma_current
    );
    // se(k) = s/√S_uu with s = k σ and S_uu = S_ωω/k²: k² σ/√S_ωω, S_ωω = 0.011.
    let mut ratio = 0.0;
    for (c, f) in d.conditions.iter().zip(&r.fits) {
        ratio += c.x.se_k / (f.k_ty * f.k_ty * sigma / 0.011f64.sqrt());
        // At the ends of ±0.05 rad/s the 1σ rate error is k σ √(1/11 + 0.05²/0.011).
        let end = f.k_ty * d.sigma_current * (1.0f64 / 11.0 + 0.0025 / 0.011).sqrt();
        assert!(
            (c.x.rate_sd / end - 1.0).abs() < 0.02,
            "{} {end}",
            c.x.rate_sd
        );
    }
    ratio /= d.conditions.len() as f64;
    // Each se is from 9 degrees of freedom (±24 %); the mean of 41: ±4 %.
    assert!((ratio - 1.0).abs() < 0.15, "{ratio}");
    // Noise, not structure: the quadratic part is within the noise.
    assert!(d.nonlinearity_f < d.nonlinearity_threshold, "{d:?}");
    assert_eq!(d.n_outliers, 0);
    // Monotonic rates: a drift cannot show in the residuals.
    assert_eq!(d.drift_groups, 0);
    assert!(d.drift_t.is_nan());
}

#[test]
fn clean_data_shows_its_nonlinearity_as_structure_and_almost_no_noise() {
    let r = run41(LabErrors::default(), TableRates::default());
    let d = diagnose(&r.raw, &r.fits);
    assert!(d.sigma_current < 1e-9, "{}", d.sigma_current);
    // The residuals of Eq. (20) on a simulated table are its second-order term.
    assert!(d.nonlinearity_f > d.nonlinearity_threshold, "{d:?}");
    let rms = (r
        .fits
        .iter()
        .map(|f| f.rms_x.powi(2) + f.rms_y.powi(2))
        .sum::<f64>()
        / (2 * r.fits.len()) as f64)
        .sqrt();
    assert!(
        (d.nonlinearity_rms / rms - 1.0).abs() < 0.05,
        "{} {rms}",
        d.nonlinearity_rms
    );
    // The yaw of an ideal mount is zero.
    assert!(d.yaw.abs() < 1e-12 && d.yaw_conditions == 1, "{}", d.yaw);
}

#[test]
fn an_outlier_a_drift_and_a_yaw_are_found() {
    let sigma = 3e-6;
    let mut r = run41(sigma_lab(sigma), TableRates::default());
    // Row 100: condition 4 (rows 88 … 109), its 13th test, on the y axis (read: i_x).
    assert_eq!(r.raw[100].axis, Axis::Y);
    r.raw[100].i_x += 1e-4;
    let fits = fit_raw(&r.raw).unwrap();
    let d = diagnose(&r.raw, &fits);
    assert!(
        d.n_outliers >= 1 && d.outliers[0].row == 100,
        "{:?}",
        d.outliers
    );
    // The rates in a shuffled order: a drift shows across the test order.
    let shuffled = TableRates::List(vec![
        0.0, 0.05, -0.05, 0.02, -0.03, 0.04, -0.01, 0.01, -0.04, 0.03, -0.02,
    ]);
    let still = run41(sigma_lab(sigma), shuffled.clone());
    let ds = diagnose(&still.raw, &still.fits);
    assert_eq!(ds.drift_groups, 82);
    assert!(ds.drift_t.abs() < 4.0, "{}", ds.drift_t);
    let drifting = run41(
        LabErrors {
            drift: Drift { x: 2e-8, y: 2e-8 },
            ..sigma_lab(sigma)
        },
        shuffled,
    );
    let dd = diagnose(&drifting.raw, &drifting.fits);
    // 2e-8 A/s × 20 s per test = 4e-7 A per test; its standard error here is about
    // σ/√Σp̃² ≈ 3e-6/√8000 = 3.4e-8 A (t ≈ 12).
    assert!(dd.drift_t > 6.0, "{}", dd.drift_t);
    assert!(
        (dd.drift_per_test / 4e-7 - 1.0).abs() < 0.3,
        "{}",
        dd.drift_per_test
    );
    // The mount's yaw from the zero-tilt cross slopes.
    let gamma = 2e-3;
    let yawed = run41(
        LabErrors {
            misalignment: Misalignment {
                z: gamma,
                ..Misalignment::default()
            },
            ..LabErrors::default()
        },
        TableRates::default(),
    );
    let dy = diagnose(&yawed.raw, &yawed.fits);
    assert!((dy.yaw / gamma.sin() - 1.0).abs() < 1e-3, "{}", dy.yaw);
}
