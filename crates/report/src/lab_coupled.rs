//! The section "The design unit from a lab-like campaign" and its file `lab/lab.json`:
//! the coupled calibration from the clean campaign and from the same campaign with a
//! lab's current noise, side by side (numbers from `gyrowheel_studies::lab_coupled`).
use crate::{Artifacts, Result};
use gyrowheel_studies::lab_coupled::LabCoupled;

fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// The section as markdown.
pub fn markdown(l: &LabCoupled, dir: &str) -> String {
    let mut m = String::new();
    m.push_str("## From a lab-like campaign: the coupled estimator calibrated as a lab would\n\n");
    m.push_str(&format!(
        "The unit `{}` on the disc grid ({} conditions, {} tests per condition: 11 rates in ±0.05 rad/s about x_c, y_c and the 45° diagonal), calibrated by `calibrate` twice: from the ideal steady campaign (*clean*) and from the same campaign with the current noise a lab's table test carries (*lab*: the noise preset's current channel, 1 mA per sample at 512 samples per spin period, averaged over {} s per test, seed {}; the noise is largest at the lowest spin rate, as given). The current noise is read back from the per-condition residuals; the accuracy estimate is the one `calibrate` prints (held-out conditions, a {}-draw bootstrap of the inferred noise, the mount's yaw; docs/lab.md); the true worst error is over {} random conditions of the full disc with both rates at once and the envelope's extremes (the rim tilt at 96 directions × the spin-rate ends × the rate square's 8 boundary points; truth: the unit's steady state). The band is where the estimate puts the true worst error (`calibrate --require` meets a requirement above its high end, refuses one below its low end, and leaves it undecided in between). Both campaigns have no table errors (scale, tilt, yaw: docs/lab.md).\n\n",
        l.unit,
        l.conditions,
        l.tests_per_condition,
        l.settings.dwell,
        l.settings.seed,
        l.settings.draws,
        l.settings.n_eval
    ));
    m.push_str("| campaign | current noise per test mean (A) | inferred from the residuals (A) | mount yaw read (rad) | κ̂ | true worst error (rad/s) | estimate (rad/s) | band (rad/s) | interpolation | noise | yaw | estimate / true |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &l.rows {
        m.push_str(&format!(
            "| {} | {} | {} | {} | {:.4} | {} | {} | {} – {} | {} | {} | {} | {:.2} |\n",
            r.campaign,
            sci(r.sigma_configured),
            sci(r.sigma_inferred),
            sci(r.yaw),
            r.kappa,
            sci(r.true_max),
            sci(r.estimate),
            sci(r.band_low),
            sci(r.band_high),
            sci(r.interpolation),
            sci(r.noise),
            sci(r.yaw_part),
            r.estimate_ratio
        ));
    }
    m.push_str(&format!("\nFile: `{dir}lab.json`.\n"));
    m
}

/// Writes `lab.json`.
pub fn write(l: &LabCoupled, out: &mut Artifacts) -> Result<()> {
    out.json("lab.json", l)
}
