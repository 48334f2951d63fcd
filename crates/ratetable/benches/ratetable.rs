//! Costs of the rate-table campaign, the code before and after side by side in one
//! run: one axis of one condition (11 table rates) by the Section 4.2 procedure from
//! rest with the plant evaluated by the general routes (before), the same with the
//! fused plant, and started on the steady state (after, the default); the first
//! rate's settle-and-average both ways; the whole paper grid by the steady method;
//! and 4 of the 287 paper conditions by the closed loop with the defaults (× 287/4
//! for the whole grid).
use criterion::{criterion_group, criterion_main, Criterion};
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, simulate_axis_from_steady, test_profile, test_rng, ClosedLoopSettings, Simulation,
};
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
    let rates = CampaignSettings::default().rates.values();
    let from_rest = |rates: &[f64], reference: bool| {
        let mut sim = Simulation::new(&unit, &p, Axis::X, &s, run_rng(0, 0, Axis::X));
        sim.use_reference_plant(reference);
        sim.run(&test_profile(rates, &s)).unwrap()
    };
    let from_steady = |rates: &[f64]| {
        simulate_axis_from_steady(&unit, &p, Axis::X, rates, &s, &|k| {
            test_rng(0, 0, Axis::X, k)
        })
        .unwrap()
    };
    let mut g = c.benchmark_group("ratetable");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    // The first rate: from rest 120 + 4 periods; from the steady state 24 + 4.
    g.bench_function("settle_and_average_from_rest_reference_plant", |b| {
        b.iter(|| from_rest(black_box(&[0.05]), true))
    });
    g.bench_function("settle_and_average_from_rest", |b| {
        b.iter(|| from_rest(black_box(&[0.05]), false))
    });
    g.bench_function("settle_and_average_from_steady", |b| {
        b.iter(|| from_steady(black_box(&[0.05])))
    });
    // One axis, 11 rates.
    g.bench_function("axis_11_rates_from_rest_reference_plant", |b| {
        b.iter(|| from_rest(black_box(&rates), true))
    });
    g.bench_function("axis_11_rates_from_steady", |b| {
        b.iter(|| from_steady(black_box(&rates)))
    });
    let steady = CampaignSettings::default();
    g.bench_function("paper_campaign_steady", |b| {
        b.iter(|| run_campaign(black_box(&unit), &Grid::Paper, &steady, &Silent).unwrap())
    });
    // Four paper-grid conditions (every 72nd), both axes, 11 rates: × 287/4 = whole grid.
    let frac = Grid::paper_every(72);
    let cl = CampaignSettings {
        method: Method::ClosedLoop,
        ..CampaignSettings::default()
    };
    g.bench_function("paper_campaign_closed_loop_4_of_287", |b| {
        b.iter(|| run_campaign(black_box(&unit), &frac, &cl, &Silent).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
