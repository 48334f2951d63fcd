//! Cost of one forward-dynamics evaluation (hand-written and the general nalgebra
//! route it replaced, side by side) and of one steady-state solve.
use criterion::{criterion_group, criterion_main, Criterion};
use gyrowheel_dynamics::{
    eom::forward_dynamics_reference, forward_dynamics, inverse_dynamics, steady::steady_state,
    CaseMotion, Condition, Params, State,
};
use nalgebra::Vector3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = Params::DESIGN;
    let s = State {
        q: Vector3::new(0.05, -0.03, 1.2),
        qd: Vector3::new(2.0, -1.0, 157.0),
    };
    let case = CaseMotion {
        omega: Vector3::new(0.03, -0.02, 0.01),
        omega_dot: Vector3::new(0.1, 0.0, -0.1),
    };
    let tg = Vector3::new(0.01, -0.02, 0.001);
    c.bench_function("forward_dynamics", |b| {
        b.iter(|| {
            forward_dynamics(
                black_box(&p),
                black_box(&s),
                black_box(&case),
                black_box(&tg),
            )
        })
    });
    // The general route (nalgebra matrices, Cholesky): the baseline of the above.
    c.bench_function("forward_dynamics_reference", |b| {
        b.iter(|| {
            forward_dynamics_reference(
                black_box(&p),
                black_box(&s),
                black_box(&case),
                black_box(&tg),
            )
        })
    });
    let qdd = Vector3::new(10.0, -20.0, 0.0);
    c.bench_function("inverse_dynamics", |b| {
        b.iter(|| {
            inverse_dynamics(
                black_box(&p),
                black_box(&s),
                black_box(&case),
                black_box(&qdd),
            )
        })
    });
    let cond = Condition {
        phi_x: 0.05,
        phi_y: 0.02,
        omega_s: 157.08,
        omega_c: Vector3::new(0.03, -0.02, 0.0),
    };
    c.bench_function("steady_state_64_points", |b| {
        b.iter(|| steady_state(black_box(&p), black_box(&cond)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
