//! The ω̇_c term of the coupled model (docs/coupled.md, "The ω̇_c term"): D calibrated by
//! the steady method (the ideal loop's held motion) and by closed-loop ramp tests on
//! `assets/ramp.ron`'s grid, against D measured in the closed loop by a ramp at
//! constant ω̇_c at conditions off that grid, and the slew through MA(T) with each D
//! removed.
//!
//! `cargo run --release -p gyrowheel-studies --example rate_derivative_loop -- [UNIT.ron ...]`
//! (default the design unit and unit-a of `assets/units`).
type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::grid::GridPoint;
use gyrowheel_ratetable::ramp::rate_derivative_term;
use gyrowheel_ratetable::TableRates;
use gyrowheel_studies::coupled_loop::{slew, CoupledLoopSettings, RateDerivativeTerm};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/units");
    let paths: Vec<std::path::PathBuf> = if args.is_empty() {
        vec![root.join("design.ron"), root.join("unit-a.ron")]
    } else {
        args.iter().map(std::path::PathBuf::from).collect()
    };
    let s = CoupledLoopSettings::default();
    println!("| unit | φ (°) | λ (°) | ωs (rad/s) | D, closed-loop ramp against the commanded tilt | steady method against it: diagonal | off-diagonal | ramp against the held tilt, against the steady method: diagonal | ramp-calibrated surfaces against the held-tilt ramp: diagonal |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for path in &paths {
        let unit = Unit::load(path)?;
        let label = format!("{}-disc", unit.name);
        let (model, _, _) = gyrowheel_studies::coupled::steady_disc_calibration(
            &unit,
            &TableRates::default(),
            &Default::default(),
            &label,
        )?;
        let ext = model.compile_extended(std::path::Path::new(&label))?;
        let base = ext.base().clone();
        let mut ramp_model = model.clone();
        let rs: gyrowheel_ratetable::ramp::RampSettings =
            ron::from_str(&std::fs::read_to_string(root.join("../ramp.ron"))?)?;
        gyrowheel_ratetable::ramp::calibrate_closed_loop(
            &rs,
            &CoupledLoopSettings::default().ramp_test(),
            &unit,
            &mut ramp_model,
            &gyrowheel_studies::Silent,
        )?;
        let ext_ramp = ramp_model.compile_extended(std::path::Path::new(&label))?;
        for (tilt, lam, ws) in [
            (0.5, 30.0, 157.08),
            (2.0, 30.0, 157.08),
            (4.0, 30.0, 157.08),
            (2.0, 200.0, 133.52),
            (2.0, 200.0, 180.64),
            (4.0, 300.0, 180.64),
        ] {
            let (t, l) = (f64::to_radians(tilt), f64::to_radians(lam));
            let p = GridPoint {
                phi_x: t * l.cos(),
                phi_y: t * l.sin(),
                omega_s: ws,
            };
            let dm = ext
                .rate_derivative(p.phi_x, p.phi_y, p.omega_s)
                .ok_or("the model has no ω̇_c term")?;
            let dr = ext_ramp
                .rate_derivative(p.phi_x, p.phi_y, p.omega_s)
                .ok_or("the model has no ω̇_c term")?;
            let cl = rate_derivative_term(&s.ramp_test(), &unit, &base, &p)?;
            let (dc, dh) = (cl.d, cl.d_held);
            println!(
                "| {} | {tilt} | {lam} | {ws} | [[{:.5}, {:.5}], [{:.5}, {:.5}]] | {:+.2} %, {:+.2} % | {:+.5}, {:+.5} | {:+.2} %, {:+.2} % | {:+.2} %, {:+.2} % |",
                unit.name,
                dc[0][0], dc[0][1], dc[1][0], dc[1][1],
                100.0 * (dm[0][0] / dc[0][0] - 1.0),
                100.0 * (dm[1][1] / dc[1][1] - 1.0),
                dm[0][1] - dc[0][1],
                dm[1][0] - dc[1][0],
                100.0 * (dh[0][0] / dm[0][0] - 1.0),
                100.0 * (dh[1][1] / dm[1][1] - 1.0),
                100.0 * (dr[0][0] / dh[0][0] - 1.0),
                100.0 * (dr[1][1] / dh[1][1] - 1.0),
            );
            if lam == 30.0 && tilt >= 2.0 && unit.name == "design" {
                // The slew with the closed-loop D and with the model's D removed.
                let so = base.coefficients(p.phi_x, p.phi_y, p.omega_s);
                let a = so.jacobian([0.0, 0.0]);
                let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
                let ainv = [
                    [a[1][1] / det, -a[0][1] / det],
                    [-a[1][0] / det, a[0][0] / det],
                ];
                let term_of = |d: [[f64; 2]; 2]| {
                    let mut re = [[0.0; 2]; 2];
                    for r in 0..2 {
                        for c in 0..2 {
                            re[r][c] = ainv[r][0] * d[0][c] + ainv[r][1] * d[1][c];
                        }
                    }
                    RateDerivativeTerm {
                        d,
                        rate_equivalent: re,
                        ..cl
                    }
                };
                let (steady_t, ramp_t) = (term_of(dm), term_of(dr));
                for (name, term) in [
                    ("D of the ramp against the commanded tilt", &cl),
                    ("steady-method D", &steady_t),
                    ("ramp-calibrated D", &ramp_t),
                ] {
                    let sl = slew(&s, &unit, &base, term, &p)?;
                    for (k, ax) in sl.axes.iter().enumerate() {
                        println!(
                            "slew at {tilt}°, {name}, axis {}: lag {:.4e}, filter alone {:.4e}, D removed {:.4e} ({:+.2} % of the filter's), RMS {:.3e} -> {:.3e}, residual against ω(t − τ_f) RMS {:.2e} max {:.2e}",
                            ["x", "y"][k],
                            ax.lag,
                            ax.lag_filter,
                            ax.lag_extended,
                            100.0 * (ax.lag_extended / ax.lag_filter - 1.0),
                            ax.rms_error,
                            ax.rms_error_extended,
                            ax.rms_residual_extended,
                            ax.max_residual_extended
                        );
                    }
                }
            }
        }
    }
    Ok(())
}
