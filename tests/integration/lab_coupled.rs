//! The pipeline's lab section (`gyrowheel_studies::lab_coupled`, the report's "From a
//! lab-like campaign"), reduced: the design unit's coupled calibration from the clean
//! disc campaign and from the same campaign with the preset channel's current noise
//! over 10 s per test, each with its diagnostics, its accuracy estimate and its true
//! worst error over random conditions of the full disc with both rates at once and
//! over the envelope's extremes (100 random conditions, the pipeline's 4 draws).
use gyrowheel_dynamics::Unit;
use gyrowheel_studies::kit::study::Study;
use gyrowheel_studies::lab_coupled::{Inputs, LabCoupledSettings, LabCoupledStudy};

#[test]
fn lab_section_calibrates_the_design_unit_from_a_clean_and_a_noisy_campaign() {
    let s = LabCoupledSettings {
        n_eval: 100,
        // the pipeline's draws: the band's spread rests on them
        draws: 4,
        ..LabCoupledSettings::default()
    };
    let unit = Unit::design();
    let s = LabCoupledStudy::check(s).unwrap();
    let out =
        LabCoupledStudy::run(&s, &Inputs { unit: &unit }, &gyrowheel_studies::Silent).unwrap();
    assert_eq!(out.conditions, 903);
    assert_eq!(out.tests_per_condition, 33);
    let (clean, lab) = (&out.rows[0], &out.rows[1]);
    assert_eq!(
        (clean.campaign.as_str(), lab.campaign.as_str()),
        ("clean", "lab")
    );
    // clean: round-off noise, κ̂ the unit's 20, an error far below the target and an
    // estimate within 2x of it (no floor of the κ̂ search; the interpolation part
    // twice the held-out error, for between the grid's conditions)
    assert!(clean.sigma_inferred < 1e-13, "{clean:?}");
    assert!((clean.kappa - 20.0).abs() < 0.01, "{clean:?}");
    assert!(clean.true_max < 1e-10, "{clean:?}");
    let clean_ratio = clean.estimate / clean.true_max;
    assert!((0.5..=2.0).contains(&clean_ratio), "{clean:?}");
    // lab: the preset channel's noise at 10 s read back (pooled over the spin rates,
    // below the lowest spin rate's configured value), κ̂ near the clean one, the
    // estimate within 2x of the true error, which stays under 1e-6 rad/s
    let r = lab.sigma_inferred / lab.sigma_configured;
    assert!((0.8..=1.0).contains(&r), "{lab:?}");
    assert!((lab.kappa - clean.kappa).abs() < 1.5, "{lab:?}");
    assert!(lab.true_max > 1e-8 && lab.true_max < 1e-6, "{lab:?}");
    let ratio = lab.estimate / lab.true_max;
    assert!((0.5..=2.0).contains(&ratio), "{lab:?}");
    assert!(lab.yaw.abs() < 1e-5 && lab.yaw_part < 1e-8, "{lab:?}");
    // the band around the estimate, and where the truth over the envelope lies
    for r in [clean, lab] {
        assert!(
            r.band_low <= r.estimate && r.estimate <= r.band_high,
            "{r:?}"
        );
    }
    // (an 80 % band: on this campaign and seed the truth lies inside)
    assert!(
        lab.band_low <= lab.true_max && lab.true_max <= lab.band_high,
        "{lab:?}"
    );
}
