//! The residual transient of a test started on the steady state, and the RK4 error of
//! the mean currents against the ideal loop, by steps per spin period:
//! `cargo run --release -p gyrowheel-ratetable --example steady_start [periods]`.
//! For each condition and N_step, the mean currents of consecutive one-period
//! windows from the start, against the steady method (model.md §6) and against the
//! last window (the settled value).
use gyrowheel_dynamics::{steady_state, Condition, Deviation, Unit};
use gyrowheel_ratetable::sim::{test_rng, ClosedLoopSettings, Segment, Simulation};
use gyrowheel_ratetable::{Axis, GridPoint};

fn main() {
    let periods: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(40);
    let deg = std::f64::consts::PI / 180.0;
    let pt = |phi: f64, lam: f64, ws: f64| GridPoint {
        phi_x: phi * deg * (lam * deg).cos(),
        phi_y: phi * deg * (lam * deg).sin(),
        omega_s: ws,
    };
    let dev = Unit::with_deviation(
        "dev",
        Deviation {
            i_rt: 0.08,
            i_rs: -0.1,
            i_gt: 0.1,
            i_gs: -0.08,
            k_x: 0.1,
            k_y: -0.1,
            c_g: 0.1,
            k_c0: -0.1,
            kappa: 0.1,
            ..Deviation::default()
        },
    )
    .unwrap();
    let cases = [
        (Unit::design(), pt(4.0, 30.0, 133.52), Axis::X, 0.05),
        (Unit::design(), pt(4.0, 67.5, 180.64), Axis::Y, -0.05),
        (Unit::design(), pt(0.0, 0.0, 157.08), Axis::X, 0.05),
        (dev, pt(4.0, 200.0, 156.9), Axis::Y, 0.05),
    ];
    for (unit, p, axis, w) in &cases {
        let st = steady_state(
            &unit.truth,
            &Condition {
                phi_x: p.phi_x,
                phi_y: p.phi_y,
                omega_s: p.omega_s,
                omega_c: axis.direction() * *w,
            },
        )
        .unwrap();
        println!(
            "\n{} φ = ({:.4}, {:.4}) rad, ωs {}, axis {}, rate {w}",
            unit.name,
            p.phi_x,
            p.phi_y,
            p.omega_s,
            axis.name()
        );
        for (n, chained) in [128, 192, 256, 384, 512, 768, 1024]
            .into_iter()
            .map(|n| (n, false))
            .chain([(256, true), (384, true), (512, true)])
        {
            let s = ClosedLoopSettings {
                steps_per_period: n,
                ..ClosedLoopSettings::default()
            };
            let mut sim =
                Simulation::at_steady_state(unit, p, *axis, *w, &s, test_rng(0, 0, *axis, 0))
                    .unwrap();
            let prof: Vec<_> = (0..periods)
                .map(|_| Segment::Hold {
                    rate: *w,
                    periods: 1,
                    average: true,
                })
                .collect();
            let mut m = sim.run(&prof).unwrap();
            if chained {
                // Start again at the rate one step (0.01 rad/s) further, with the
                // departure of the settled run added.
                let d = sim.departure();
                let w2 = *w - 0.01 * w.signum();
                let mut sim =
                    Simulation::at_steady_state(unit, p, *axis, w2, &s, test_rng(0, 0, *axis, 0))
                        .unwrap();
                sim.add_departure(&d);
                let prof: Vec<_> = (0..periods)
                    .map(|_| Segment::Hold {
                        rate: w2,
                        periods: 1,
                        average: true,
                    })
                    .collect();
                m = sim.run(&prof).unwrap();
            }
            let last = m.last().unwrap();
            let d = |a: &gyrowheel_ratetable::sim::WindowMean, b: (f64, f64)| {
                (a.i_x - b.0).abs().max((a.i_y - b.1).abs())
            };
            let vs_last: Vec<String> = [0usize, 1, 2, 3, 4, 6, 8, 12, 16, 24]
                .iter()
                .filter(|&&k| k < m.len())
                .map(|&k| format!("{k}:{:.1e}", d(&m[k], (last.i_x, last.i_y))))
                .collect();
            println!(
                "  N {n:5}{}: settled − steady {:.2e} A; window k − settled: {}",
                if chained { " chained" } else { "" },
                d(last, (st.i_x, st.i_y)),
                vs_last.join(" ")
            );
        }
    }
}
