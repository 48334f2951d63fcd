//! The paper's Table 2 under the three readings of Eq. (14)'s sensitivity:
//! `cargo run --release -p gyrowheel-studies --example table2_readings`.
fn main() {
    let unit = gyrowheel_dynamics::Unit::design();
    use gyrowheel_studies::kit::study::Study as _;
    use gyrowheel_studies::table2::{Inputs, Table2Settings, Table2Study};
    let s = Table2Settings::default().check().unwrap();
    let inputs = Inputs {
        unit: &unit,
        rate_b: 0.05,
    };
    let t = Table2Study::run(&s, &inputs, &gyrowheel_studies::Silent).unwrap();
    println!(
        "| parameter | tilt | A (T_c/h_s known) | B (T_c known) | C (spring over design h_s) |"
    );
    for r in &t.rows {
        println!(
            "| {} | {}° | {:.4e} | {:.4e} | {:.4e} |",
            r.label,
            r.tilt_deg,
            r.x.error.max(r.y.error),
            r.x_tc_known.max(r.y_tc_known),
            r.x_spring_design_h.max(r.y_spring_design_h)
        );
    }
}
