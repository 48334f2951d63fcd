//! Units about a unit: the deviations of the Monte Carlo's units (each of the 11
//! parameters of [`Deviation`] uniform within ±d of its value), drawn from one named
//! stream. Used by the Monte Carlo and by the datasheet's unit-to-unit spread.
use crate::kit::seeds::Stream;
use gyrowheel_dynamics::Deviation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;

/// Draws the deviations of `n` units serially (field order of [`Deviation`]).
///
/// ```
/// use gyrowheel_studies::kit::units::draw_deviations;
/// let d = draw_deviations(20, 0.01, 7);
/// assert_eq!(d.len(), 20);
/// assert!(d.iter().all(|u| u.i_rt.abs() <= 0.01 && u.kappa.abs() <= 0.01));
/// assert_eq!(d, draw_deviations(20, 0.01, 7));
/// // Serial draws: the first units do not depend on how many are drawn.
/// assert_eq!(d[..5], draw_deviations(5, 0.01, 7)[..]);
/// assert_ne!(d, draw_deviations(20, 0.01, 8));
/// ```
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
