//! Units about a unit: the deviations of the Monte Carlo's units (each of the 11
//! parameters of [`Deviation`] uniform within ±d of its value), drawn from one named
//! stream. Used by the Monte Carlo and by the datasheet's unit-to-unit spread.
use crate::kit::seeds::Stream;
use gyrowheel_dynamics::Deviation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;

/// Draws the deviations of `n` units serially (field order of [`Deviation`]).
pub fn draw_deviations(n: usize, d: f64, seed: u64) -> Vec<Deviation> {
    let mut rng = ChaCha12Rng::seed_from_u64(Stream::MonteCarloDeviations.seed(seed));
    let mut u = || d * (2.0 * rng.random::<f64>() - 1.0);
    (0..n)
        .map(|_| Deviation {
            i_rt: u(),
            i_rs: u(),
            i_gt: u(),
            i_gs: u(),
            i_mt: u(),
            i_mz: u(),
            k_x: u(),
            k_y: u(),
            c_g: u(),
            k_c0: u(),
            kappa: u(),
        })
        .collect()
}
