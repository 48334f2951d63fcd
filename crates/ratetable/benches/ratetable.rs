//! Costs of the rate-table campaign (issue 3): one closed-loop settle-and-average at
//! one condition and rate, the whole paper grid by the steady method, and a fixed
//! fraction of the paper grid by the closed-loop method (scale by 287/4 for the whole).
use criterion::{criterion_group, criterion_main, Criterion};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{run_rng, simulate_axis, ClosedLoopSettings};
use gyrowheel_ratetable::*;
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let unit = Unit::design();
    let p = GridPoint {
        phi_x: 2f64.to_radians(),
        phi_y: 1f64.to_radians(),
        omega_s: 157.08,
    };
    let s = ClosedLoopSettings::default();
    let mut g = c.benchmark_group("ratetable");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    // Settle (120 periods) + average (4 periods) at one rate, one axis.
    g.bench_function("closed_loop_settle_and_average", |b| {
        b.iter(|| {
            simulate_axis(
                black_box(&unit),
                &p,
                Axis::X,
                &[0.05],
                &s,
                run_rng(0, 0, Axis::X),
            )
            .unwrap()
        })
    });
    let steady = CampaignSettings::default();
    g.bench_function("paper_campaign_steady", |b| {
        b.iter(|| run_campaign(black_box(&unit), &Grid::Paper, &steady, &Silent).unwrap())
    });
    // Four paper-grid conditions (every 72nd), both axes, 11 rates: × 287/4 = whole grid.
    let pts: Vec<_> = Grid::Paper.points().into_iter().step_by(72).collect();
    let frac = Grid::Points(pts);
    let cl = CampaignSettings {
        method: Method::ClosedLoop,
        ..CampaignSettings::default()
    };
    g.measurement_time(Duration::from_secs(20));
    g.bench_function("paper_campaign_closed_loop_4_of_287", |b| {
        b.iter(|| run_campaign(black_box(&unit), &frac, &cl, &Silent).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
