//! Coverage of the 95 % intervals of the overlapping Allan deviation, counted over many
//! synthetic series of white rate noise, flicker rate noise and a rate random walk, at
//! every octave m up to n/2, against the exact expected σ² of each generator
//! ([`gyrowheel_allan::synth`]). docs/allan.md §2 quotes its output.
//!
//! `cargo run --release -p gyrowheel-allan --example coverage [SERIES [SAMPLES]]`
//! (default 2000 series of 1024 samples).
use gyrowheel_allan::{overlapping, synth, AllanSettings, ClusterTimes, NoiseModel, NoiseType};
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let series: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1024);
    let tau0 = 1.0;
    println!("{series} series of {n} samples; 95 % two-sided intervals");
    for (name, alpha, fixed) in [
        ("white rate", 0.0, NoiseType::WhiteRate),
        ("flicker rate", 1.0, NoiseType::FlickerRate),
        ("rate random walk", 2.0, NoiseType::RandomWalkRate),
    ] {
        let h = synth::kasdin(alpha, n);
        let mut ms = vec![];
        let mut m = 1;
        while m <= n / 2 {
            ms.push(m);
            m *= 2;
        }
        let truth: Vec<f64> = ms
            .iter()
            .map(|&m| synth::expected_avar(&h, n, m, tau0).sqrt())
            .collect();
        let mut hit_auto = vec![0u64; ms.len()];
        let mut hit_fixed = vec![0u64; ms.len()];
        let mut rng = ChaCha12Rng::seed_from_u64(0xA11A + alpha as u64);
        for _ in 0..series {
            let e: Vec<f64> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
            let r = synth::filter(&h, &e);
            for (noise, hit) in [
                (NoiseModel::Auto, &mut hit_auto),
                (NoiseModel::Fixed(fixed), &mut hit_fixed),
            ] {
                let s = AllanSettings {
                    clusters: ClusterTimes::Octave,
                    confidence: 0.95,
                    noise,
                };
                let a = overlapping(&r, tau0, &s).unwrap();
                for (i, p) in a.points.iter().enumerate() {
                    if p.lower <= truth[i] && truth[i] <= p.upper {
                        hit[i] += 1;
                    }
                }
            }
        }
        println!("{name}:");
        println!("  m      auto    fixed type");
        for (i, m) in ms.iter().enumerate() {
            println!(
                "  {m:<5}  {:.3}   {:.3}{}",
                hit_auto[i] as f64 / series as f64,
                hit_fixed[i] as f64 / series as f64,
                if 10 * m > n { "   (tail)" } else { "" }
            );
        }
    }
}
