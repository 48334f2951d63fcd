//! criterion benches: one GA generation's fitness (batched on 1 and 2 threads, and
//! the per-sample reference), one trainbr epoch, JᵀJ alone, one network's training,
//! and the accuracy estimate of a trained model with the networks' responses (the
//! default) against the same estimate at their mean leverage.
//! Data: the synthetic paper-grid campaign (δ_rex network, 229 training rows).
use criterion::{criterion_group, criterion_main, Criterion};
use gyrowheel_gaann::ga::PopulationEvaluator;
use gyrowheel_gaann::mlp::{nguyen_widrow, population_mse_reference};
use gyrowheel_gaann::trainbr::{jtj_lower_faer, Trainbr};
use gyrowheel_gaann::*;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn setup() -> (Dataset, Split, MappedSet) {
    let d = synthetic_campaign().dataset(0);
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(derive_seed(1, SPLIT_STREAM));
    let split = Split::random(d.n_rows(), &SplitRatios::default(), &mut rng).unwrap();
    let im: Vec<_> = d.inputs.iter().map(|c| fit_minmax(c)).collect();
    let tm = fit_minmax(&d.target);
    let set = MappedSet::new(&d, &split.train, &im, &tm);
    (d, split, set)
}

fn benches(c: &mut Criterion) {
    let (d, split, set) = setup();
    assert_eq!(set.n, 229);
    let l = Layout::new(3, 10);
    let np = l.n_params();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(5);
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
        c.bench_function(
            &format!("ga_generation_fitness_batched_{threads}thread"),
            |b| pool.install(|| b.iter(|| ev.evaluate(black_box(&pop), &mut mse))),
        );
    }
    c.bench_function("ga_generation_fitness_reference", |b| {
        b.iter(|| population_mse_reference(&l, black_box(&pop), &set))
    });

    let x0 = nguyen_widrow(&l, &mut rng);
    let s = TrainbrSettings::default();
    let mut br = Trainbr::new(l, &set, &s, &x0);
    // Warm into the typical regime (a few hundred epochs in).
    for _ in 0..300 {
        br.epoch();
    }
    c.bench_function("trainbr_epoch", |b| {
        b.iter(|| {
            if br.epoch().is_some() {
                br.reset(&x0);
            }
        })
    });
    let mut jac = gyrowheel_gaann::simd::AlignedBuf::zeros(br.jacobian().len());
    jac.copy_from_slice(br.jacobian());
    let ld = br.jacobian_ld();
    let mut jtj = vec![0.0; np * np];
    c.bench_function("trainbr_jtj_lower_229x51_tiled", |b| {
        b.iter(|| gyrowheel_gaann::dense::jtj_lower(black_box(&jac), ld, np, &mut jtj))
    });
    c.bench_function("trainbr_jtj_lower_229x51_faer", |b| {
        b.iter(|| jtj_lower_faer(black_box(&jac), ld, np, &mut jtj))
    });

    let mut g = c.benchmark_group("whole_network");
    g.sample_size(10);
    let checked = TrainSettings::default().check().unwrap();
    g.bench_function("train_network_ga_paper_settings_1thread", |b| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| b.iter(|| fit_network(&checked, &d, &split, 3, 0, &Silent).unwrap()))
    });
    g.finish();

    // The accuracy estimate of one trained model (four reduced networks).
    let campaign = synthetic_campaign();
    let mut rs = TrainSettings::default();
    rs.ga.population = 20;
    rs.ga.generations = 4;
    rs.trainbr.epochs = 60;
    let model = train_paper_model_full(&campaign, &rs.check().unwrap(), 3, &Silent).unwrap();
    let at_probes: Vec<[f64; 4]> = accuracy::probes(&campaign)
        .into_iter()
        .map(|x| {
            std::array::from_fn(|k| predict_target(&model.networks[k], &model.baselines[k], k, x))
        })
        .collect();
    let mut g = c.benchmark_group("accuracy_estimate");
    g.sample_size(10);
    g.bench_function("responses_default", |b| {
        b.iter(|| estimate_accuracy(black_box(&campaign), &model, &rs).unwrap())
    });
    g.bench_function("mean_leverage", |b| {
        b.iter(|| {
            estimate_accuracy_at_probes(
                black_box(&campaign),
                &at_probes,
                Some(accuracy::smoothing_of(&model)),
                None,
                &rs,
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(gaann, benches);
criterion_main!(gaann);
