//! Closed loop vs steady at a few conditions: Δδ, relative Δk, time.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::campaign::closed_loop_condition;
use gyrowheel_ratetable::campaign::steady_condition;
use gyrowheel_ratetable::*;
fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|x| x.parse().unwrap())
        .collect();
    let unit = if a.get(3).copied().unwrap_or(0) == 1 {
        Unit::with_deviation(
            "dev",
            gyrowheel_dynamics::Deviation {
                i_rt: 0.08,
                i_rs: -0.1,
                i_gt: 0.1,
                i_gs: -0.08,
                k_x: 0.1,
                k_y: -0.1,
                c_g: 0.1,
                k_c0: -0.1,
                kappa: 0.1,
                ..Default::default()
            },
        )
        .unwrap()
    } else {
        Unit::design()
    };
    if let Some(&n) = a.get(4) {
        s_rates(n);
    }
    let mut s = CampaignSettings::default();
    fn s_rates(_n: usize) {}
    if let Some(&n) = a.get(4) {
        s.rates = TableRates::Even {
            count: n,
            max: 0.05,
        };
    }
    s.closed_loop.steps_per_period = a.first().copied().unwrap_or(512);
    s.closed_loop.settle_periods = a.get(1).copied().unwrap_or(150);
    s.closed_loop.rate_settle_periods = a.get(2).copied().unwrap_or(25);
    if a.get(5).copied().unwrap_or(0) == 1 {
        s.closed_loop.sensors = gyrowheel_ratetable::sim::Sensors::Realistic;
    }
    let d = 4f64.to_radians();
    let pts = [
        (0.0, 0.0, 157.08),
        (d, 0.0, 133.52),
        (
            d * std::f64::consts::FRAC_1_SQRT_2,
            d * std::f64::consts::FRAC_1_SQRT_2,
            180.64,
        ),
        (0.0, d, 157.08),
        (d * 0.5, d * 0.3, 141.37),
    ];
    for (px, py, ws) in pts {
        let p = GridPoint {
            phi_x: px,
            phi_y: py,
            omega_s: ws,
        };
        let t = std::time::Instant::now();
        let cl = closed_loop_condition(&unit, &p, &s, 0).unwrap();
        let el = t.elapsed();
        let st = steady_condition(&unit.truth, &p, &s, 0).unwrap();
        let fc = fit_raw(&cl).unwrap()[0];
        let fs = fit_raw(&st).unwrap()[0];
        let di = cl
            .iter()
            .zip(&st)
            .map(|(c, s)| (c.i_x - s.i_x).abs().max((c.i_y - s.i_y).abs()))
            .fold(0.0, f64::max);
        println!("({:.2},{:.2},{ws}) dd_rex {:.2e} dd_rey {:.2e} dk_tx {:.2e} dk_ty {:.2e} max|di| {:.2e} [{el:.2?}]",
            px.to_degrees(), py.to_degrees(), fc.delta_rex - fs.delta_rex, fc.delta_rey - fs.delta_rey,
            (fc.k_tx - fs.k_tx) / fs.k_tx, (fc.k_ty - fs.k_ty) / fs.k_ty, di);
    }
}
