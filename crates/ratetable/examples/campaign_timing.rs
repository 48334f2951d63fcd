//! Min-of-N timing of the closed-loop campaign on a subset of the paper grid, one
//! thread, the code before and after measured in the same run:
//!
//! * `before`: the Section 4.2 procedure from rest (120 + 10 × 62 + 11 × 4 periods
//!   per axis) with the plant evaluated by the general routes (nalgebra forward
//!   dynamics, a sin_cos per angle in each of tilt, tilt rate, coil mapping);
//! * `fused plant`: the same procedure with the fused plant evaluation;
//! * `after`: the defaults (each rate started on the steady state, chained).
//!
//! `cargo run --release -p gyrowheel-ratetable --example campaign_timing [every] [reps]`
//! (every n-th paper condition, default 72 → 4 conditions; min over `reps`, default 3).
//! Then, with `compare` as a third argument, the whole paper grid by both methods
//! on all threads: wall time and the largest differences.
use gyrowheel_dynamics::Unit;
use gyrowheel_ratetable::sim::{
    run_rng, simulate_axis_from_steady, test_profile, test_rng, ClosedLoopSettings, Simulation,
};
use gyrowheel_ratetable::{compare_methods, Axis, CampaignSettings, Grid, GridPoint, Silent};
use std::time::Instant;

fn before(unit: &Unit, pts: &[GridPoint], rates: &[f64], reference: bool) -> f64 {
    let s = ClosedLoopSettings::default();
    let prof = test_profile(rates, &s);
    let mut acc = 0.0;
    for p in pts {
        for axis in [Axis::X, Axis::Y] {
            let mut sim = Simulation::new(unit, p, axis, &s, run_rng(0, 0, axis));
            sim.use_reference_plant(reference);
            acc += sim.run(&prof).unwrap()[0].i_x;
        }
    }
    acc
}

fn after(unit: &Unit, pts: &[GridPoint], rates: &[f64]) -> f64 {
    let s = ClosedLoopSettings::default();
    let mut acc = 0.0;
    for p in pts {
        for axis in [Axis::X, Axis::Y] {
            let rng = |k| test_rng(0, 0, axis, k);
            acc += simulate_axis_from_steady(unit, p, axis, rates, &s, &rng).unwrap()[0].i_x;
        }
    }
    acc
}

fn min_of(reps: usize, f: &dyn Fn() -> f64) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let every: usize = a.first().and_then(|v| v.parse().ok()).unwrap_or(72);
    let reps: usize = a.get(1).and_then(|v| v.parse().ok()).unwrap_or(3);
    let unit = Unit::design();
    let Grid::Points(pts) = Grid::paper_every(every) else {
        unreachable!()
    };
    let rates = CampaignSettings::default().rates.values();
    let n = pts.len() as f64;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (tb, tf, ta) = one.install(|| {
        (
            min_of(reps, &|| before(&unit, &pts, &rates, true)),
            min_of(reps, &|| before(&unit, &pts, &rates, false)),
            min_of(reps, &|| after(&unit, &pts, &rates)),
        )
    });
    println!(
        "{} conditions, 2 axes × {} rates, one thread, min of {reps}:",
        pts.len(),
        rates.len()
    );
    for (name, t) in [("before", tb), ("fused plant", tf), ("after", ta)] {
        println!(
            "  {name:12} {:8.3} s  ({:.3} s per condition; ×287 = {:6.1} s on one thread, \
             {:5.1} s on two; before/this = {:.1})",
            t,
            t / n,
            t / n * 287.0,
            t / n * 287.0 / 2.0,
            tb / t
        );
    }
    if a.get(2).map(String::as_str) == Some("compare") {
        let t = Instant::now();
        let c =
            compare_methods(&unit, &Grid::Paper, &CampaignSettings::default(), &Silent).unwrap();
        println!(
            "paper grid, both methods, {} threads: {:.1} s wall; max |Δδ| {:.2e} rad/s at {:?}, \
             max relative |Δk| {:.2e} at {:?}, max |Δi| {:.2e} A",
            rayon::current_num_threads(),
            t.elapsed().as_secs_f64(),
            c.max_abs_delta,
            c.points[c.worst_delta_at],
            c.max_rel_k,
            c.points[c.worst_k_at],
            c.max_abs_current
        );
    }
}
