//! A synthetic but realistic model, in code, for tests, benches and examples: the
//! paper's shapes (3 inputs, `n_h` hidden neurons, the Section 4.3.2 grid as input
//! ranges and envelope) with pseudo-random weights. Not a trained model.
use crate::model::{
    Envelope, Metrics, MinMax, Network, PaperModel, Training, FORMAT_VERSION, KIND_PAPER,
};

/// 4° in rad: the largest tilt of the paper's grid.
pub const PAPER_TILT_MAX: f64 = 4.0 * core::f64::consts::PI / 180.0;
/// The paper's spin-rate range, rad/s.
pub const PAPER_SPIN: (f64, f64) = (133.52, 180.64);

struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn network(rng: &mut SplitMix, name: &str, n_hidden: usize, target: MinMax) -> Network {
    let input_map = vec![
        MinMax {
            xmin: 0.0,
            xmax: PAPER_TILT_MAX,
        },
        MinMax {
            xmin: 0.0,
            xmax: PAPER_TILT_MAX,
        },
        MinMax {
            xmin: PAPER_SPIN.0,
            xmax: PAPER_SPIN.1,
        },
    ];
    Network {
        name: name.to_string(),
        n_inputs: 3,
        n_hidden,
        input_map,
        target_map: target,
        w1: (0..3 * n_hidden).map(|_| rng.uniform(-2.0, 2.0)).collect(),
        b1: (0..n_hidden).map(|_| rng.uniform(-2.0, 2.0)).collect(),
        w2: (0..n_hidden).map(|_| rng.uniform(-0.6, 0.6)).collect(),
        b2: rng.uniform(-0.2, 0.2),
        baseline: Vec::new(),
        metrics: Metrics::default(),
        training: Training {
            init: "synthetic".into(),
            seed: 0,
            ..Training::default()
        },
    }
}

/// A model of kind `paper-eq28` with pseudo-random weights from `seed`, `n_hidden`
/// neurons per network (the paper has 10), input ranges and envelope of the paper's
/// grid (tilt 0–4°, λ 0–90°, ωs 133.52–180.64 rad/s) and plausible target ranges.
pub fn synthetic_model(seed: u64, n_hidden: usize) -> PaperModel {
    let mut rng = SplitMix(seed);
    let d = MinMax {
        xmin: -4.0e-4,
        xmax: 4.0e-4,
    };
    let k = MinMax {
        xmin: 0.018,
        xmax: 0.026,
    };
    PaperModel {
        format_version: FORMAT_VERSION,
        kind: KIND_PAPER.to_string(),
        producer: "gyrowheel-estimator synthetic".into(),
        seed,
        settings: Default::default(),
        data: String::new(),
        split_rows: None,
        envelope: Envelope {
            tilt_max: PAPER_TILT_MAX,
            spin_min: PAPER_SPIN.0,
            spin_max: PAPER_SPIN.1,
            lambda_min: 0.0,
            lambda_max: core::f64::consts::FRAC_PI_2,
        },
        delta_rex: network(&mut rng, "delta_rex", n_hidden, d),
        delta_rey: network(&mut rng, "delta_rey", n_hidden, d),
        k_tx: network(&mut rng, "k_tx", n_hidden, k),
        k_ty: network(&mut rng, "k_ty", n_hidden, k),
        accuracy: None,
    }
}
