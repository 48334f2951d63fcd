//! From a lab's rate-table file to an estimate: the chain a user runs on their own
//! unit, in memory.
//!
//! `cargo run --release -p gyrowheel-studies --example lab_to_estimate -- [RAW.csv]`
//!
//! Without an argument, a lab-style `rate_table_raw.csv` is made first (a simulated
//! table over a small grid, written as a lab would record it: columns `axis`, `phi_x`,
//! `phi_y`, `omega_s` in rad and rad/s, `table_rate` in rad/s, `i_x`, `i_y` mean coil
//! currents in A). Then: read it (errors name the file, line and column), fit Eq. (20)
//! at every condition, train the four networks of Eq. (26) (the defaults of `assets/train.ron`), build the
//! runtime estimator of Eq. (28), and estimate the rate at a telemetry point that is
//! not on the table's grid, beside the truth and Eq. (14).
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::{PaperEstimator, Telemetry};
use gyrowheel_ratetable::{fit_raw, raw_table, read_raw, run_campaign, CampaignSettings, Silent};
use gyrowheel_studies::sample::{probe, Point};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let unit = Unit::design();
    let path = match std::env::args().nth(1) {
        Some(p) => std::path::PathBuf::from(p),
        None => {
            let grid = gyrowheel_ratetable::grid::sector(2);
            let camp = run_campaign(&unit, &grid, &CampaignSettings::default(), &Silent)?;
            let p = std::env::temp_dir().join("gyrowheel_lab_rate_table_raw.csv");
            raw_table(&camp.raw).write(&p)?;
            eprintln!(
                "wrote a lab-style table: {} ({} tests)",
                p.display(),
                camp.raw.len()
            );
            p
        }
    };
    let raw = read_raw(&path)?;
    let fits = fit_raw(&raw.rows).map_err(|e| format!("{}: {}", path.display(), e.message))?;
    let data = gyrowheel_studies::campaign_data(&fits, &path.display().to_string());
    // The default settings of assets/train.ron: Tables 3-4 with the physics baseline.
    let s = gyrowheel_gaann::TrainSettings {
        baseline: gyrowheel_gaann::Baseline::Physics,
        ..Default::default()
    };
    let model =
        gyrowheel_gaann::train_paper_model(&data, &s.check()?, 2017, &gyrowheel_gaann::Silent)?;
    let est = PaperEstimator::from_model(&model)?;
    // A condition off the grid, turned about y_c at 0.02 rad/s.
    let p = Point {
        phi_x: 2.5f64.to_radians() * 0.6,
        phi_y: 2.5f64.to_radians() * 0.8,
        omega_s: 150.0,
        omega_cx: 0.0,
        omega_cy: 0.02,
    };
    let o = probe(&unit, Some(&est), &p, 64)?;
    let r = est.estimate(&Telemetry {
        phi_x: p.phi_x,
        phi_y: p.phi_y,
        omega_s: p.omega_s,
        i_x: o.i_x,
        i_y: o.i_y,
    });
    println!(
        "{} conditions fitted; at φ = 2.5°, ωs = 150 rad/s, ω_cy = 0.02 rad/s:\n  networks (Eq. 28): ω_cy = {:.9} rad/s (error {:.2e}), in envelope: {}\n  Eq. (14):          ω_cy = {:.9} rad/s (error {:.2e})",
        fits.len(),
        r.omega_cy,
        r.omega_cy - 0.02,
        r.in_envelope,
        o.eq14.1,
        o.eq14.1 - 0.02
    );
    Ok(())
}
