//! The genetic algorithm of Fig. 6 / Table 3, with batched population fitness.
//!
//! * Real coding; a chromosome is the parameter vector x in the gene order of
//!   [`crate::mlp`] (w1 hidden-major, b1, w2, b2).
//! * Initial population: genes uniform in [−init_range, init_range].
//! * Fitness: 1/MSE (Eq. 22) on the training rows, mapped units.
//! * Each generation: roulette-wheel selection of `population` parents (probability
//!   ∝ fitness, with replacement); consecutive parents are paired and, with
//!   probability `crossover`, replaced by a whole-arithmetic crossover
//!   c₁ = r·a + (1−r)·b, c₂ = (1−r)·a + r·b, one r ~ U(0, 1) per pair; then every
//!   gene mutates with probability `mutation` by adding N(0, mutation_sigma²);
//!   finally the `elitism` best chromosomes of the previous generation replace the
//!   first children unchanged (elitism 1: the best is never lost).
//! * Stop after `generations` generations; the best chromosome ever seen is returned.
//!
//! All random numbers are drawn serially from the one RNG passed in; only fitness
//! evaluation runs in parallel, in fixed blocks of [`BLOCK`] chromosomes, so the
//! result does not depend on the number of threads.
use crate::data::MappedSet;
use crate::mlp::Layout;
use crate::settings::{GaSettings, MemeticSettings, TrainbrSettings};
use crate::simd::multiversion;
use faer::{Accum, MatMut, MatRef, Par};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Chromosomes per batched block (a fixed size keeps results thread-count independent).
pub const BLOCK: usize = 10;

struct BlockBuf {
    /// (n_i + 1) × (BLOCK·n_h), column-major: column p·n_h + j = (¹W_{·,j}, ¹b_j) of chromosome p.
    w: Vec<f64>,
    /// n × (BLOCK·n_h), column-major hidden pre-activations, then activations.
    h: Vec<f64>,
    /// n outputs.
    y: Vec<f64>,
}

/// Batched MSE of a whole population on one mapped set. The first layer of a block of
/// chromosomes is one faer product H = Ũ·W̃ (n × (n_i+1)) × ((n_i+1) × B·n_h), with Ũ
/// the inputs plus a column of ones and W̃ the stacked hidden weights and biases
/// (the transpose of the (B·n_h × (n_i+1)) × ((n_i+1) × n) form, so that each hidden
/// unit's activations over the samples are contiguous); then the output layer as
/// axpys with the vectorized tanh fused in (one pass over H). Blocks run in parallel with rayon, each product
/// with `Par::Seq`. Workspaces are preallocated and reused (no allocation per call).
pub struct PopulationEvaluator<'a> {
    layout: Layout,
    set: &'a MappedSet,
    /// n × (n_i + 1), column-major, last column ones.
    uaug: Vec<f64>,
    bufs: Vec<BlockBuf>,
}

impl<'a> PopulationEvaluator<'a> {
    /// An evaluator of populations of up to `population` chromosomes of networks
    /// shaped `layout`, on the mapped set `set` (its workspaces allocated here, once).
    pub fn new(layout: Layout, set: &'a MappedSet, population: usize) -> Self {
        let n = set.n;
        let ni = layout.n_inputs;
        let mut uaug = vec![1.0; n * (ni + 1)];
        uaug[..n * ni].copy_from_slice(&set.u[..n * ni]);
        let n_blocks = population.div_ceil(BLOCK);
        let cols = BLOCK * layout.n_hidden;
        let bufs = (0..n_blocks)
            .map(|_| BlockBuf {
                w: vec![0.0; (ni + 1) * cols],
                h: vec![0.0; n * cols],
                y: vec![0.0; n],
            })
            .collect();
        PopulationEvaluator {
            layout,
            set,
            uaug,
            bufs,
        }
    }

    /// `mse[p]` ← MSE of chromosome p of `pop` (chromosome-major, N genes each).
    pub fn evaluate(&mut self, pop: &[f64], mse: &mut [f64]) {
        let np = self.layout.n_params();
        let p = pop.len() / np;
        let n_blocks = p.div_ceil(BLOCK);
        while self.bufs.len() < n_blocks {
            let cols = BLOCK * self.layout.n_hidden;
            self.bufs.push(BlockBuf {
                w: vec![0.0; (self.layout.n_inputs + 1) * cols],
                h: vec![0.0; self.set.n * cols],
                y: vec![0.0; self.set.n],
            });
        }
        let (layout, set, uaug) = (self.layout, self.set, &self.uaug);
        pop[..p * np]
            .par_chunks(BLOCK * np)
            .zip(mse[..p].par_chunks_mut(BLOCK))
            .zip(self.bufs[..n_blocks].par_iter_mut())
            .for_each(|((chroms, out), buf)| eval_block(&layout, set, uaug, chroms, out, buf));
    }
}

fn eval_block(
    layout: &Layout,
    set: &MappedSet,
    uaug: &[f64],
    chroms: &[f64],
    out: &mut [f64],
    buf: &mut BlockBuf,
) {
    let (ni, nh, n) = (layout.n_inputs, layout.n_hidden, set.n);
    let np = layout.n_params();
    let b = chroms.len() / np;
    let cols = b * nh;
    for (p, x) in chroms.chunks_exact(np).enumerate() {
        for j in 0..nh {
            let c = p * nh + j;
            let w = &mut buf.w[c * (ni + 1)..(c + 1) * (ni + 1)];
            w[..ni].copy_from_slice(&x[j * ni..(j + 1) * ni]);
            w[ni] = x[layout.b1(j)];
        }
    }
    {
        let lhs = MatRef::from_column_major_slice(uaug, n, ni + 1);
        let rhs = MatRef::from_column_major_slice(&buf.w[..(ni + 1) * cols], ni + 1, cols);
        let dst = MatMut::from_column_major_slice_mut(&mut buf.h[..n * cols], n, cols);
        faer::linalg::matmul::matmul(dst, Accum::Replace, lhs, rhs, 1.0, Par::Seq);
    }
    for (p, x) in chroms.chunks_exact(np).enumerate() {
        let w2 = &x[layout.w2(0)..layout.w2(0) + nh];
        let hp = &buf.h[p * nh * n..(p + 1) * nh * n];
        out[p] = output_sse(w2, x[layout.b2()], hp, &set.t, &mut buf.y) / n as f64;
    }
}

/// y = ²b + Σ_j ²W_j tanh(a_j) over the samples from the pre-activations a_j
/// (tanh fused into the axpy, one pass over H); returns Σ (t − y)².
fn output_sse(w2: &[f64], b2: f64, h: &[f64], t: &[f64], y: &mut [f64]) -> f64 {
    let n = t.len();
    let y = &mut y[..n];
    y.fill(b2);
    for (j, &w) in w2.iter().enumerate() {
        crate::simd::tanh_axpy(w, &h[j * n..(j + 1) * n], y);
    }
    sse(t, y)
}

multiversion! {
    fn sse(t: &[f64], y: &[f64]) -> f64 {
        crate::simd::sse8(t, y)
    }
}

/// One GA generation's statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerationRecord {
    /// The generation's index, from 0.
    pub generation: usize,
    /// The generation's best training MSE of Eq. (22), mapped units.
    pub best_mse: f64,
    /// The population's mean training MSE, mapped units.
    pub mean_mse: f64,
}

/// Result of a GA run.
#[derive(Debug, Clone, PartialEq)]
pub struct GaOutcome {
    /// Best chromosome ever seen (the initial weights given to trainbr).
    pub best: Vec<f64>,
    /// Its training MSE (mapped).
    pub best_mse: f64,
    /// Every generation's statistics, in order.
    pub history: Vec<GenerationRecord>,
}

/// Fitness 1/MSE, 0 for a non-finite MSE, capped for MSE = 0.
#[inline]
fn fitness(mse: f64) -> f64 {
    if mse.is_finite() {
        1.0 / mse.max(1e-300)
    } else {
        0.0
    }
}

/// Memetic evaluation: each chromosome gets `m.epochs` trainbr epochs first; with
/// `lamarckian` the trained weights are written back into the chromosome.
fn evaluate_memetic(
    layout: Layout,
    set: &MappedSet,
    br: &TrainbrSettings,
    m: &MemeticSettings,
    pop: &mut [f64],
    mse: &mut [f64],
) {
    let np = layout.n_params();
    let s = TrainbrSettings {
        epochs: m.epochs,
        return_best: false,
        ..*br
    };
    pop.par_chunks_mut(np)
        .zip(mse.par_iter_mut())
        .for_each_init(
            || None::<crate::trainbr::Trainbr<'_>>,
            |ws, (x, out)| {
                let t = match ws {
                    Some(t) => {
                        t.reset(x);
                        t
                    }
                    None => ws.insert(crate::trainbr::Trainbr::new(layout, set, &s, x)),
                };
                t.run(|_| {});
                *out = t.mse();
                if m.lamarckian {
                    x.copy_from_slice(t.x());
                }
            },
        );
}

/// Runs the GA on the training set. `memetic` switches on the memetic variant.
/// `on_generation` is called after every evaluated generation (0 = initial).
pub fn run_ga<R: Rng + ?Sized>(
    layout: Layout,
    set: &MappedSet,
    s: &GaSettings,
    memetic: Option<(&TrainbrSettings, &MemeticSettings)>,
    rng: &mut R,
    mut on_generation: impl FnMut(&GenerationRecord),
) -> GaOutcome {
    let np = layout.n_params();
    let p = s.population;
    let mut pop: Vec<f64> = (0..p * np)
        .map(|_| rng.random_range(-s.init_range..=s.init_range))
        .collect();
    let mut next = vec![0.0; p * np];
    let mut mse = vec![0.0; p];
    let mut eval = PopulationEvaluator::new(layout, set, p);
    let mut evaluate = |pop: &mut [f64], mse: &mut [f64]| match memetic {
        Some((br, m)) => evaluate_memetic(layout, set, br, m, pop, mse),
        None => eval.evaluate(pop, mse),
    };
    let mut best = vec![0.0; np];
    let mut best_mse = f64::INFINITY;
    let mut history = Vec::with_capacity(s.generations + 1);
    let mut order: Vec<usize> = (0..p).collect();
    let mut cum = vec![0.0; p];
    let mut parents = vec![0usize; p];
    for generation in 0..=s.generations {
        if generation > 0 {
            // Selection (roulette wheel on 1/MSE).
            let mut total = 0.0;
            for k in 0..p {
                total += fitness(mse[k]);
                cum[k] = total;
            }
            for slot in parents.iter_mut() {
                let u: f64 = rng.random::<f64>();
                *slot = if total > 0.0 && total.is_finite() {
                    let target = u * total;
                    cum.partition_point(|&c| c <= target).min(p - 1)
                } else {
                    ((u * p as f64) as usize).min(p - 1)
                };
            }
            for (k, &par) in parents.iter().enumerate() {
                next[k * np..(k + 1) * np].copy_from_slice(&pop[par * np..(par + 1) * np]);
            }
            // Crossover (whole arithmetic) on consecutive pairs.
            for q in 0..p / 2 {
                let u: f64 = rng.random::<f64>();
                if u < s.crossover {
                    let r: f64 = rng.random::<f64>();
                    let (a, b) = next[2 * q * np..(2 * q + 2) * np].split_at_mut(np);
                    for (ga, gb) in a.iter_mut().zip(b.iter_mut()) {
                        let (va, vb) = (*ga, *gb);
                        *ga = r * va + (1.0 - r) * vb;
                        *gb = (1.0 - r) * va + r * vb;
                    }
                }
            }
            // Mutation (gaussian, per gene).
            for g in next.iter_mut() {
                if rng.random::<f64>() < s.mutation {
                    let z: f64 = StandardNormal.sample(rng);
                    *g += s.mutation_sigma * z;
                }
            }
            // Elitism: the best of the previous generation survive unchanged.
            order.sort_by(|&a, &b| mse[a].total_cmp(&mse[b]).then(a.cmp(&b)));
            for (k, &src) in order.iter().take(s.elitism).enumerate() {
                next[k * np..(k + 1) * np].copy_from_slice(&pop[src * np..(src + 1) * np]);
            }
            std::mem::swap(&mut pop, &mut next);
            for o in order.iter_mut().enumerate() {
                *o.1 = o.0;
            }
        }
        evaluate(&mut pop, &mut mse);
        let mut gen_best = f64::INFINITY;
        let mut sum = 0.0;
        for k in 0..p {
            sum += mse[k];
            if mse[k] < gen_best {
                gen_best = mse[k];
            }
            if mse[k] < best_mse {
                best_mse = mse[k];
                best.copy_from_slice(&pop[k * np..(k + 1) * np]);
            }
        }
        let rec = GenerationRecord {
            generation,
            best_mse: gen_best,
            mean_mse: sum / p as f64,
        };
        on_generation(&rec);
        history.push(rec);
    }
    GaOutcome {
        best,
        best_mse,
        history,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::population_mse_reference;
    use rand::SeedableRng;

    fn toy(n: usize) -> MappedSet {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let u: Vec<f64> = (0..3 * n).map(|_| rng.random_range(-1.0..=1.0)).collect();
        let t = (0..n)
            .map(|s| (u[s] * 2.0).tanh() * 0.5 - u[n + s] * u[2 * n + s])
            .collect();
        MappedSet {
            n,
            n_inputs: 3,
            u,
            t,
        }
    }

    #[test]
    fn batched_equals_reference() {
        let set = toy(229);
        let l = Layout::new(3, 10);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // 103 chromosomes: a partial last block too; some large weights (saturated tanh).
        let pop: Vec<f64> = (0..103 * l.n_params())
            .map(|k| rng.random_range(-1.0..1.0) * if k % 7 == 0 { 8.0 } else { 1.0 })
            .collect();
        let reference = population_mse_reference(&l, &pop, &set);
        let mut ev = PopulationEvaluator::new(l, &set, 100);
        let mut got = vec![0.0; 103];
        ev.evaluate(&pop, &mut got);
        for (a, b) in reference.iter().zip(&got) {
            assert!((a - b).abs() <= 1e-13 * a.abs(), "{a} vs {b}");
        }
    }

    #[test]
    fn ga_improves_and_keeps_the_best() {
        let set = toy(100);
        let l = Layout::new(3, 6);
        let s = GaSettings {
            population: 30,
            generations: 15,
            ..Default::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let out = run_ga(l, &set, &s, None, &mut rng, |_| {});
        assert_eq!(out.history.len(), 16);
        // With elitism the generation best never gets worse.
        for w in out.history.windows(2) {
            assert!(w[1].best_mse <= w[0].best_mse);
        }
        assert!(out.history[15].best_mse < out.history[0].best_mse);
        let check = population_mse_reference(&l, &out.best, &set)[0];
        assert!((check - out.best_mse).abs() < 1e-12 * check);
    }
}
