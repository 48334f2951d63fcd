//! Robust timings on a shared machine: the minimum and the median over many single
//! runs (the minimum is what the code costs when it has a core to itself; criterion's
//! means include the other processes' interference).
//! `cargo run --release -p gyrowheel-gaann --example timing`
use gyrowheel_gaann::ga::PopulationEvaluator;
use gyrowheel_gaann::mlp::nguyen_widrow;
use gyrowheel_gaann::trainbr::Trainbr;
use gyrowheel_gaann::*;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn stats(name: &str, reps: usize, mut f: impl FnMut()) {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    println!(
        "{name:<44} min {:>9.2} µs   median {:>9.2} µs",
        t[0],
        t[reps / 2]
    );
}

fn main() {
    let d = synthetic_campaign().dataset(0);
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(derive_seed(1, SPLIT_STREAM));
    let split = Split::random(d.n_rows(), &SplitRatios::default(), &mut rng).unwrap();
    let im: Vec<_> = d.inputs.iter().map(|c| fit_minmax(c)).collect();
    let tm = fit_minmax(&d.target);
    let set = MappedSet::new(&d, &split.train, &im, &tm);
    let l = Layout::new(3, 10);
    let np = l.n_params();
    let pop: Vec<f64> = (0..100 * np)
        .map(|_| rng.random_range(-1.0..=1.0))
        .collect();
    let mut mse = vec![0.0; 100];
    let mut ev = PopulationEvaluator::new(l, &set, 100);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            stats(
                &format!("GA generation fitness, batched, {threads} thread(s)"),
                3000,
                || ev.evaluate(&pop, &mut mse),
            )
        });
    }
    stats("GA generation fitness, reference loop", 100, || {
        std::hint::black_box(gyrowheel_gaann::mlp::population_mse_reference(
            &l, &pop, &set,
        ));
    });
    let mut h = vec![0.5f64; 229 * 1000];
    stats("tanh_slice over 229 000 values", 3000, || {
        gyrowheel_gaann::simd::tanh_slice(&mut h)
    });
    let x0 = nguyen_widrow(&l, &mut rng);
    let s = TrainbrSettings::default();
    let mut br = Trainbr::new(l, &set, &s, &x0);
    for _ in 0..300 {
        br.epoch();
    }
    stats("trainbr epoch (229 rows, 51 weights)", 5000, || {
        if br.epoch().is_some() {
            br.reset(&x0);
        }
    });
    let mut jac = gyrowheel_gaann::simd::AlignedBuf::zeros(br.jacobian().len());
    jac.copy_from_slice(br.jacobian());
    let ld = br.jacobian_ld();
    let mut jtj = vec![0.0; np * np];
    stats("JᵀJ lower, tiled kernel", 5000, || {
        gyrowheel_gaann::dense::jtj_lower(&jac, ld, np, &mut jtj)
    });
    stats("JᵀJ lower, faer triangular matmul", 5000, || {
        gyrowheel_gaann::trainbr::jtj_lower_faer(&jac, ld, np, &mut jtj)
    });
}
