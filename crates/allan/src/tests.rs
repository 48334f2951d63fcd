//! The Allan deviation against hand-computed values, a direct reference, NIST's
//! published test data, and synthetic series with closed-form Allan deviations.
use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};

fn fixed(noise: NoiseType, clusters: ClusterTimes, confidence: f64) -> AllanSettings {
    AllanSettings {
        clusters,
        confidence,
        noise: NoiseModel::Fixed(noise),
    }
}

fn white(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            sigma * z
        })
        .collect::<Vec<f64>>()
}

/// A discrete rate random walk: Ω_k = Ω_{k−1} + K √τ0 w_k.
fn random_walk(n: usize, k: f64, tau0: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let mut w = 0.0;
    (0..n)
        .map(|_| {
            let z: f64 = StandardNormal.sample(&mut rng);
            w += k * tau0.sqrt() * z;
            w
        })
        .collect()
}

/// σ² from block means, directly: for every start i, the mean of m samples there and
/// the mean of the next m; half the mean square of their difference. O(n m).
fn reference_avar(rate: &[f64], m: usize) -> f64 {
    let n = rate.len();
    let mut s = 0.0;
    let mut count = 0usize;
    for i in 0..=(n - 2 * m) {
        let a: f64 = rate[i..i + m].iter().sum::<f64>() / m as f64;
        let b: f64 = rate[i + m..i + 2 * m].iter().sum::<f64>() / m as f64;
        s += (b - a) * (b - a);
        count += 1;
    }
    0.5 * s / count as f64
}

#[test]
fn chi_square_quantiles_match_closed_forms_and_tables() {
    // ν = 2 is the exponential distribution of mean 2: x_p = −2 ln(1 − p).
    for &p in &[1e-4f64, 0.025, 0.1587, 0.5, 0.8413, 0.975, 0.9999] {
        let exact = -2.0 * (1.0 - p).ln();
        let q = chi2_quantile(p, 2.0);
        assert!((q / exact - 1.0).abs() < 1e-10, "p {p}: {q} vs {exact}");
    }
    // ν = 1: x_p = z²_{(1+p)/2}; at p = 0.95 it is 1.959963985² = 3.841458821.
    assert!((chi2_quantile(0.95, 1.0) / 3.841_458_820_694_124 - 1.0).abs() < 1e-9);
    // Table values (Abramowitz and Stegun, Table 26.8).
    for &(p, nu, x) in &[
        (0.025, 10.0, 3.246_97),
        (0.975, 10.0, 20.4832),
        (0.025, 100.0, 74.2219),
        (0.975, 100.0, 129.561),
        (0.005, 30.0, 13.7867),
        (0.995, 30.0, 53.6720),
    ] {
        let q = chi2_quantile(p, nu);
        assert!((q / x - 1.0).abs() < 2e-5, "χ²({p}, {nu}) = {q}, table {x}");
    }
    // Large ν: the normal limit (ν + z √(2ν)) to O(1).
    let q = chi2_quantile(0.975, 1e6);
    assert!((q - (1e6 + 1.959_964 * (2e6f64).sqrt())).abs() < 3.0, "{q}");
}

#[test]
fn tiny_series_by_hand() {
    // Ω = 1, 2, 4, 3, 5 (τ0 = 1 s). m = 1: differences 1, 2, −1, 2 → σ² = ½·10/4 = 1.25.
    // m = 2: overlapping pair means 1.5, 3, 3.5, 4; differences at lag 2: 2, 1 →
    // σ² = ½·5/2 = 1.25.
    let r = [1.0, 2.0, 4.0, 3.0, 5.0];
    let a = overlapping(
        &r,
        1.0,
        &fixed(
            NoiseType::WhiteRate,
            ClusterTimes::Factors(vec![1, 2]),
            0.683,
        ),
    )
    .unwrap();
    assert_eq!(a.points.len(), 2);
    for p in &a.points {
        assert!((p.sigma * p.sigma - 1.25).abs() < 1e-14, "{p:?}");
        assert!(p.lower < p.sigma && p.sigma < p.upper);
    }
    assert_eq!(a.points[0].terms, 4);
    assert_eq!(a.points[1].terms, 2);
    // τ0 scales τ and leaves σ (a rate) alone.
    let b = overlapping(
        &r,
        0.5,
        &fixed(NoiseType::WhiteRate, ClusterTimes::Factors(vec![2]), 0.683),
    )
    .unwrap();
    assert!((b.points[0].sigma - a.points[1].sigma).abs() < 1e-14);
    assert_eq!(b.points[0].tau, 1.0);
}

#[test]
fn angle_formula_equals_the_direct_block_means() {
    // A bias, a drift and noise; every m up to n/2.
    let mut r = white(301, 0.3, 5);
    for (k, v) in r.iter_mut().enumerate() {
        *v += 7.0 + 1e-3 * k as f64;
    }
    let ms: Vec<usize> = (1..=150).collect();
    let a = overlapping(
        &r,
        0.01,
        &fixed(NoiseType::WhiteRate, ClusterTimes::Factors(ms), 0.95),
    )
    .unwrap();
    for p in &a.points {
        let refv = reference_avar(&r, p.m);
        assert!(
            (p.sigma * p.sigma / refv - 1.0).abs() < 1e-10,
            "m {}: {} vs {}",
            p.m,
            p.sigma * p.sigma,
            refv
        );
    }
}

#[test]
fn nist_sp1065_test_data() {
    // NIST SP 1065 p. 108: 1000 frequency values from the generator
    // n_{i+1} = 16807 n_i mod 2147483647, n_1 = 1234567890, divided by 2147483647;
    // published overlapping ADEV at τ = 1, 10, 100 (τ0 = 1) to 7 digits.
    let mut v = Vec::with_capacity(1000);
    let mut s: u64 = 1_234_567_890;
    for _ in 0..1000 {
        v.push(s as f64 / 2_147_483_647.0);
        s = (16807 * s) % 2_147_483_647;
    }
    let a = overlapping(
        &v,
        1.0,
        &fixed(
            NoiseType::WhiteRate,
            ClusterTimes::Factors(vec![1, 10, 100]),
            0.683,
        ),
    )
    .unwrap();
    for (p, want) in a
        .points
        .iter()
        .zip([2.922319e-01, 9.159953e-02, 3.241343e-02])
    {
        assert!(
            (p.sigma / want - 1.0).abs() < 5e-7,
            "τ {}: {} vs {want}",
            p.tau,
            p.sigma
        );
    }
}

/// Every point inside its interval at the per-point level 1 − 0.05/k (Bonferroni: the
/// family of k points at 95 %).
fn family_within(
    rate: &[f64],
    tau0: f64,
    noise: NoiseType,
    theory: &dyn Fn(usize) -> f64,
) -> AllanDeviation {
    let k = factors(&ClusterTimes::Octave, rate.len(), tau0)
        .unwrap()
        .len();
    let a = overlapping(
        rate,
        tau0,
        &fixed(noise, ClusterTimes::Octave, 1.0 - 0.05 / k as f64),
    )
    .unwrap();
    for p in &a.points {
        let t = theory(p.m);
        assert!(
            p.lower <= t && t <= p.upper,
            "τ {} s: theory {t:e} outside [{:e}, {:e}] (σ {:e}, edf {:.1})",
            p.tau,
            p.lower,
            p.upper,
            p.sigma,
            p.edf
        );
    }
    a
}

#[test]
fn white_rate_noise_gives_n_over_root_tau() {
    // σ per sample 1e-3 rad/s at τ0 = 0.01 s: N = σ √τ0 = 1e-4 rad/√s, and the
    // Allan variance of m-sample means of white samples is exactly σ²/m = N²/τ.
    let (tau0, sigma) = (0.01, 1e-3);
    let n_arw = sigma * f64::sqrt(tau0);
    let r = white(1 << 17, sigma, 2017);
    family_within(&r, tau0, NoiseType::WhiteRate, &|m| {
        n_arw / (m as f64 * tau0).sqrt()
    });
    // Read off with the automatic noise model.
    let a = overlapping(&r, tau0, &AllanSettings::default()).unwrap();
    let auto_white = a
        .points
        .iter()
        .filter(|p| p.noise == NoiseType::WhiteRate)
        .count();
    assert!(
        auto_white * 10 >= a.points.len() * 7,
        "{auto_white} of {}",
        a.points.len()
    );
    let t = read_terms(&a).unwrap();
    assert_eq!(t.arw.reading, Reading::Estimate);
    assert!(t.arw.lower <= n_arw && n_arw <= t.arw.upper, "{:?}", t.arw);
    // Read at τ = 1.28 s (m = 128 of 2^17: EDF ≈ 680, about ±5 % at 95 %).
    assert_eq!(t.arw.tau, 1.28);
    assert!(t.arw.upper / t.arw.lower < 1.12, "{:?}", t.arw);
    // Neither a flat region nor a +1/2 slope: bounds only, both above nothing at all.
    assert_eq!(t.rrw.reading, Reading::UpperBound);
    assert_eq!(t.bias_instability.reading, Reading::UpperBound);
    assert!(t.rrw.value > 0.0 && t.bias_instability.value > 0.0);
}

#[test]
fn rate_random_walk_gives_k_root_tau_over_three() {
    // The discrete walk: σ²(m τ0) = K² τ0 (2m² + 1)/(6m) = K² τ/3 · (1 + 1/(2m²)).
    let (tau0, k) = (0.01, 1e-5);
    let r = random_walk(1 << 16, k, tau0, 7);
    let theory = |m: usize| {
        let m = m as f64;
        (k * k * tau0 * (2.0 * m * m + 1.0) / (6.0 * m)).sqrt()
    };
    family_within(&r, tau0, NoiseType::RandomWalkRate, &theory);
    let a = overlapping(&r, tau0, &AllanSettings::default()).unwrap();
    let t = read_terms(&a).unwrap();
    assert_eq!(t.rrw.reading, Reading::Estimate);
    // Read near τ = 3 s (m = 256); the discrete factor (1 + 1/(2m²)) is kept anyway.
    assert_eq!(t.rrw.tau, 2.56);
    let m = t.rrw.tau / tau0;
    let kd = k * (1.0 + 1.0 / (2.0 * m * m)).sqrt();
    assert!(
        t.rrw.lower <= kd && kd <= t.rrw.upper,
        "{:?} vs {kd}",
        t.rrw
    );
}

#[test]
fn sinusoid_matches_its_closed_form() {
    // Ω = A sin(2π f0 t + φ): block means carry D = sin(mωτ0/2)/(m sin(ωτ0/2)), so
    // σ²(τ) = A² D² sin²(πf0τ), up to the phase average (1/T) Σ cos 2ψ_j, which is at
    // most 1/(T |sin ωτ0|) relative. Continuous limit: σ = A sin²(πf0τ)/(πf0τ).
    let (tau0, f0, amp) = (0.01, 0.37, 2e-4);
    let w = std::f64::consts::TAU * f0;
    let n = 1 << 17;
    let r: Vec<f64> = (0..n)
        .map(|k| amp * (w * k as f64 * tau0 + 0.3).sin())
        .collect();
    let a = overlapping(
        &r,
        tau0,
        &fixed(NoiseType::WhiteRate, ClusterTimes::Octave, 0.95),
    )
    .unwrap();
    for p in &a.points {
        let m = p.m as f64;
        let d = (m * w * tau0 / 2.0).sin() / (m * (w * tau0 / 2.0).sin());
        let th = amp * amp * d * d * (w * p.tau / 2.0).sin().powi(2);
        let tol = th / (p.terms as f64 * (w * tau0).sin().abs()) + 1e-15 * amp * amp;
        assert!(
            (p.sigma * p.sigma - th).abs() <= tol,
            "τ {}: σ² {:e} vs {th:e} (tol {tol:e})",
            p.tau,
            p.sigma * p.sigma
        );
        // The continuous form (IEEE 952 Annex C) to within the sampling: D differs
        // from sin(x)/x by O((ωτ0)²).
        let x = std::f64::consts::PI * f0 * p.tau;
        let cont = amp * x.sin().powi(2) / x;
        assert!(
            (p.sigma - cont).abs() <= 2e-3 * amp + tol.sqrt(),
            "τ {}: {} vs {cont}",
            p.tau,
            p.sigma
        );
    }
    // The first peak is near τ ≈ 0.371/f0 with σ ≈ 0.7246 A.
    let peak = a.points.iter().map(|p| p.sigma).fold(0.0, f64::max);
    assert!(peak < 0.7247 * amp, "{peak}");
}

/// The fraction of `trials` series whose 95 % interval at m covers the truth.
fn coverage(
    gen: &dyn Fn(u64) -> Vec<f64>,
    tau0: f64,
    noise: NoiseType,
    ms: &[usize],
    theory: &dyn Fn(usize) -> f64,
    trials: u64,
) -> Vec<f64> {
    let mut hit = vec![0usize; ms.len()];
    for s in 0..trials {
        let r = gen(1000 + s);
        let a = overlapping(
            &r,
            tau0,
            &fixed(noise, ClusterTimes::Factors(ms.to_vec()), 0.95),
        )
        .unwrap();
        for (i, p) in a.points.iter().enumerate() {
            let t = theory(p.m);
            if p.lower <= t && t <= p.upper {
                hit[i] += 1;
            }
        }
    }
    let c: Vec<f64> = hit.iter().map(|&h| h as f64 / trials as f64).collect();
    eprintln!("{} coverage at m = {ms:?}: {c:?}", noise.name());
    c
}

#[test]
fn intervals_cover_the_truth_95_percent_of_the_time() {
    // 600 series each; a binomial 95 % coverage has a standard error of 0.9 %, so the
    // bounds 0.92–0.98 are > 3 standard errors wide. The EDF formulas are empirical
    // fits: their coverage is what they are for.
    let trials = 600;
    let tau0 = 0.1;
    let c = coverage(
        &|s| white(2048, 1.0, s),
        tau0,
        NoiseType::WhiteRate,
        &[1, 4, 16, 64, 256],
        &|m| (1.0 / m as f64).sqrt(),
        trials,
    );
    for (m, v) in [1, 4, 16, 64, 256].iter().zip(&c) {
        assert!((0.92..=0.98).contains(v), "white, m {m}: coverage {v}");
    }
    let c = coverage(
        &|s| random_walk(2048, 1.0, tau0, s),
        tau0,
        NoiseType::RandomWalkRate,
        &[2, 8, 32, 128],
        &|m| {
            let m = m as f64;
            (tau0 * (2.0 * m * m + 1.0) / (6.0 * m)).sqrt()
        },
        trials,
    );
    for (m, v) in [2, 8, 32, 128].iter().zip(&c) {
        assert!(
            (0.92..=0.98).contains(v),
            "random walk, m {m}: coverage {v}"
        );
    }
}

#[test]
fn cluster_times() {
    assert_eq!(
        factors(&ClusterTimes::Octave, 20, 1.0).unwrap(),
        vec![1, 2, 4, 8]
    );
    assert_eq!(
        factors(&ClusterTimes::PerDecade(3), 100, 1.0).unwrap(),
        vec![1, 2, 5, 10, 22, 46]
    );
    assert_eq!(
        factors(&ClusterTimes::Seconds(vec![0.3, 0.1, 0.31]), 100, 0.1).unwrap(),
        vec![1, 3]
    );
    assert!(matches!(
        factors(&ClusterTimes::Factors(vec![0]), 100, 1.0),
        Err(AllanError::ClusterTime { .. })
    ));
    assert!(matches!(
        factors(&ClusterTimes::Seconds(vec![60.0]), 100, 1.0),
        Err(AllanError::ClusterTime { .. })
    ));
}

#[test]
fn bad_input_is_a_typed_error() {
    let s = AllanSettings::default();
    assert_eq!(
        overlapping(&[1.0], 1.0, &s),
        Err(AllanError::TooShort { n: 1, min: 2 })
    );
    assert!(matches!(
        overlapping(&[1.0, f64::NAN, 2.0], 1.0, &s),
        Err(AllanError::NonFinite { index: 1, .. })
    ));
    assert_eq!(
        overlapping(&[1.0, 2.0], 0.0, &s),
        Err(AllanError::SamplePeriod(0.0))
    );
    assert_eq!(
        overlapping(
            &[1.0, 2.0],
            1.0,
            &AllanSettings {
                confidence: 1.0,
                ..AllanSettings::default()
            }
        ),
        Err(AllanError::Confidence(1.0))
    );
}

#[test]
fn edf_formulas_at_known_points() {
    // White FM at m = 1 for large N: (3(N−1)/2 − 2) · 4/9 ≈ 2N/3.
    let e = NoiseType::WhiteRate.edf(100_001, 1);
    assert!((e / (2.0 * 100_000.0 / 3.0) - 1.0).abs() < 1e-3, "{e}");
    // Random-walk FM at m = 1: (N−2)((N−1)² − 3(N−1) + 4)/(N−3)² ≈ N.
    let e = NoiseType::RandomWalkRate.edf(10_001, 1);
    assert!((e / 10_000.0 - 1.0).abs() < 1e-3, "{e}");
    // Never below one, even at the last cluster time.
    for t in [
        NoiseType::WhiteAngle,
        NoiseType::FlickerAngle,
        NoiseType::WhiteRate,
        NoiseType::FlickerRate,
        NoiseType::RandomWalkRate,
    ] {
        assert!(t.edf(101, 50) >= 1.0);
        assert_eq!(NoiseType::from_slope(t.slope()).slope(), t.slope());
    }
}

#[test]
fn white_noise_and_a_walk_are_separated() {
    // N = 1e-4 rad/√s and K with the crossover √3 N/K at 30 s, τ0 = 0.1 s: the walk is
    // read where white noise still adds (τc/τ)² to σ²; the separation removes it.
    let (tau0, n_arw) = (0.1f64, 1e-4f64);
    let k = 3f64.sqrt() * n_arw / 30.0;
    let w = white(1 << 17, n_arw / tau0.sqrt(), 21);
    let rw = random_walk(1 << 17, k, tau0, 22);
    let r: Vec<f64> = w.iter().zip(&rw).map(|(a, b)| a + b).collect();
    let a = overlapping(&r, tau0, &AllanSettings::default()).unwrap();
    let t = read_terms(&a).unwrap();
    assert_eq!(t.arw.reading, Reading::Estimate);
    assert_eq!(t.rrw.reading, Reading::Estimate);
    assert!(t.arw.lower <= n_arw && n_arw <= t.arw.upper, "{:?}", t.arw);
    assert!(t.rrw.lower <= k && k <= t.rrw.upper, "{:?} vs {k}", t.rrw);
    // Without the separation the walk's point alone overstates K by √(1 + (τc/τ)²).
    let p = a.points.iter().find(|p| p.tau == t.rrw.tau).unwrap();
    let raw = p.sigma * (3.0 / p.tau).sqrt();
    assert!(raw > t.rrw.value, "{raw} vs {:?}", t.rrw);
}
