//! One seed scheme for every study: independent named streams of a master seed.
//!
//! Every random number of a study comes from a generator seeded by
//! [`derive()`]`(master, stream)` (gyrowheel-gaann's SplitMix64 scheme, which the
//! trainer uses for its own streams), with `stream` one [`Stream`]'s base number plus
//! an index where a study draws a family of streams (one per unit, variant, draw…).
//! The numbers are those the studies have always used, so results are unchanged; two
//! studies may share a number, as their master seeds are their own.

/// The seed of stream `stream` of `master`.
pub fn derive(master: u64, stream: u64) -> u64 {
    gyrowheel_gaann::derive_seed(master, stream)
}

/// The named random streams of the studies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
///
/// ```
/// use gyrowheel_studies::kit::seeds::{derive, Stream};
/// assert_eq!(Stream::NoiseVariant.seed(7), derive(7, Stream::NoiseVariant.base()));
/// assert_eq!(Stream::NoiseVariant.seed_at(7, 0), Stream::NoiseVariant.seed(7));
/// assert_ne!(Stream::NoiseVariant.seed_at(7, 1), Stream::NoiseVariant.seed(7));
/// assert_ne!(Stream::CoupledSplit.seed(7), Stream::CoupledSplit.seed(8));
/// ```
pub enum Stream {
    /// Monte Carlo: the units' random parameter deviations (drawn serially).
    MonteCarloDeviations,
    /// Monte Carlo: the training of unit `index`.
    MonteCarloTraining,
    /// Monte Carlo: the evaluation conditions.
    MonteCarloConditions,
    /// Coupled study: the split of the networks' disc surfaces.
    CoupledSplit,
    /// Coupled study: the training of surface network `index`.
    CoupledNetworks,
    /// Coupled study: the evaluation conditions of cell `index` (unit × 16 + spin × 4 + mode).
    CoupledConditions,
    /// Noise study: the direct Monte Carlo of the averaging floor.
    NoiseFloorCheck,
    /// Noise study: sensor variant `index` (the run streams hang off it).
    NoiseVariant,
    /// Noise study: the conditions of the window sweep.
    NoiseWindowConditions,
    /// Range study: network seed `index`.
    RangeNetworks,
    /// Range study: the evaluation conditions of one cell (index from its domain, part, rate and mode).
    RangeConditions,
    /// Range study, closed-loop part: the conditions of section `index`.
    RangeLoopConditions,
    /// Range study, closed-loop part: run `index`.
    RangeLoopRuns,
    /// Coupled-loop study: the evaluation conditions of unit `index`.
    CoupledLoopConditions,
    /// Coupled-loop study: run `index` (unit × MAX_CONDITIONS + run).
    CoupledLoopRuns,
    /// Coupled-loop study: the closed-loop calibration campaign.
    CoupledLoopCampaign,
    /// Coupled-loop study: the slew (`index` 0) and the ramps (`index` 1 + axis).
    CoupledLoopSlew,
    /// Coupled-loop study: the networks' training seed from an evaluation seed.
    CoupledLoopNetworks,
    /// Campaign planner: noise draw `index`.
    PlanNoiseDraws,
    /// Acceptance study of the trainer: the campaign noise of unit `index` (mixed with
    /// the run's seed).
    AcceptanceCampaignNoise,
}

impl Stream {
    /// The stream's base number.
    pub const fn base(self) -> u64 {
        match self {
            Stream::MonteCarloDeviations => 0xDE71,
            Stream::MonteCarloTraining => 1000,
            Stream::MonteCarloConditions => 0xC04D,
            Stream::CoupledSplit => 0xC0FFEE,
            Stream::CoupledNetworks => 100,
            Stream::CoupledConditions => 0xC0_0000,
            Stream::NoiseFloorCheck => 0xF100,
            Stream::NoiseVariant => 0x5E05,
            Stream::NoiseWindowConditions => 0x77,
            Stream::RangeNetworks => 0x5A00,
            Stream::RangeConditions => 0x5A_0000,
            Stream::RangeLoopConditions => 0x5B_0000,
            Stream::RangeLoopRuns => 0x5B_1000_0000,
            Stream::CoupledLoopConditions => 0xC1_0000,
            Stream::CoupledLoopRuns => 0xC1_1000_0000,
            Stream::CoupledLoopCampaign => 0xC1_2000,
            Stream::CoupledLoopSlew => 0xC1_3000,
            Stream::CoupledLoopNetworks => 0xC1_4000,
            Stream::PlanNoiseDraws => 100,
            Stream::AcceptanceCampaignNoise => 0xAC_0000,
        }
    }

    /// The seed of this stream of `master`.
    pub fn seed(self, master: u64) -> u64 {
        derive(master, self.base())
    }

    /// The seed of member `index` of this family of streams of `master`.
    pub fn seed_at(self, master: u64, index: u64) -> u64 {
        derive(master, self.base() + index)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_the_numbers_the_studies_used() {
        assert_eq!(Stream::MonteCarloDeviations.seed(7), derive(7, 0xDE71));
        assert_eq!(Stream::NoiseVariant.seed_at(7, 3), derive(7, 0x5E05 + 3));
        assert_ne!(Stream::CoupledSplit.seed(7), Stream::CoupledSplit.seed(8));
    }
}
