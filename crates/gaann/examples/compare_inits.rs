//! GA vs random (Nguyen–Widrow) vs memetic initialization on the synthetic campaign,
//! paper settings (Tables 3–4), several seeds. Reports per network the test-split
//! MSE (mapped, Table 5 units), the MSE at random operating conditions off the
//! training grid (mapped with the network's target map), and the time.
//!
//! `cargo run --release -p gyrowheel-gaann --example compare_inits -- [seeds] [inits] [epochs]`
use gyrowheel_gaann::*;
use rand::{Rng, SeedableRng};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n_seeds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let inits: Vec<Init> = args
        .get(2)
        .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![Init::Ga, Init::Random, Init::Memetic]);
    let epochs: Option<u64> = args.get(3).and_then(|s| s.parse().ok());
    let data = synthetic_campaign();
    // Off-grid operating conditions inside the envelope.
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(99);
    let off: Vec<(f64, f64, f64)> = (0..500)
        .map(|_| {
            let phi = rng.random_range(0.0..4.0f64).to_radians();
            let lam = rng.random_range(0.0..90.0f64).to_radians();
            (
                phi * lam.cos(),
                phi * lam.sin(),
                rng.random_range(133.52..180.64),
            )
        })
        .collect();
    let paper = [1.5940e-8, 1.0707e-8, 7.4277e-10, 1.2611e-9];
    println!("init    seed net        train_mse   test_mse    offgrid_mse  paper_test  epochs stop      init_mse    seconds");
    for init in inits {
        let mut s = TrainSettings {
            init,
            ..TrainSettings::default()
        };
        if let Some(e) = epochs {
            s.trainbr.epochs = e;
        }
        let mut sum_off = [0.0f64; 4];
        let mut wins = [0usize; 4];
        let mut secs = 0.0;
        for seed in 0..n_seeds {
            let t0 = std::time::Instant::now();
            let t = train_paper_model_full(&data, &s.check().expect("settings"), seed, &Silent)
                .expect("training");
            secs += t0.elapsed().as_secs_f64();
            for (k, net) in t.networks.iter().enumerate() {
                let tm = net.target_map;
                let half = (tm.xmax - tm.xmin) / 2.0;
                let mut sse = 0.0;
                for &(px, py, ws) in &off {
                    let y = net.predict(&[px, py, ws]);
                    let truth = synthetic_point(px, py, ws)[k];
                    sse += ((y - truth) / half).powi(2);
                }
                let off_mse = sse / off.len() as f64;
                sum_off[k] += off_mse.ln();
                if off_mse <= paper[k] {
                    wins[k] += 1;
                }
                let m = net.metrics.mse_mapped;
                println!(
                    "{:<7} {:>4} {:<10} {:>10.3e} {:>10.3e} {:>12.3e} {:>10.3e} {:>6} {:<9} {:>10.3e} {:>8.2}",
                    init.as_str(),
                    seed,
                    TARGETS[k],
                    m.train,
                    m.test,
                    off_mse,
                    paper[k],
                    net.training.epochs_run,
                    net.training.stop_reason,
                    net.initial_mse,
                    net.training.seconds
                );
            }
        }
        println!(
            "SUMMARY {:<7}: geometric-mean off-grid MSE {:?}; seeds at/below paper test MSE {:?} of {}; wall {:.2} s/model",
            init.as_str(),
            sum_off.map(|v| format!("{:.2e}", (v / n_seeds as f64).exp())),
            wins,
            n_seeds,
            secs / n_seeds as f64
        );
    }
}
