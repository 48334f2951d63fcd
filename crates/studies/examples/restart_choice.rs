//! Measurement (not a command): units of the Monte Carlo (`assets/montecarlo.ron`:
//! seed 2017, ±10 %) calibrated by the default chain with the kept restart chosen by
//! validation MSE and by the departure from the reference surface; prints the true
//! p95 and max single-axis error of each and the accuracy estimate.
//!
//!     cargo run --release -p gyrowheel-studies --example restart_choice -- 26,38,46
use gyrowheel_dynamics::Unit;
use gyrowheel_estimator::PaperEstimator;
use gyrowheel_gaann::{derive_seed, RestartChoice, TrainSettings};
use gyrowheel_ratetable::{run_campaign, CampaignSettings, Grid, Silent};
use gyrowheel_studies::montecarlo::draw_deviations;
use gyrowheel_studies::sample::{single_axis_errors, Sampling};
use gyrowheel_studies::stats::Stats;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let idx: Vec<usize> = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "0,1,2".into())
        .split(',')
        .filter_map(|s| s.parse().ok())
        .collect();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/train.ron"
    ))?;
    let base = TrainSettings::from_ron(&text)?;
    let seed = 2017u64;
    let devs = draw_deviations(100, 0.10, seed);
    let design = Unit::design();
    let conds = Sampling::of_unit(&design, 0.05).draw(250, derive_seed(seed, 0xC04D));
    println!("unit | validation: p95 max est | reference: p95 max est");
    for i in idx {
        let unit = design.deviated(&format!("mc-{:03}", i + 1), devs[i])?;
        let camp = run_campaign(&unit, &Grid::Paper, &CampaignSettings::default(), &Silent)?;
        let data = gyrowheel_studies::campaign_data(&camp.fits, "mc");
        let train_seed = derive_seed(seed, 1000 + i as u64);
        let mut line = format!("mc-{:03}", i + 1);
        for choose in [RestartChoice::Validation, RestartChoice::Reference] {
            let mut s = base.clone();
            s.choose = choose;
            let t =
                gyrowheel_gaann::train_paper_model_full(&data, &s.check()?, train_seed, &Silent)?;
            let a = gyrowheel_gaann::estimate_accuracy(&data, &t, &s)?;
            let est = PaperEstimator::from_model(&t.model)?;
            let (e, _, _) = single_axis_errors(
                &unit,
                Some(&est),
                &conds,
                gyrowheel_dynamics::steady::DEFAULT_POINTS,
            )?;
            let st = Stats::plain(&e);
            line += &format!(" | {:.2e} {:.2e} {:.2e}", st.p95_abs, st.max_abs, a.max);
        }
        println!("{line}");
    }
    Ok(())
}
